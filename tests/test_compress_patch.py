"""Patch test and equilibrium of the compress stage.

A block [0.25, 0.75]^2 x [0, 1] resting on the rigid bottom is compressed by the rigid
plate, frictionless, in a box wide enough that the side walls are never touched. The
exact solution is homogeneous uniaxial stress, F = diag(l_t, l_t, l) with l = 1 - d/H
and the lateral stretch l_t from P_11 = 0; it lies in the P1 space and Nitsche's method
is consistent, so force and lateral stretch must match to the regularisation bias.
"""

import numpy as np
import pytest
from mpi4py import MPI
from scipy.optimize import brentq

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.materials import lame
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance

E, NU, AREA, H = 1000.0, 0.3, 0.25, 1.0


def uniaxial_stress(law, stretch):
    """(lateral stretch, nominal axial stress P_33) of homogeneous uniaxial stress."""
    mu, lm = lame(E, NU)
    if law == "neo_hookean":
        # P = mu (F - F^-T) + lambda ln J F^-T
        p11 = lambda t: mu * (t - 1 / t) + lm * np.log(t * t * stretch) / t
        t = brentq(p11, 0.5, 2.0)
        return t, mu * (stretch - 1 / stretch) + lm * np.log(t * t * stretch) / stretch
    # SVK: P = F S, S = lambda tr(E) I + 2 mu E, E = (F^T F - I)/2
    e3 = (stretch**2 - 1) / 2
    e1 = -lm * e3 / (2 * (lm + mu))
    return np.sqrt(1 + 2 * e1), stretch * (lm * (e3 + 2 * e1) + 2 * mu * e3)


@pytest.fixture(scope="module")
def block():
    return simple_meshes.blocks(MPI.COMM_WORLD, [[0.25, 0.25, 0.0]], [[0.5, 0.5, H]], 0.25)


def compress(block, law, travel=0.2, steps=3, **kw):
    msh, ct, ft = block
    cfg = resolve_auto(CompressConfig(material=law, youngs_modulus=E, poisson_ratio=NU, plate_travel=travel,
                                      steps=steps, **kw), bed=False)
    problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, H], cfg)
    solver = NewtonSolver(problem)
    state = StepState(dt=1.0 / steps)
    results = []
    while state.t < 1 - 1e-12:
        res = advance(problem, solver, state, log=lambda m: None)
        state = res.state
        results.append((res, problem.plane_forces()))
    return problem, results


def lateral_stretch(problem):
    x = problem.V.tabulate_dof_coordinates()
    u = problem.u.x.array.reshape(-1, 3)
    cur = x[:, 0] + u[:, 0]
    lo = problem.comm.allreduce(cur.min(), op=MPI.MIN)
    hi = problem.comm.allreduce(cur.max(), op=MPI.MAX)
    return (hi - lo) / 0.5


@pytest.mark.parametrize("law, degree", [("neo_hookean", 1), ("svk", 1), ("neo_hookean", 2)])
def test_patch_uniaxial_stress(block, law, degree):
    problem, results = compress(block, law, degree=degree)
    forces = results[-1][1]
    stretch_t, p33 = uniaxial_stress(law, 1.0 - 0.2 / H)
    # the viscous regularisation's drag (alpha E / L^2 x the travel per nominal step) biases
    # the forces by 2.5e-5 here (tests/test_compress_regularisation.py measures it)
    assert forces["plate"][3] == pytest.approx(-p33 * AREA, rel=5e-5)
    assert forces["bottom"][3] == pytest.approx(-p33 * AREA, rel=5e-5)
    assert lateral_stretch(problem) == pytest.approx(stretch_t, rel=3e-5)  # regularisation bias
    # no side-wall contact, no tangential force on the frictionless plate
    for w in ("x0", "x1", "y0", "y1"):
        assert forces[w][3] == 0.0
    assert abs(forces["plate"][0]) + abs(forces["plate"][1]) < 1e-9 * forces["plate"][3]


def test_equilibrium_plate_equals_bottom(block):
    """Sum of the residual rows: plate force - bottom force = -(regularisation force), exactly."""
    problem, results = compress(block, "neo_hookean", travel=0.1, steps=2, regularisation=1e-3)
    for res, forces in results:
        imbalance = forces["plate"][3] - forces["bottom"][3]
        assert abs(imbalance) > 0  # the regularisation does act while the plate moves
        assert imbalance == pytest.approx(-res.stabilisation_force[2], rel=1e-6, abs=1e-9 * forces["plate"][3])
        assert abs(imbalance) < 2e-3 * forces["plate"][3]


def test_moduli_per_region_core_and_shell():
    """Two separate blocks, tags 1 (core) and 2 (= 1 + shell_offset, a 'shell' with 3x the
    modulus), side by side under the plate: each is in uniaxial stress at the same stretch,
    so the plate force is A (P33(E) + P33(3E)) = 4 A P33(E) and the von Mises maximum is
    the stiff block's."""
    msh, ct, ft = simple_meshes.blocks(
        MPI.COMM_WORLD, [[0.1, 0.25, 0.0], [0.6, 0.25, 0.0]], [[0.3, 0.5, H], [0.3, 0.5, H]], 0.25
    )
    cfg = resolve_auto(CompressConfig(youngs_modulus=E, poisson_ratio=NU, shell_youngs_modulus=3 * E, plate_travel=0.1,
                                      steps=2), bed=False)
    problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, H], cfg, shell_offset=1)
    solver = NewtonSolver(problem)
    state = StepState(dt=0.5)
    while state.t < 1 - 1e-12:
        res = advance(problem, solver, state, log=lambda m: None)
        state = res.state
    stretch_t, p33 = uniaxial_stress("neo_hookean", 0.9)
    assert res.forces["plate"][3] == pytest.approx(-4 * p33 * 0.15, rel=5e-5)  # regularisation bias 2.2e-5
    assert problem.update_von_mises() == pytest.approx(3 * abs(p33) / stretch_t**2, rel=1e-4)
    solver.destroy()
    problem.destroy()
