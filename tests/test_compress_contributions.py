"""The Contribution hook of the Newton solver (used by particle-particle contact).

A linear spring of stiffness k joins the lowest and the highest node of a block
compressed between frictionless plates. The coupling lies outside the finite-element
sparsity, so it exercises the extended pattern, the residual hook and the Jacobian
hook. The spring's ends move with the bottom and the plate, so the plate force grows
by about k d (d the plate travel; a little less, as the point forces indent the
surfaces), the force balance stays exact (the spring forces cancel), and the Jacobian
with the spring matches finite differences.
"""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance

pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="the spring uses rank-local node indices")
K, TRAVEL = 1.0, 0.02  # soft: the nodes' local indentation F / (E h) stays << TRAVEL


class ZSpring:
    """Energy k/2 (u_a,z - u_b,z)^2 between local nodes a and b (blocked dof indices)."""

    def __init__(self, a, b, k):
        self.nodes = np.array([a, b], dtype=np.int32)
        self.k = k

    def begin_step(self, problem):
        return False

    def insert_sparsity(self, pattern):
        pattern.insert(self.nodes, self.nodes)

    def add_residual(self, problem, b_local):
        a, b = self.nodes
        u = problem.u.x.array
        f = self.k * (u[3 * a + 2] - u[3 * b + 2])
        b_local[3 * a + 2] += f
        b_local[3 * b + 2] -= f

    def add_jacobian(self, problem, A):
        ez = np.zeros((3, 3))
        ez[2, 2] = self.k
        blocks = np.block([[ez, -ez], [-ez, ez]])
        A.setValuesBlockedLocal(self.nodes, self.nodes, blocks, addv=PETSc.InsertMode.ADD_VALUES)


@pytest.fixture(scope="module")
def block():
    return simple_meshes.blocks(MPI.COMM_WORLD, [[0.25, 0.25, 0.0]], [[0.5, 0.5, 1.0]], 0.25)


def build(block, with_spring):
    msh, ct, ft = block
    problem = CompressionProblem(msh, ct, ft, [1.0, 1.0, 1.0],
                                 resolve_auto(CompressConfig(plate_travel=TRAVEL, steps=2), bed=False))
    x = problem.V.tabulate_dof_coordinates()
    bottom = np.flatnonzero(np.isclose(x[:, 2], 0.0))
    top = np.flatnonzero(np.isclose(x[:, 2], 1.0))
    spring = ZSpring(bottom[0], top[np.argmin(np.linalg.norm(x[top, :2] - x[bottom[0], :2], axis=1))], K)
    return problem, NewtonSolver(problem, [spring] if with_spring else []), spring


def solve(problem, solver):
    state = StepState(dt=0.5)
    while state.t < 1 - 1e-12:
        res = advance(problem, solver, state, log=lambda m: None)
        state = res.state
    return res.forces


def test_spring_adds_k_times_travel_to_the_plate_force(block):
    plain = solve(*build(block, False)[:2])
    problem, solver, spring = build(block, True)
    state = StepState(dt=0.5)
    while state.t < 1 - 1e-12:
        res = advance(problem, solver, state, log=lambda m: None)
        state = res.state
    sprung = res.forces
    extra = sprung["plate"][3] - plain["plate"][3]
    # the point forces at the two nodes indent the surfaces a little (Nitsche and local
    # elastic compliance), so the spring is shortened by slightly less than d (measured 0.95)
    assert 0.9 * K * TRAVEL < extra <= K * TRAVEL
    imbalance = sprung["plate"][3] - sprung["bottom"][3]
    assert imbalance == pytest.approx(-res.stabilisation_force[2], rel=1e-6, abs=1e-12)


def test_jacobian_with_spring_matches_finite_differences(block):
    problem, solver, spring = build(block, True)
    solve(problem, solver)
    problem.set_load(0.5, 1.0)
    rng = np.random.default_rng(0)
    problem.u.x.array[:] += 1e-4 * rng.standard_normal(problem.u.x.array.shape)
    u0 = problem.u.x.array.copy()
    J = solver.jacobian_matrix()
    a, b = spring.nodes
    # a and b share no cell: the entry is the spring's alone (it lies outside the FE pattern)
    assert J.getValue(3 * a + 2, 3 * b + 2) == pytest.approx(-K, rel=1e-12)
    assert J.getValue(3 * a, 3 * b) == 0.0
    w = J.createVecRight()
    w.array[:] = rng.standard_normal(w.array.shape)
    Jw = J.createVecLeft()
    J.mult(w, Jw)
    eps, res = 1e-7, []
    for sign in (1, -1):
        problem.u.x.array[:] = u0 + sign * eps * w.array
        solver.residual_norm()
        res.append(solver.b.copy())
    fd = (res[0] - res[1]) / (2 * eps)
    assert (fd - Jw).norm() / Jw.norm() < 1e-6
