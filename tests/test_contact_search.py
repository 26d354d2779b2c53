"""Contact search: closest point on triangles, broad/mid phase against brute force, no self-contact."""

import numpy as np
import pytest
from mpi4py import MPI

from fem_app.compress.contact.search import (
    _group_by_point,
    _narrow,
    body_boxes,
    candidate_body_pairs,
    closest_point_triangle,
    find_candidates,
    find_projections,
    project,
)


def _random_triangles(rng, n):
    tri = rng.standard_normal((n, 3, 3))
    tri[n // 2 :, 2] = tri[n // 2 :, 0] + 1e-3 * rng.standard_normal((n - n // 2, 3)) + 0.7 * (
        tri[n // 2 :, 1] - tri[n // 2 :, 0]
    )  # thin slivers
    return tri


def test_closest_point_is_the_projection_onto_the_triangle():
    """y is the Euclidean projection: (x - y).(z - y) <= 0 for all z of the triangle (dense samples)."""
    rng = np.random.default_rng(3)
    s = np.linspace(0, 1, 61)
    A, B = np.meshgrid(s, s)
    keep = A + B <= 1
    bary = np.column_stack([1 - A[keep] - B[keep], A[keep], B[keep]])
    for tri in _random_triangles(rng, 40):
        z = bary @ tri
        for x in 2.0 * rng.standard_normal((10, 3)):
            y, la, lb, lc = closest_point_triangle(x, tri[0], tri[1], tri[2])
            lam = np.array([la, lb, lc])
            assert np.all(lam >= -1e-12) and abs(lam.sum() - 1) < 1e-12
            assert np.allclose(lam @ tri, y, atol=1e-12)
            scale = np.abs(tri).max() + np.abs(x).max()
            assert np.max((z - y) @ (x - y)) <= 1e-10 * scale**2
            d_brute = np.linalg.norm(z - x, axis=1).min()
            assert np.linalg.norm(y - x) <= d_brute + 1e-12


def test_candidate_body_pairs_equal_brute_force():
    rng = np.random.default_rng(5)
    lo = rng.uniform(0, 10, (60, 3))
    hi = lo + rng.uniform(0.2, 2.0, (60, 3))
    ids = np.arange(1, 61)
    delta = 0.3
    got = {tuple(p) for p in candidate_body_pairs(ids, lo, hi, delta)}
    want = set()
    for i in range(60):
        for j in range(i + 1, 60):
            if np.all(lo[i] - delta / 2 <= hi[j] + delta / 2) and np.all(lo[j] - delta / 2 <= hi[i] + delta / 2):
                want.add((ids[i], ids[j]))
    assert got == want and len(want) > 5


def _sphere_surface(n_theta, n_phi, centre, r):
    """Closed triangulated sphere (outward normals) as (tri (nf,3,3), normals)."""
    th = np.linspace(0, np.pi, n_theta + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    pts = [np.array([0, 0, r])]
    for t in th:
        for p in ph:
            pts.append(r * np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)]))
    pts.append(np.array([0, 0, -r]))
    pts = np.array(pts) + centre
    tris = []
    for j in range(n_phi):
        tris.append([0, 1 + j, 1 + (j + 1) % n_phi])
    for i in range(len(th) - 1):
        for j in range(n_phi):
            a, b = 1 + i * n_phi + j, 1 + i * n_phi + (j + 1) % n_phi
            c, d = a + n_phi, b + n_phi
            tris += [[a, c, b], [b, c, d]]
    last = len(pts) - 1
    base = 1 + (len(th) - 1) * n_phi
    for j in range(n_phi):
        tris.append([base + j, last, base + (j + 1) % n_phi])
    tri = pts[np.array(tris)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    flip = np.einsum("fi,fi->f", n, tri.mean(axis=1) - centre) < 0
    n[flip] *= -1
    return tri, n


def test_projections_equal_all_pairs_search():
    """Tree-based candidates give exactly the all-pairs narrow-phase result (three spheres, some overlapping)."""
    parts = [_sphere_surface(8, 12, np.array(c), 1.0) for c in [(0, 0, 0), (0.3, 0.1, 1.8), (2.1, 0, 0.2)]]
    tri = np.concatenate([p[0] for p in parts])
    tn = np.concatenate([p[1] for p in parts])
    tb = np.repeat([1, 2, 3], [len(p[0]) for p in parts])
    bary = np.array([[1 / 3, 1 / 3, 1 / 3], [0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.2, 0.2, 0.6]])
    qx = np.einsum("qk,fki->fqi", bary, tri).reshape(-1, 3)
    qn = np.repeat(tn, 4, axis=0)
    qb = np.repeat(tb, 4)
    h = np.full(len(qx), 0.3)
    delta = 0.25 * np.ones(len(qx))
    f, lam, n, g = find_projections(qx, qn, qb, delta, h, tri, tn, tb)
    # brute force: every facet of every other body is a candidate
    cq, cf = [], []
    for q in range(len(qx)):
        others = np.flatnonzero(tb != qb[q])
        cq.append(np.full(len(others), q))
        cf.append(others)
    cq, cf = np.concatenate(cq), np.concatenate(cf)
    offsets = np.searchsorted(cq, np.arange(len(qx) + 1)).astype(np.int64)
    bf, bl, bn, bg = np.full(len(qx), -1), np.zeros((len(qx), 3)), np.zeros((len(qx), 3)), np.zeros(len(qx))
    _narrow(qx, qn, delta, h, np.arange(len(qx)), offsets, cf.astype(np.int64), np.zeros(0), tri, tn, 0.7, bf, bl, bn,
            bg)
    assert np.count_nonzero(f >= 0) > 20
    assert np.array_equal(f, bf)
    assert np.allclose(g, bg) and np.allclose(lam, bl) and np.allclose(n, bn)
    assert np.all(tb[f[f >= 0]] != qb[f >= 0])  # never the own body
    # overlapping spheres 1 and 2 (centre distance 1.83 < 2): some points penetrate (g < 0)
    assert g[f >= 0].min() < 0
    # the gap is the signed distance: for points of sphere 1 paired with sphere 2, compare with the exact sphere
    sel = (qb == 1) & (f >= 0) & (tb[np.maximum(f, 0)] == 2)
    exact = np.linalg.norm(qx[sel] - np.array([0.3, 0.1, 1.8]), axis=1) - 1.0
    assert np.max(np.abs(g[sel] - exact)) < 0.05  # polyhedral approximation of the sphere


def _three_spheres():
    """Triangles, outward normals and bodies of three unit spheres, two of them overlapping."""
    parts = [_sphere_surface(8, 12, np.array(c), 1.0) for c in [(0, 0, 0), (0.3, 0.1, 1.8), (2.1, 0, 0.2)]]
    tb = np.repeat([1, 2, 3], [len(p[0]) for p in parts])
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]), tb


def _normals_like(tri, tn0):
    """Unit normals of ``tri`` oriented as the reference normals ``tn0``."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    n[np.einsum("fi,fi->f", n, tn0) < 0] *= -1
    return n


def test_grouping_by_point_is_the_stable_sort():
    rng = np.random.default_rng(5)
    cq = rng.integers(0, 50, 2000)
    cf = rng.integers(0, 10**6, 2000)
    offsets, grouped = _group_by_point(cq, cf, 60)
    order = np.argsort(cq, kind="stable")
    assert np.array_equal(grouped, cf[order])
    assert np.array_equal(offsets, np.searchsorted(cq[order], np.arange(61)))


def test_candidates_with_a_skin_hold_while_nodes_move_less_than_half_of_it():
    """The facets within delta + s of each point at one state project exactly as a full search at states
    whose nodes all moved by less than s / 2 (lists.py)."""
    tri0, tn0, tb = _three_spheres()
    bary = np.array([[1 / 3, 1 / 3, 1 / 3], [0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.2, 0.2, 0.6]])
    qb = np.repeat(tb, 4)
    qx0 = np.einsum("qk,fki->fqi", bary, tri0).reshape(-1, 3)
    h = np.full(len(qx0), 0.3)
    delta, skin = 0.25 * np.ones(len(qx0)), 0.2
    kept = find_candidates(qx0, qb, delta + skin, tri0, tb, exact=True)
    assert len(kept[1]) > len(find_candidates(qx0, qb, delta, tri0, tb, exact=True)[1])
    assert len(kept[1]) < len(find_candidates(qx0, qb, delta + skin, tri0, tb)[1])  # exact: fewer than centroids
    toward = np.array([-2.1, 0.0, -0.2]) / np.linalg.norm([2.1, 0.0, 0.2])  # sphere 3 towards sphere 1

    def moved(shift):
        """Sphere 3 translated by ``shift`` towards sphere 1: the nodes move by exactly ``shift``."""
        tri = tri0.copy()
        tri[tb == 3] += shift * toward
        qx, tn = np.einsum("qk,fki->fqi", bary, tri).reshape(-1, 3), _normals_like(tri, tn0)
        qn = np.repeat(tn, 4, axis=0)
        return (find_projections(qx, qn, qb, delta, h, tri, tn, tb), project(kept, qx, qn, delta, h, tri, tn),
                lambda bound: project(kept, qx, qn, delta, h, tri, tn, approach=bound))

    for shift in (0.0, 0.25 * skin, 0.45 * skin):
        full, reused, bounded = moved(shift)
        for a, b, c in zip(full, reused, bounded(shift)):
            assert np.array_equal(a, b)
            assert np.array_equal(a, c)  # skipping what cannot have come within delta changes nothing
    # (sphere 3 approached the others by exactly ``shift``: the tightest valid bound)
    # the bound is used: claiming no approach after a move of 0.45 s skips facets that did come within delta
    assert np.count_nonzero(bounded(0.0)[0] >= 0) < np.count_nonzero(full[0] >= 0)
    assert np.count_nonzero((full[0] >= 0) & (qb == 3)) > np.count_nonzero((moved(0.0)[0][0] >= 0) & (qb == 3))
    # beyond the skin the kept lists miss facets that came within reach: the comparison can fail
    full, reused, _ = moved(1.5 * skin)
    assert np.count_nonzero(full[0] >= 0) > np.count_nonzero(reused[0] >= 0)


def test_same_body_never_contacts_itself():
    """Two overlapping sphere surfaces tagged as one body: no contact; as two bodies: contact."""
    a, b = _sphere_surface(8, 12, np.zeros(3), 1.0), _sphere_surface(8, 12, np.array([0, 0, 1.9]), 1.0)
    tri, tn = np.concatenate([a[0], b[0]]), np.concatenate([a[1], b[1]])
    qx = tri.mean(axis=1)
    h = np.full(len(qx), 0.3)
    for body, expect in [(np.ones(len(tri), int), 0), (np.repeat([1, 2], len(a[0])), 1)]:
        f, _, _, _ = find_projections(qx, tn, body, 0.3 * np.ones(len(qx)), h, tri, tn, body)
        assert (np.count_nonzero(f >= 0) > 0) == bool(expect)


def test_body_boxes_bound_their_facets():
    rng = np.random.default_rng(1)
    tri = rng.standard_normal((50, 3, 3))
    body = rng.integers(1, 5, 50)
    ids, lo, hi = body_boxes(tri, body)
    for k, b in enumerate(ids):
        pts = tri[body == b].reshape(-1, 3)
        assert np.allclose(lo[k], pts.min(axis=0)) and np.allclose(hi[k], pts.max(axis=0))


def test_mesh_search_excludes_self_and_is_tag_symmetric():
    """On a DOLFINx mesh: one body made of two touching blocks finds no contact; as two bodies it does."""
    from dolfinx import fem, mesh as dmesh

    from fem_app.compress.contact import ParticleContact
    from support.contact_meshes import box_body, join_bodies, place

    b = box_body(2)
    msh, ct, ft = join_bodies(MPI.COMM_SELF, [place(b), place(b, (0.1, 0.2, 1.0))])
    V = fem.VectorFunctionSpace(msh, ("Lagrange", 1))
    u, up = fem.Function(V), fem.Function(V)
    pc = ParticleContact(msh, ct, ft, V, 1e3, 0.3)
    assert pc.search(u, up).points > 0
    one = dmesh.meshtags(msh, 3, ct.indices, np.ones_like(ct.values))
    one_f = dmesh.meshtags(msh, 2, ft.indices, np.ones_like(ft.values))
    pc1 = ParticleContact(msh, one, one_f, V, 1e3, 0.3)
    assert pc1.search(u, up).points == 0


def _uv_sphere(n_theta, n_phi):
    """Unit UV sphere as (points, triangles of point ids), outward orientation."""
    th = np.linspace(0, np.pi, n_theta + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    pts = [[0, 0, 1.0]] + [[np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)] for t in th for p in ph]
    pts.append([0, 0, -1.0])
    tris = [[0, 1 + j, 1 + (j + 1) % n_phi] for j in range(n_phi)]
    for i in range(len(th) - 1):
        for j in range(n_phi):
            a, b = 1 + i * n_phi + j, 1 + i * n_phi + (j + 1) % n_phi
            tris += [[a, a + n_phi, b], [b, a + n_phi, b + n_phi]]
    base, last = 1 + (len(th) - 1) * n_phi, len(pts) - 1
    tris += [[base + j, last, base + (j + 1) % n_phi] for j in range(n_phi)]
    return np.array(pts), np.array(tris)


def _normals_and_areas(pts, tris):
    tri = pts[tris]
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cr, axis=1)
    n = cr / area2[:, None]
    n[np.einsum("fi,fi->f", n, tri.mean(axis=1)) < 0] *= -1  # outward (centred at the origin)
    return n, 0.5 * area2


def test_corner_normals_are_continuous_and_approach_the_exact_sphere_normal():
    """On a faceted sphere, sum_j lambda_j n_(f,j) is the same on both sides of every edge and its
    angle to the exact normal y/|y| is far below the facet normal's and shrinks with refinement."""
    from fem_app.compress.contact.surface import corner_normals

    rng = np.random.default_rng(2)
    errs = []
    for n_theta, n_phi in ((8, 16), (16, 32)):
        pts, tris = _uv_sphere(n_theta, n_phi)
        tri_n, area = _normals_and_areas(pts, tris)
        cn = corner_normals(tris, tri_n, area)
        assert np.allclose(np.linalg.norm(cn, axis=2), 1.0)
        # continuity: a vertex shared by two facets has one corner normal (smooth surface, no crease)
        f, c = np.divmod(np.argsort(tris.ravel(), kind="stable"), 3)
        v = tris[f, c]
        same = v[1:] == v[:-1]
        assert np.allclose(cn[f[1:], c[1:]][same], cn[f[:-1], c[:-1]][same], atol=1e-14)
        lam = rng.dirichlet(np.ones(3), size=len(tris))
        y = np.einsum("fj,fji->fi", lam, pts[tris])
        ns = np.einsum("fj,fji->fi", lam, cn)
        ns /= np.linalg.norm(ns, axis=1)[:, None]
        exact = y / np.linalg.norm(y, axis=1)[:, None]
        angle = np.arccos(np.clip(np.einsum("fi,fi->f", ns, exact), -1, 1))
        angle_facet = np.arccos(np.clip(np.einsum("fi,fi->f", tri_n, exact), -1, 1))
        assert angle.max() < 0.5 * angle_facet.max()
        errs.append(angle.max())
    assert errs[1] < 0.6 * errs[0]


def test_corner_normals_keep_the_face_normals_of_a_cube():
    """At the 90 degree edges of a cube no facet crosses the crease angle: every corner normal is its face's normal."""
    from fem_app.compress.contact.surface import corner_normals

    pts = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]) - 0.5
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    tris = np.array([t for a, b, c, d in quads for t in ([a, b, c], [a, c, d])])
    tri_n, area = _normals_and_areas(pts, tris)
    cn = corner_normals(tris, tri_n, area)
    assert np.allclose(cn, tri_n[:, None, :], atol=1e-14)


def _search_path(comm, skin, steps=16, drift=0.0):
    """Reports and contact points of ParticleContact searches along a path that presses the upper of two
    blocks 0.4 down and slides it 0.2 (0.025 and 0.0125 per search; the skin is 0.5 x 0.43), both blocks
    moving down by a further ``drift`` per search."""
    from dolfinx import fem

    from fem_app.compress.contact import ParticleContact
    from support.contact_meshes import box_body, join_bodies, place

    b = box_body(4)
    msh, ct, ft = join_bodies(comm, [place(b), place(b, (0.2, 0.1, 1.02))])
    V = fem.VectorFunctionSpace(msh, ("Lagrange", 1))
    x = V.tabulate_dof_coordinates()
    top = x[:, 2] > 1.01
    u, up = fem.Function(V), fem.Function(V)
    pc = ParticleContact(msh, ct, ft, V, 1e3, 0.3, friction=0.1, search_skin=skin)
    out = []
    for k in range(steps + 1):
        a = u.x.array.reshape(-1, 3)
        t = k / steps
        a[:, 0] = 0.01 * t * np.sin(3 * x[:, 1] + x[:, 2])
        a[:, 2] = 0.0
        a[top, 2] = -0.4 * t
        a[top, 0] += 0.2 * t * x[top, 1]
        a[:, 2] -= drift * k
        u.x.scatter_forward()
        rep = pc.search(u, up)
        p = pc._pts
        rows = np.column_stack([p.nodes, p.qi])
        o = np.lexsort(rows.T[::-1])  # in global node ids: independent of the working-surface order
        out.append((rep, rows[o], p.lam[o], p.n[o], p.owned[o], pc.keys.copy()))
    return pc, out


@pytest.mark.parametrize("drift", [0.0, 0.1])
def test_kept_candidate_lists_give_the_full_search_along_a_path(drift):
    """ParticleContact with a search skin finds the same points, reports and matrix pattern as full searches,
    and rebuilds its lists only when the blocks may have approached each other by more than 0.9 of the skin.
    A common drift of 0.1 per search (every node moves more than 0.45 skin each time) changes neither:
    the lists follow the blocks' relative motion (lists.py)."""
    full_pc, full = _search_path(MPI.COMM_SELF, 0.0, drift=drift)
    pc, kept = _search_path(MPI.COMM_SELF, 0.5, drift=drift)
    assert full_pc.list_builds == len(full)
    assert 2 <= pc.list_builds < len(kept) / 2
    # points come and go along the path: the lists are exercised, not only kept
    assert any(r[0].new_points > 0 for r in full[1:]) and any(r[0].lost_points > 0 for r in full[1:])
    for a, b in zip(full, kept):
        assert a[0] == b[0]
        for x, y in zip(a[1:], b[1:]):
            assert np.array_equal(x, y)
