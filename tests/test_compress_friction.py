"""Coulomb friction against rigid planes, the consistency of the contact Jacobian, Newton's rate.

A block 0.5 x 0.5 x 0.5 is pressed by a rough plate (f = 10, so it never slides there)
onto the bottom (f = 0.3) while the plate also moves sideways. For a small sideways
motion the block shears elastically and sticks to the bottom (tangential force well
below f N, almost no slip); for a large one it slides with tangential force = f N.
"""

import numpy as np
import pytest
from mpi4py import MPI

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance

F_BOTTOM = 0.3


@pytest.fixture(scope="module")
def block():
    return simple_meshes.blocks(MPI.COMM_WORLD, [[0.25, 0.25, 0.0]], [[0.5, 0.5, 0.5]], 0.125)


def make_problem(block, shear, **kw):
    msh, ct, ft = block
    cfg = resolve_auto(CompressConfig(
        plate_travel=0.01, plate_shear=(shear, 0.0), friction=F_BOTTOM, plate_friction=10.0, steps=2, **kw
    ), bed=False)
    problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, 0.5], cfg)
    return problem, NewtonSolver(problem)


def bottom_slip(problem):
    """Mean x-displacement of the nodes on the bottom face (the block slides by this much)."""
    x = problem.V.tabulate_dof_coordinates()
    nl = problem.V.dofmap.index_map.size_local
    on = x[:nl, 2] < 1e-9
    u = problem.u.x.array.reshape(-1, 3)[:nl]
    s = problem.comm.allreduce(u[on, 0].sum())
    n = problem.comm.allreduce(int(on.sum()))
    return s / n


def run(problem, solver):
    state = StepState(dt=0.5)
    out = []
    while state.t < 1 - 1e-12:
        res = advance(problem, solver, state, log=lambda m: None)
        state = res.state
        out.append(res)
    return out


@pytest.mark.parametrize("shear, sticks", [(0.002, True), (0.03, False)])
def test_stick_below_fN_slide_above(block, shear, sticks):
    problem, solver = make_problem(block, shear)
    res = run(problem, solver)[-1]
    fx, fy, fz, fn = res.forces["bottom"]
    ratio = abs(fx) / fn
    slip = bottom_slip(problem)
    if sticks:
        assert ratio < 0.5 * F_BOTTOM
        assert abs(slip) < 0.05 * shear
    else:
        assert ratio == pytest.approx(F_BOTTOM, rel=5e-3)
        assert slip > 0.5 * shear
    # tangential balance between plate and bottom (frictionless side walls never touched)
    assert res.forces["plate"][0] == pytest.approx(-fx, rel=1e-3)


def test_newton_quadratic_at_end_of_step(block):
    problem, solver = make_problem(block, 0.03, linear_solver="mumps")
    for res in run(problem, solver):
        r = np.array(res.residuals) / res.residuals[0]
        assert len(r) >= 3
        # quadratic: log r_n / log r_{n-1} -> 2 (linear convergence would give ~1)
        assert np.log(r[-1]) / np.log(r[-2]) > 1.5


@pytest.mark.parametrize("theta", [0, 1])
def test_contact_jacobian_matches_finite_differences(block, theta):
    """J(u) w against central differences of R at a state with sticking and sliding points."""
    # the symmetric variant needs a larger gamma0 to be stable (it fails to converge at 10)
    gamma0 = 50.0 if theta == 1 else 10.0
    problem, solver = make_problem(block, 0.03, nitsche_theta=theta, nitsche_gamma0=gamma0, linear_solver="mumps")
    state = run(problem, solver)[0].state  # first step: part of the bottom slides
    problem.set_load(state.t, min(1.0, state.t + 0.3))  # move the plate on: contact residual nonzero
    rng = np.random.default_rng(1)
    u0 = problem.u.x.array.copy()
    scale = 1e-3
    problem.u.x.array[:] = u0 + scale * rng.standard_normal(u0.shape) * 0.01
    u0 = problem.u.x.array.copy()
    J = solver.jacobian_matrix()
    w = J.createVecRight()
    w.array[:] = rng.standard_normal(w.array.shape)
    Jw = J.createVecLeft()
    J.mult(w, Jw)
    eps = 1e-7
    res = []
    for sign in (1, -1):
        problem.u.x.array[:] = u0
        problem.u.vector.axpy(sign * eps, w)
        problem.u.x.scatter_forward()
        solver.residual_norm()
        res.append(solver.b.copy())
    fd = (res[0] - res[1]) / (2 * eps)
    err = (fd - Jw).norm() / Jw.norm()
    assert err < 1e-5
