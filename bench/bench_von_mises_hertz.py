"""Mesh convergence of the von Mises bed statistics on the Hertz sphere between two plates.

The set-up of tests/test_compress_hertz.py (sphere R = 0.1, E = 1000, nu = 0.3, total approach
0.002 in two load steps, mesh graded towards the poles, element sizes / sqrt(2) per level).
Prints per level: tets, the maximum, the volume-weighted 99th and 99.9th percentiles and the
volume mean of the cellwise von Mises stress (fem_app.compress.stress_stats), and the wall time::

    .venv/bin/python bench/bench_von_mises_hertz.py 0 1 2 3
"""

from pathlib import Path
import sys
import time

import numpy as np
from mpi4py import MPI

from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance
from fem_app.compress.stress_stats import bed_statistics, current_cell_volumes, owned_cell_values

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the verification helpers
from support import simple_meshes  # noqa: E402

R, E, NU, TRAVEL = 0.1, 1000.0, 0.3, 0.002


def main(levels):
    for level in levels:
        t0 = time.perf_counter()
        k = np.sqrt(2.0) ** -level
        msh, ct, ft = simple_meshes.graded_sphere(MPI.COMM_WORLD, [0.5, 0.5, R], R, 0.04 * k, 0.008 * k, 0.02)
        cfg = resolve_auto(CompressConfig(youngs_modulus=E, poisson_ratio=NU, plate_travel=TRAVEL, steps=2), bed=False)
        problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, 2 * R], cfg)
        solver = NewtonSolver(problem)
        state = StepState(dt=0.5)
        while state.t < 1 - 1e-12:
            state = advance(problem, solver, state, log=lambda m: None).state
        problem.update_von_mises()
        values = owned_cell_values(problem.von_mises)
        volumes = current_cell_volumes(problem.mesh, problem.V, problem.u)
        s99 = bed_statistics(problem.comm, values, volumes, q=0.99)
        s999 = bed_statistics(problem.comm, values, volumes, q=0.999)
        solver.destroy()
        if MPI.COMM_WORLD.rank == 0:
            print(f"level {level}  tets {msh.topology.index_map(3).size_global:6d}  max {s99['max']:.4g}  "
                  f"p99 {s99['p']:.4g}  p99.9 {s999['p']:.4g}  mean {s99['mean']:.5g}  "
                  f"{time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [0, 1, 2, 3])
