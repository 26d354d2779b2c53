"""Benchmarks of the compress stage (figures printed, not asserted).

1. Hertz: a sphere (R = 0.1, E = 1e3, nu = 0.3) squeezed between two rigid plates on
   meshes graded towards the poles, refined by sqrt(2) per level: plate force against
   the Hertz law F = 4/3 E/(1-nu^2) sqrt(R) (delta/2)^(3/2), Newton iterations, time.
2. A layer of k x k spheres between the bottom and the plate (each touches both, no
   particle-particle contact): time per step and Newton/Krylov behaviour for the
   GAMG and MUMPS solvers, to see how the wall contact and the solver scale.

    .venv/bin/python bench/bench_compress.py [--levels 0 1 2 3] [--layers 2 4 6]
    mpirun -n 2 .venv/bin/python bench/bench_compress.py --layers 4 6
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.formats.history import read_rows
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.runner import run_compression
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the verification helpers
from support import simple_meshes  # noqa: E402

COMM = MPI.COMM_WORLD


def say(*a):
    if COMM.rank == 0:
        print(*a, flush=True)


def hertz(levels, travel=0.002, R=0.1, E=1e3, nu=0.3):
    say(f"Hertz sphere R={R} between plates, total approach {travel}: force vs Hertz")
    say(f"{'level':>5} {'cells':>7} {'delta/R':>8} {'F_FE':>11} {'F_Hertz':>11} {'error':>7} {'Newton':>6} {'time s':>7}")
    for level in levels:
        k = np.sqrt(2.0) ** -level
        t0 = time.perf_counter()
        msh, ct, ft = simple_meshes.graded_sphere(COMM, [0.5, 0.5, R], R, 0.04 * k, 0.008 * k, 0.02)
        cfg = resolve_auto(CompressConfig(youngs_modulus=E, poisson_ratio=nu, plate_travel=travel, steps=2), bed=False)
        problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, 2 * R], cfg)
        solver = NewtonSolver(problem)
        state, its = StepState(dt=0.5), 0
        while state.t < 1 - 1e-12:
            res = advance(problem, solver, state, log=lambda m: None)
            state, its = res.state, its + res.iterations
            d = state.t * travel
            f_h = 4 / 3 * E / (1 - nu**2) * np.sqrt(R) * (d / 2) ** 1.5
            f = res.forces["plate"][3]
            say(
                f"{level:5d} {msh.topology.index_map(3).size_global:7d} {d / R:8.4f} {f:11.5g} {f_h:11.5g} "
                f"{f / f_h - 1:7.2%} {its:6d} {time.perf_counter() - t0:7.1f}"
            )
        solver.destroy()


def layer(ks, solvers=("gamg", "mumps"), R=0.05, h=0.02):
    say(f"\nLayer of k x k spheres (R={R}, h={h}) pressed by 0.1 R, ranks={COMM.size}")
    say(f"{'k':>3} {'cells':>8} {'dofs':>8} {'solver':>6} {'steps':>5} {'Newton':>6} {'s/step':>7} {'F_plate':>10} {'F_bottom':>10}")
    for k in ks:
        xs = (np.arange(k) + 0.5) * 2.2 * R
        centres = [(x, y, R) for x in xs for y in xs]
        msh, ct, ft = simple_meshes.spheres(COMM, centres, R, h)
        box = [k * 2.2 * R, k * 2.2 * R, 2 * R]
        for name in solvers:
            cfg = CompressConfig(plate_travel=0.1 * R, steps=4, max_step=0.25, linear_solver=name)
            out = COMM.bcast(tempfile.mkdtemp() if COMM.rank == 0 else None, root=0)
            t0 = time.perf_counter()
            summary = run_compression(msh, ct, ft, box, cfg, out, progress=False)
            dt = time.perf_counter() - t0
            rows = read_rows(f"{out}/history.csv")
            its = sum(r["newton_iterations"] for r in rows)
            say(
                f"{k:3d} {summary['cells']:8d} {summary['dofs']:8d} {name:>6} {summary['steps']:5d} {its:6d} "
                f"{dt / summary['steps']:7.2f} {rows[-1]['plate_force']:10.5g} {rows[-1]['bottom_force']:10.5g}"
            )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", type=int, nargs="*", default=[0, 1, 2, 3])
    ap.add_argument("--layers", type=int, nargs="*", default=[2, 4])
    a = ap.parse_args()
    if a.levels:
        hertz(a.levels)
    if a.layers:
        layer(a.layers)
