"""Hertz: an elastic sphere squeezed between two rigid plates.

Each contact carries the approach delta/2 of the total plate travel delta, so the
plate force follows the Hertz law for a sphere on a rigid flat (Johnson, Contact
Mechanics, eq. 4.22/4.23):

    F = 4/3 E* sqrt(R) (delta/2)^(3/2),     E* = E / (1 - nu^2).

P1 meshes graded towards the poles over-estimate F (the discrete contact zone is
stiff and Hertz is a small-strain half-space result); the error must fall as the
mesh is refined, and the force must scale with delta^(3/2).
"""

import numpy as np
import pytest
from mpi4py import MPI

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance

R, E, NU, TRAVEL = 0.1, 1000.0, 0.3, 0.002


def hertz_force(delta):
    return 4.0 / 3.0 * E / (1 - NU**2) * np.sqrt(R) * (delta / 2) ** 1.5


def squeeze(level):
    """Plate forces at total approach TRAVEL/2 and TRAVEL; element sizes shrink by sqrt(2) per level."""
    k = np.sqrt(2.0) ** -level
    msh, ct, ft = simple_meshes.graded_sphere(MPI.COMM_WORLD, [0.5, 0.5, R], R, 0.04 * k, 0.008 * k, 0.02)
    cfg = resolve_auto(CompressConfig(youngs_modulus=E, poisson_ratio=NU, plate_travel=TRAVEL, steps=2), bed=False)
    problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, 2 * R], cfg)
    solver = NewtonSolver(problem)
    state, forces = StepState(dt=0.5), {}
    while state.t < 1 - 1e-12:
        res = advance(problem, solver, state, log=lambda m: None)
        state = res.state
        forces[round(state.t, 6)] = res.forces
    solver.destroy()
    problem.destroy()
    return forces


def test_hertz_force_approach_converges():
    errors = []
    for level in (0, 1, 2):
        forces = squeeze(level)
        plate, bottom = forces[1.0]["plate"][3], forces[1.0]["bottom"][3]
        assert plate == pytest.approx(bottom, rel=1e-3)
        errors.append(plate / hertz_force(TRAVEL) - 1)
    # P1 over-estimates; the error falls monotonically with refinement (31%, 20%, 15% measured)
    assert all(e > 0 for e in errors)
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.2
    # force ~ delta^(3/2) on the finest mesh
    slope = np.log(forces[1.0]["plate"][3] / forces[0.5]["plate"][3]) / np.log(2.0)
    assert slope == pytest.approx(1.5, abs=0.08)
