"""Which von Mises statistic converges with the element size: the Hertz sphere between two plates.

The set-up of test_compress_hertz.py (sphere R = 0.1, E = 1000, nu = 0.3, total approach 0.002,
mesh graded towards the poles, element sizes / sqrt(2) per level). Measured (serial, 2026-12-16):

    level  tets    max     p99    mean
    0       899    51.93   7.835  1.2462
    1      2445    59.08   8.000  1.2186
    2      6375    57.00   8.239  1.1913
    3     16986    53.79   8.514  1.1684

The single-cell maximum jumps by 14 %, 4 % and 6 % and changes direction; the volume-weighted
99th percentile and the volume mean move monotonically by 2-3 % per level (their drift follows
the P1 over-estimate of the contact force, 31 % -> 15 %, test_compress_hertz.py). None is
converged to 1 % on these meshes; the percentile and the mean are the statistics whose change
per refinement is smaller and of one sign.
"""

import numpy as np
import pytest
from mpi4py import MPI

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance
from fem_app.compress.stress_stats import bed_statistics, current_cell_volumes, owned_cell_values

R, E, NU, TRAVEL = 0.1, 1000.0, 0.3, 0.002


def squeezed_statistics(level: int) -> dict[str, float]:
    k = np.sqrt(2.0) ** -level
    msh, ct, ft = simple_meshes.graded_sphere(MPI.COMM_WORLD, [0.5, 0.5, R], R, 0.04 * k, 0.008 * k, 0.02)
    cfg = resolve_auto(CompressConfig(youngs_modulus=E, poisson_ratio=NU, plate_travel=TRAVEL, steps=2), bed=False)
    problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, 2 * R], cfg)
    solver = NewtonSolver(problem)
    state = StepState(dt=0.5)
    while state.t < 1 - 1e-12:
        state = advance(problem, solver, state, log=lambda m: None).state
    problem.update_von_mises()
    stats = bed_statistics(problem.comm, owned_cell_values(problem.von_mises),
                           current_cell_volumes(problem.mesh, problem.V, problem.u), q=0.99)
    # the deformed cell volumes add up to the bed volume int det F dX
    assert problem.comm.allreduce(current_cell_volumes(problem.mesh, problem.V, problem.u).sum()) == \
        pytest.approx(problem.volume(), rel=1e-10)
    solver.destroy()
    return stats


def _changes(seq, key):
    v = np.array([s[key] for s in seq])
    return np.diff(v) / v[:-1]


def test_percentile_and_mean_change_less_than_the_maximum():
    stats = [squeezed_statistics(level) for level in (0, 1)]
    for s in stats:
        assert s["mean"] < s["p"] < s["max"]
    d_max, d_p, d_mean = (abs(_changes(stats, k)[0]) for k in ("max", "p", "mean"))
    assert d_max > 0.1                      # 14 % measured
    assert d_p < 0.04 and d_mean < 0.04     # 2.1 %, 2.2 % measured
    assert d_p < d_max / 3 and d_mean < d_max / 3


@pytest.mark.slow
def test_percentile_and_mean_drift_monotonically_the_maximum_oscillates():
    stats = [squeezed_statistics(level) for level in (0, 1, 2, 3)]
    c_max, c_p, c_mean = (_changes(stats, k) for k in ("max", "p", "mean"))
    assert np.any(c_max > 0) and np.any(c_max < 0)         # the maximum changes direction
    assert np.all(c_p > 0) and np.all(c_mean < 0)           # one sign each
    assert np.all(np.abs(c_p) < 0.04) and np.all(np.abs(c_mean) < 0.04)
    assert np.abs(c_p).sum() < np.abs(c_max).sum() / 2 and np.abs(c_mean).sum() < np.abs(c_max).sum() / 2
