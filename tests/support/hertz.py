"""Two identical elastic spheres stacked between rigid planes: the Hertz verification case.

Sphere 1 (centre (2R, 2R, R)) rests on the bottom z = 0; sphere 2, its mirror image
(centre (2R, 2R, 3R)), touches it at z = 2R and the plate at z = 4R. The plate moves
down by D. Hertz (Johnson, Contact Mechanics, 1985, eq. 4.23) for a contact of
effective radius R_e and modulus E*: F = 4/3 E* sqrt(R_e) delta^(3/2). Sphere-plane:
R_e = R, E* = E/(1 - nu^2); sphere-sphere: R_e = R/2, E* = E/(2 (1 - nu^2)). The same
force F crosses all three contacts, so

    D = 2 delta_plane + delta_ss = 4 (9 F^2 / (16 E_p*^2 R))^(1/3),   delta_ss = D / 2,

with E_p* = E/(1 - nu^2) (the sphere-sphere approach is twice a plane approach).
The solve uses the compress stage's problem (bulk and rigid planes by Nitsche in UFL)
with :class:`~fem_app.compress.contact.ParticleContact` added, driven by :class:`~.contact_newton.ContactNewton`
(MUMPS LU, backtracking) so that each load step can be repeated with a fresh search
until the contact projection stops moving.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.runner import build_particle_contact
from fem_app.compress.problem import CompressionProblem

from .contact_meshes import join_bodies, place, sphere_body
from .contact_newton import ContactNewton


def hertz_stack_force(D, E, nu, R):
    """Force of the two-sphere stack at total plate travel D (module docstring)."""
    Ep = E / (1.0 - nu**2)
    return Ep * np.sqrt(R) * (np.asarray(D, float) / (4.0 * (9.0 / 16.0) ** (1.0 / 3.0))) ** 1.5


def two_sphere_mesh(comm, R, h_bulk, h_pole, grade, swap=False):
    """(mesh, cell_tags, facet_tags): the stack of the module docstring; ``swap`` gives the upper sphere id 1."""
    body = sphere_body(R, h_bulk, h_pole, grade)
    lower = place(body, (2 * R, 2 * R, R))
    upper = place(body, (2 * R, 2 * R, 3 * R), mirror_z=True)
    return join_bodies(comm, [upper, lower] if swap else [lower, upper])


def _mean_uz_near(problem, centre, radius):
    """Mean vertical displacement of the nodes within ``radius`` of ``centre`` (a sphere's centre)."""
    V = problem.V
    nl = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:nl]
    near = np.linalg.norm(x - np.asarray(centre), axis=1) < radius
    uz = problem.u.x.array.reshape(-1, 3)[:nl, 2][near]
    comm = problem.comm
    return comm.allreduce(float(uz.sum()), op=MPI.SUM) / max(comm.allreduce(int(near.sum()), op=MPI.SUM), 1)


def _axis_dofs(V, R):
    """Owned x, y dofs of the nodes on the axis x = y = 2R (the poles): held at zero (axisymmetry)."""
    nl = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:nl]
    on = np.flatnonzero(np.hypot(x[:, 0] - 2 * R, x[:, 1] - 2 * R) < 1e-9 * R)
    return np.concatenate([3 * on, 3 * on + 1])


def squeeze_two_spheres(comm, R=1.0, E=1.0e3, nu=0.3, travel=0.04, steps=4, h_bulk=0.4, h_pole=0.06, grade=0.25,
                        friction=0.0, gamma0=50.0, swap=False, max_passes=6, tol=1e-3, regularisation=1e-4,
                        plane_friction=None, pin_axis=True):
    """Run the stack; returns a dict of per-step travel, plate/bottom/sphere-sphere forces, Newton data.

    The lateral (x, y) displacement of the nodes on the symmetry axis (the poles) is held at
    zero (``pin_axis``): the exact axisymmetric solution has it, and it removes the lateral
    sliding and tilting modes of the floating stack, which frictionless planes leave free
    (a tilted contact has negative lateral stiffness, so Newton wanders otherwise).
    Load steps t_k = (k/steps)^2 (small first steps while the contact areas open). Each step:
    search at the predicted state, Newton with the projection frozen, re-search; repeated
    until the projections move by less than tol x the smallest cell diameter.
    """
    msh, ct, ft = two_sphere_mesh(comm, R, h_bulk, h_pole, grade, swap)
    cfg = CompressConfig(youngs_modulus=E, poisson_ratio=nu, plate_travel=travel,
                         friction=friction if plane_friction is None else plane_friction,
                         side_wall_friction=0.0, nitsche_gamma0=gamma0, regularisation=regularisation)
    cfg = resolve_auto(cfg, bed=True)  # two particles in contact (this Newton reads no step or pass settings)
    problem = CompressionProblem(msh, ct, ft, (4 * R, 4 * R, 4 * R), cfg)
    pc = build_particle_contact(problem, cfg, friction=friction)
    pinned = _axis_dofs(problem.V, R) if pin_axis else ()
    newton = ContactNewton(problem, pc, atol=1e-9 * E * R**2, pinned=pinned)
    h_min = comm.allreduce(float(pc.local.diameter().min()) if pc.local.size else np.inf, op=MPI.MIN)
    out = dict(travel=[], plate=[], bottom=[], sphere=[], passes=[], residuals=[], penetration=[], points=[], centre_uz=[],
               tets=msh.topology.index_map(3).size_global, h_pole=h_pole)
    t_prev = 0.0
    du_last, t_last = np.zeros_like(problem.u.x.array), 0.0
    for k in range(1, steps + 1):
        t = (k / steps) ** 2
        problem.set_load(t_prev, t)
        if t_last > 0:
            problem.u.x.array[:] = problem.u_prev.x.array + (t - t_prev) / t_last * du_last
        pc.search(problem.u, problem.u_prev)
        hists = []
        for passes in range(1, max_passes + 1):
            ok, hist = newton.solve()
            hists.append([float(r) for r in hist])
            if not ok:
                raise RuntimeError(f"two-sphere stack: Newton failed at step {k} pass {passes}: {hist}")
            if passes > 1 and len(hist) == 1:
                break  # the new projection needed no correction
            rep = pc.search(problem.u, problem.u_prev)
            if rep.moved < tol * h_min and rep.new_points == 0 and rep.lost_points == 0:
                break
        forces = problem.plane_forces()
        d = pc.diagnostics(problem.u, problem.u_prev)
        out["travel"].append(t * travel)
        out["plate"].append(float(forces["plate"][3]))
        out["bottom"].append(float(forces["bottom"][3]))
        out["sphere"].append(float(d["normal_force"]))
        out["penetration"].append(float(d["max_penetration"]))
        out["points"].append(int(d["stick"] + d["slip"]))
        out["passes"].append(passes)
        out["centre_uz"].append([_mean_uz_near(problem, (2 * R, 2 * R, zc), 0.15 * R) for zc in (R, 3 * R)])
        out["residuals"].append(hists)
        du_last, t_last = problem.u.x.array - problem.u_prev.x.array, t - t_prev
        problem.u_prev.x.array[:] = problem.u.x.array
        t_prev = t
    newton.destroy()
    out["hertz"] = [float(hertz_stack_force(D, E, nu, R)) for D in out["travel"]]
    return out
