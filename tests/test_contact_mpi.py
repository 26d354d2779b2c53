"""Particle-particle contact under MPI: same residual, Jacobian action and forces as serial.

Run with ``mpirun -n 2 .venv/bin/python -m pytest --with-mpi -m mpi tests/test_contact_mpi.py``.
"""

import numpy as np
import pytest
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import create_vector
from mpi4py import MPI
from petsc4py import PETSc

from fem_app.compress.contact import ParticleContact
from support.contact_meshes import box_body, join_bodies, place

FAR = (6.0, 0.0, 0.0)


def _case(comm):
    b = box_body(4)
    bodies = [place(b), place(b, (0.2, 0.1, 1.02)), place(b, (1.05, 0.3, 0.1)), place(b, FAR)]
    msh, ct, ft = join_bodies(comm, bodies)
    V = fem.VectorFunctionSpace(msh, ("Lagrange", 1))
    x = V.tabulate_dof_coordinates()
    u, up = fem.Function(V), fem.Function(V)
    a = u.x.array.reshape(-1, 3)
    a[:, 0] = 2e-3 * np.sin(2 * x[:, 1] + x[:, 2])
    a[:, 1] = 1e-3 * np.cos(3 * x[:, 0])
    top = x[:, 2] > 1.01
    a[top, 2] -= 0.03
    a[top, 0] += 0.004 * (x[top, 1] - 0.1)
    a[(x[:, 0] > 1.04) & (x[:, 0] < 5), 0] -= 0.02
    u.x.scatter_forward()
    pc = ParticleContact(msh, ct, ft, V, 1e3, 0.3, friction=0.07)
    rep = pc.search(u, up)
    v = ufl.TestFunction(V)
    J = fem.form(ufl.inner(ufl.TrialFunction(V), v) * ufl.dx)
    b = create_vector(fem.form(ufl.inner(u, v) * ufl.dx))
    with b.localForm() as bl:
        bl.set(0.0)
    pc.residual_into(b, u, up)
    b.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
    A = pc.create_matrix(J)
    A.zeroEntries()
    pc.jacobian_into(A, u, up)
    A.assemble()
    w = fem.Function(V)
    w.interpolate(lambda X: np.vstack([np.sin(3 * X[0]), np.cos(2 * X[1] + X[2]), X[0] * X[1]]))
    y = A.createVecLeft()
    A.mult(w.vector, y)
    d = pc.diagnostics(u, up)
    return pc, dict(points=rep.points, res=b.norm(), jw=y.norm(), force=d["normal_force"], pairs=d["pairs"], stick=d["stick"],
                    slip=d["slip"], pen=d["max_penetration"], coord=d["coordination"])


@pytest.mark.mpi(min_size=2)
def test_parallel_contact_terms_equal_serial():
    comm = MPI.COMM_WORLD
    pc, par = _case(comm)
    _, ser = _case(MPI.COMM_SELF)
    assert ser["pairs"] == 2 and ser["stick"] > 0 and ser["slip"] > 0
    for key in ("points", "pairs", "stick", "slip"):
        assert par[key] == ser[key], key
    for key in ("res", "jw", "force", "pen", "coord"):
        assert np.isclose(par[key], ser[key], rtol=1e-10), key
    # the bodies were split over the ranks, so the exchange was needed
    assert comm.allreduce(pc._xch.received.size, op=MPI.SUM) > 0
    # no rank receives facets of the far block unless it holds part of that block
    rec = pc._xch.received
    holds_far = np.any(pc.local.body == 4)
    if not holds_far:
        assert not np.any(rec.body == 4)
    # received facets all lie near this rank's own surface (within the exchange reach)
    if rec.size and pc.local.size:
        from scipy.spatial import cKDTree

        reach = 3.0 * comm.allreduce(float(pc.local.diameter().max()), op=MPI.MAX)
        dist, _ = cKDTree(pc.local.X.reshape(-1, 3)).query(rec.X.reshape(-1, 4, 3).mean(axis=1))
        assert dist.max() < reach + 1.0


@pytest.mark.mpi(min_size=2)
def test_two_sphere_stack_under_mpi_equals_serial():
    """The full Hertz stack solve (contact + planes + Newton) gives the serial forces and iterations."""
    from support.hertz import squeeze_two_spheres

    par = squeeze_two_spheres(MPI.COMM_WORLD, travel=0.04, steps=2)
    ser = squeeze_two_spheres(MPI.COMM_SELF, travel=0.04, steps=2)
    for key in ("sphere", "plate", "bottom"):
        assert np.allclose(par[key], ser[key], rtol=1e-8), key
    assert [[len(p) for p in h] for h in par["residuals"]] == [[len(p) for p in h] for h in ser["residuals"]]


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("drift", [0.0, 0.1])
def test_kept_candidate_lists_under_mpi_equal_serial_full_searches(drift):
    """Under MPI the kept lists (and kept received facets) give the serial full searches' points, also
    while the whole assembly drifts by more than half the skin per search (lists.py)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_contact_search import _search_path

    comm = MPI.COMM_WORLD
    pc, par = _search_path(comm, 0.5, drift=drift)
    _, ser = _search_path(MPI.COMM_SELF, 0.0, drift=drift)
    assert pc.list_builds < len(par) / 2
    for a, b in zip(par, ser):
        assert a[0].points == b[0].points and a[0].moved == pytest.approx(b[0].moved, abs=1e-14)
        assert (a[0].new_points, a[0].lost_points) == (b[0].new_points, b[0].lost_points)
        # this rank's owned-row points are among the serial ones, with the same projection
        rows = {tuple(r): (l, n) for r, l, n in zip(b[1], b[2], b[3])}
        for r, l, n, o in zip(a[1], a[2], a[3], a[4]):
            if o.any():
                ls, ns = rows[tuple(r)]
                assert np.allclose(l, ls, atol=1e-12) and np.allclose(n, ns, atol=1e-12)
