"""ParticleContact plugged into the compress stage's SNES solver (NewtonSolver's Contribution hook).

Two stacked blocks between the rigid bottom and the plate (frictionless planes, frictional
particle contact): Newton converges quadratically, and the plate force, the bottom force
and the particle-particle normal force agree (equilibrium through the contact).
"""

import numpy as np
from mpi4py import MPI

from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.runner import build_particle_contact
from support.contact_meshes import box_body, join_bodies, place
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver


def test_blocks_between_plates_through_the_solver_hook():
    b = box_body(4)
    msh, ct, ft = join_bodies(MPI.COMM_WORLD, [place(b, (0.5, 0.5, 0.0)), place(b, (0.5, 0.5, 1.0))])
    cfg = CompressConfig(youngs_modulus=1e3, poisson_ratio=0.3, plate_travel=0.02, friction=0.0,
                         side_wall_friction=0.0, linear_solver="mumps")
    # single-body solver settings, as before the bed defaults: each pass is solved to the SNES
    # tolerance, which the residual test below asks for (the bed values stop passes at 1e-2 R0)
    cfg = resolve_auto(cfg, bed=False)
    problem = CompressionProblem(msh, ct, ft, (2.0, 2.0, 2.0), cfg)
    pc = build_particle_contact(problem, cfg, friction=0.3)
    solver = NewtonSolver(problem, [pc])
    for k in (1, 2):
        problem.set_load((k - 1) / 2, k / 2)
        ok, its, hist = solver.solve()
        assert ok and its <= 6
        assert hist[-1] < 1e-6 * hist[0]
        if len(hist) >= 3:
            assert hist[-1] / hist[-2] < 10 * (hist[-2] / hist[-3]) ** 2 + 1e-3  # quadratic tail
        forces = problem.plane_forces()
        d = pc.diagnostics(problem.u, problem.u_prev)
        assert d["pairs"] == 1 and d["max_penetration"] < 1e-6
        assert np.isclose(forces["plate"][3], d["normal_force"], rtol=1e-3)
        assert np.isclose(forces["bottom"][3], d["normal_force"], rtol=1e-3)
        problem.u_prev.x.array[:] = problem.u.x.array
    # uniaxial compression of two unit blocks by 0.02: about E * 0.01 on a unit area
    assert 0.8 * 10.0 < d["normal_force"] < 1.2 * 10.0
    solver.destroy()
