"""Contact search on the current (deformed) surfaces: broad phase, mid phase, narrow phase.

1. Broad phase (bodies): per-body axis-aligned boxes of the current facets, inflated by
   the margin delta; candidate body pairs from a cKDTree on box centres
   (``query_pairs`` with r = 2 r_max + delta, r_max the largest box half-diagonal),
   then the exact box-overlap test. A body is never paired with itself.
2. Mid phase (facets): for each candidate body pair and direction, the points of one
   body inside the other's inflated box are queried against cKDTrees of the other body's
   facet centroids (one per facet size class) with ``sparse_distance_matrix`` (radius
   delta + rho, rho the centroid-to-vertex distance): (point, facet) candidates, never of
   the same body.
3. Narrow phase (numba): the closest point y on each candidate P1 triangle (Ericson,
   Real-Time Collision Detection, 2005, sec. 5.1.5: Voronoi regions of vertices, edges
   and face), with barycentrics (the P1 basis values at Y). The closest facet wins (ties
   at an edge or vertex: the better aligned one); n_y is the pseudo-normal of the closest
   feature (normalised sum of the normals of the candidate facets at the minimal distance,
   after Baerentzen & Aanaes, IEEE TVCG 2005). Filters: |y - x| < delta; opposing normals
   n_x . n_y < 0; for |y - x| > 1e-8 h the direction test |(y - x) . n_y| >= cos_min |y - x|
   (rejects oblique edge/vertex hits).

The contact normal of a point is n = s (y - x)/|y - x| (the signed-distance direction,
continuous across edges), s = +1 when x is outside the opposite body ((x - y) . n_y > 0)
and -1 when it penetrates; for |y - x| <= 1e-8 h it is -n_y. The gap is g = (y - x) . n,
the signed distance (> 0 apart). :class:`~.particle_contact.ParticleContact` keeps the
projection but by default replaces this normal by the smoothed surface normal.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import cKDTree


TIE = 1e-9  # facets within TIE x h of the nearest distance are the closest feature's (narrow phase)


def within_reach(distance, approach, qp_delta, qp_h):
    """Whether a facet at ``distance`` from a point when measured can lie within ``qp_delta`` of it after
    the point and the facet approached each other by at most ``approach`` (distance - approach <= delta
    + 2 TIE h); those farther can neither be accepted nor tie with an accepted facet (:func:`_narrow`
    skips them)."""
    return distance - approach <= qp_delta + 2.0 * TIE * qp_h


@numba.njit(cache=True, inline="always")
def _closest(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Barycentrics (l_a, l_b, l_c) of the point of triangle abc closest to p (Ericson 5.1.5), scalar form."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return 1.0, 0.0, 0.0
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return 1.0 - v, v, 0.0
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return 1.0 - w, 0.0, w
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 0.0, 1.0 - w, w
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return 1.0 - v - w, v, w


@numba.njit(cache=True)
def closest_point_triangle(p, a, b, c):
    """Closest point of triangle (a, b, c) to p and its barycentrics (l_a, l_b, l_c) (Ericson 5.1.5)."""
    la, lb, lc = _closest(p[0], p[1], p[2], a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2])
    return la * a + lb * b + lc * c, la, lb, lc


@numba.njit(cache=True)
def _narrow(qp_x, qp_n, qp_delta, qp_h, rows, offsets, cand_f, lower, tri, tri_n, cos_min, best_f, best_bary, best_n,
            best_g):
    """Closest valid candidate facet per quadrature point (module docstring, step 3).

    Point q (the q-th row of the ``qp_*`` arrays) has the candidates
    cand_f[offsets[r]:offsets[r+1]], r = rows[q]. The inside/outside sign and
    the filters use the pseudo-normal of the closest feature: the sum of the normals of all
    candidate facets at the minimal distance (one facet for a face point, both facets of
    an edge, the facets around a vertex), so a point beside an edge is not taken as inside.
    A candidate whose distance is known to be at least ``lower[k]`` > delta_q + 2 TIE h is
    skipped (:func:`within_reach`; an empty ``lower``: no bound).
    """
    nq = qp_x.shape[0]
    bounded = len(lower) > 0
    kmax = 0
    for q in range(nq):
        kmax = max(kmax, offsets[rows[q] + 1] - offsets[rows[q]])
    dist = np.empty(kmax)
    ys = np.empty((kmax, 3))
    bs = np.empty((kmax, 3))
    for q in range(nq):
        k0, k1 = offsets[rows[q]], offsets[rows[q] + 1]
        if k1 == k0:
            continue
        px, py, pz = qp_x[q, 0], qp_x[q, 1], qp_x[q, 2]
        tol = TIE * qp_h[q]
        far = qp_delta[q] + 2.0 * tol
        dmin = np.inf
        for k in range(k0, k1):
            if bounded and lower[k] > far:
                dist[k - k0] = np.inf
                continue
            f = cand_f[k]
            t = tri[f]
            j = k - k0
            la, lb, lc = _closest(px, py, pz, t[0, 0], t[0, 1], t[0, 2], t[1, 0], t[1, 1], t[1, 2],
                                  t[2, 0], t[2, 1], t[2, 2])
            yx = la * t[0, 0] + lb * t[1, 0] + lc * t[2, 0]
            yy = la * t[0, 1] + lb * t[1, 1] + lc * t[2, 1]
            yz = la * t[0, 2] + lb * t[1, 2] + lc * t[2, 2]
            dk = np.sqrt((yx - px) ** 2 + (yy - py) ** 2 + (yz - pz) ** 2)
            dist[j] = dk
            ys[j, 0], ys[j, 1], ys[j, 2] = yx, yy, yz
            bs[j, 0], bs[j, 1], bs[j, 2] = la, lb, lc
            if dk < dmin:
                dmin = dk
        if dmin >= qp_delta[q]:
            continue
        pnx, pny, pnz = 0.0, 0.0, 0.0
        kbest = -1
        albest = -1.0
        for k in range(k0, k1):
            j = k - k0
            if dist[j] <= dmin + tol:
                f = cand_f[k]
                pnx += tri_n[f, 0]
                pny += tri_n[f, 1]
                pnz += tri_n[f, 2]
                al = abs((ys[j, 0] - px) * tri_n[f, 0] + (ys[j, 1] - py) * tri_n[f, 1] + (ys[j, 2] - pz) * tri_n[f, 2])
                if al > albest:
                    albest = al
                    kbest = k
        pl = np.sqrt(pnx * pnx + pny * pny + pnz * pnz)
        pnx, pny, pnz = pnx / pl, pny / pl, pnz / pl
        if qp_n[q, 0] * pnx + qp_n[q, 1] * pny + qp_n[q, 2] * pnz >= 0.0:
            continue
        j = kbest - k0
        dx, dy, dz = ys[j, 0] - px, ys[j, 1] - py, ys[j, 2] - pz
        dn = dx * pnx + dy * pny + dz * pnz
        tiny = dmin <= 1e-8 * qp_h[q]
        if not tiny and abs(dn) < cos_min * dmin:
            continue
        best_f[q] = cand_f[kbest]
        best_bary[q, 0], best_bary[q, 1], best_bary[q, 2] = bs[j, 0], bs[j, 1], bs[j, 2]
        if tiny:
            best_n[q, 0], best_n[q, 1], best_n[q, 2] = -pnx, -pny, -pnz
            best_g[q] = 0.0
        else:
            s = 1.0 if -dn > 0.0 else -1.0
            best_n[q, 0], best_n[q, 1], best_n[q, 2] = s * dx / dmin, s * dy / dmin, s * dz / dmin
            best_g[q] = s * dmin


@numba.njit(cache=True)
def _group_by_point(cq, cf, nq):
    """(offsets (nq + 1,), facets grouped by point): a stable counting sort of the pairs (cq, cf) on cq.

    The same order as ``cf[np.argsort(cq, kind="stable")]``, in O(n + nq) rather than O(n log n).
    """
    offsets = np.zeros(nq + 1, dtype=np.int64)
    for k in range(len(cq)):
        offsets[cq[k] + 1] += 1
    for q in range(nq):
        offsets[q + 1] += offsets[q]
    fill = offsets[:-1].copy()
    out = np.empty(len(cf), dtype=np.int64)
    for k in range(len(cq)):
        q = cq[k]
        out[fill[q]] = cf[k]
        fill[q] += 1
    return offsets, out


@numba.njit(cache=True)
def _within(qp_x, qp_delta, offsets, cand_f, tri):
    """(offsets, facets, distances) of the candidates whose triangle lies within qp_delta[q] of point q (exact distance)."""
    nq = qp_x.shape[0]
    keep = np.zeros(len(cand_f), dtype=np.bool_)
    dist = np.empty(len(cand_f))
    out_off = np.zeros(nq + 1, dtype=np.int64)
    for q in range(nq):
        px, py, pz = qp_x[q, 0], qp_x[q, 1], qp_x[q, 2]
        d2max = qp_delta[q] * qp_delta[q]
        count = 0
        for k in range(offsets[q], offsets[q + 1]):
            t = tri[cand_f[k]]
            la, lb, lc = _closest(px, py, pz, t[0, 0], t[0, 1], t[0, 2], t[1, 0], t[1, 1], t[1, 2],
                                  t[2, 0], t[2, 1], t[2, 2])
            dx = la * t[0, 0] + lb * t[1, 0] + lc * t[2, 0] - px
            dy = la * t[0, 1] + lb * t[1, 1] + lc * t[2, 1] - py
            dz = la * t[0, 2] + lb * t[1, 2] + lc * t[2, 2] - pz
            d2 = dx * dx + dy * dy + dz * dz
            if d2 <= d2max:
                keep[k] = True
                dist[k] = np.sqrt(d2)
                count += 1
        out_off[q + 1] = out_off[q] + count
    return out_off, cand_f[keep], dist[keep]


def body_boxes(tri: np.ndarray, body: np.ndarray):
    """(ids, lo, hi): axis-aligned box of the facets of each body (``tri`` (nf,3,3))."""
    order = np.argsort(body, kind="stable")
    b = body[order]
    ids, start = np.unique(b, return_index=True)
    tlo = tri[order].min(axis=1)
    thi = tri[order].max(axis=1)
    return ids, np.minimum.reduceat(tlo, start, axis=0), np.maximum.reduceat(thi, start, axis=0)


def candidate_body_pairs(ids, lo, hi, delta: float) -> np.ndarray:
    """(np, 2) sorted pairs of distinct body ids whose boxes inflated by delta/2 overlap (step 1)."""
    if len(ids) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    lo = lo - 0.5 * delta
    hi = hi + 0.5 * delta
    centre = 0.5 * (lo + hi)
    rmax = 0.5 * np.linalg.norm(hi - lo, axis=1).max()
    pairs = cKDTree(centre).query_pairs(2.0 * rmax + 1e-12, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    ok = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    out = np.sort(np.column_stack([ids[i[ok]], ids[j[ok]]]), axis=1)
    return out.astype(np.int64)


def _size_classes(values: np.ndarray, ratio: float = 2.0) -> np.ndarray:
    """Class index of each value: values within a factor ``ratio`` share a class."""
    vmin = max(float(values.min()), 1e-300)
    return np.floor(np.log(np.maximum(values, vmin) / vmin) / np.log(ratio)).astype(np.int64)


def _candidates(qp_x, qp_body, qp_delta, tri, tri_body, bpairs, lo, hi, ids):
    """(point, facet) candidate pairs of the mid phase (module docstring, step 2).

    For every body b with candidate partners: the points of its partner bodies inside b's box
    inflated by their margin are queried together (``sparse_distance_matrix``) against
    cKDTrees of b's facet centroids, one tree per facet size class (centroid-to-vertex radius
    rho within a factor 2), with radius max(delta) + max(rho) of that class, and a pair is kept
    when the centroid is within delta + rho of the point (a necessary condition for the facet
    to lie within delta). Only facets of the other body of a candidate pair are ever visited,
    so self-contact never enters.
    """
    slot = {int(b): k for k, b in enumerate(ids)}
    cen = tri.mean(axis=1)
    rho = np.linalg.norm(tri - cen[:, None, :], axis=2).max(axis=1)
    fclass = _size_classes(rho)

    def groups(keys):
        order = np.argsort(keys, kind="stable")
        uk, st = np.unique(keys[order], return_index=True)
        en = np.r_[st[1:], len(order)]
        return {int(k): order[s:e] for k, s, e in zip(uk, st, en)}

    q_of_body = groups(qp_body)
    f_of_body = groups(tri_body)
    trees = {}

    def facet_trees(body):
        if body not in trees:
            fs = f_of_body.get(body, np.zeros(0, np.int64))
            trees[body] = [(fs[fclass[fs] == c], cKDTree(cen[fs[fclass[fs] == c]]), float(rho[fs[fclass[fs] == c]].max()))
                           for c in np.unique(fclass[fs])]
        return trees[body]

    # per facet body q, the points of all its partner bodies in one query per size class
    both = np.concatenate([bpairs, bpairs[:, ::-1]])  # (point body, facet body), both directions
    both = both[np.lexsort((both[:, 0], both[:, 1]))]
    empty = np.zeros(0, np.int64)
    out_q, out_f = [], []
    starts = np.flatnonzero(np.r_[True, both[1:, 1] != both[:-1, 1]])
    for s0, s1 in zip(starts, np.r_[starts[1:], len(both)]):
        q = int(both[s0, 1])
        idx = np.concatenate([q_of_body.get(int(p), empty) for p in both[s0:s1, 0]])
        if len(idx) == 0:
            continue
        k = slot[q]
        d = qp_delta[idx, None]
        idx = idx[np.all((qp_x[idx] >= lo[k] - d) & (qp_x[idx] <= hi[k] + d), axis=1)]
        if len(idx) == 0:
            continue
        qtree = cKDTree(qp_x[idx])
        dq = float(qp_delta[idx].max())
        for fs, ftree, rmax in facet_trees(q):
            sdm = qtree.sparse_distance_matrix(ftree, dq + rmax, output_type="ndarray")
            qs, fsel = idx[sdm["i"]], fs[sdm["j"]]
            # the tree radius is the class's largest; a facet farther than delta_q + rho_f
            # from its centroid is farther than delta_q from the point (the slack keeps the
            # narrow phase's 1e-9 h ties): dropping it cannot change the result
            near = sdm["v"] <= (qp_delta[qs] + rho[fsel]) * (1.0 + 1e-6)
            out_q.append(qs[near])
            out_f.append(fsel[near])
    if not out_q:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(out_q).astype(np.int64), np.concatenate(out_f).astype(np.int64)


def find_candidates(qp_x, qp_body, qp_delta, tri, tri_body, qp_facet=None, wanted=None, exact=False):
    """Broad and mid phase (module docstring, steps 1-2): candidate facets of every quadrature point.

    Returns (offsets (nq + 1,), facets, distances): the candidates of point q are
    ``facets[offsets[q]:offsets[q + 1]]``, every facet of another body that can lie within
    ``qp_delta[q]`` of the point (a superset: centroid within delta + rho; distances None),
    or with ``exact`` only those that do, with their closest-point distances (<= delta).
    ``wanted`` and ``qp_facet`` as in :func:`find_projections`.
    """
    nq = len(qp_x)
    none = np.zeros(nq + 1, dtype=np.int64), np.zeros(0, dtype=np.int64), (np.zeros(0) if exact else None)
    if nq == 0 or len(tri) == 0:
        return none
    dmax = float(qp_delta.max())
    ids, lo, hi = body_boxes(tri, tri_body)
    bpairs = candidate_body_pairs(ids, lo, hi, dmax)
    if len(bpairs) == 0:
        return none
    cq, cf = _candidates(qp_x, qp_body, qp_delta, tri, tri_body, bpairs, lo, hi, ids)
    if wanted is not None and len(cq):
        # points of unwanted facets: only those with a wanted candidate facet
        need = np.zeros(nq, dtype=bool)
        need[cq[wanted[cf]]] = True
        need |= wanted[qp_facet]
        sel = need[cq]
        cq, cf = cq[sel], cf[sel]
    grouped = _group_by_point(cq, cf, nq)
    if exact:
        return _within(np.ascontiguousarray(qp_x), np.ascontiguousarray(qp_delta, dtype=float), *grouped,
                       np.ascontiguousarray(tri))
    return grouped + (None,)


def project(candidates, qp_x, qp_n, qp_delta, qp_h, tri, tri_n, cos_min: float = 0.7, rows=None, approach=None):
    """Narrow phase (module docstring, step 3) over ``candidates`` = (offsets, facets, distances) of
    :func:`find_candidates`.

    Returns (facet (nq,) index into ``tri`` or -1, barycentrics (nq,3), normal n (nq,3), gap g (nq,)).
    Candidates found with a larger ``qp_delta`` (a skin) give the same result: only facets
    within ``qp_delta`` of the point are accepted. ``rows`` (nq,): the candidate row of each
    point (default: point q has row q). ``approach``: the most any point and candidate triangle
    can have approached each other since the candidates' distances were measured (2 x the
    largest node move, or less, lists.py); a distance then is at least the stored one - approach,
    and candidates farther than delta by that bound are skipped (the same result, cheaper; None
    or no distances: every candidate is projected).
    """
    nq = len(qp_x)
    best_f = np.full(nq, -1, dtype=np.int64)
    best_bary = np.zeros((nq, 3))
    best_n = np.zeros((nq, 3))
    best_g = np.zeros(nq)
    offsets, cf, dist = candidates
    if nq == 0 or len(cf) == 0:
        return best_f, best_bary, best_n, best_g
    rows = np.arange(nq) if rows is None else np.ascontiguousarray(rows, dtype=np.int64)
    lower = np.zeros(0) if dist is None or approach is None else dist - approach
    _narrow(
        np.ascontiguousarray(qp_x), np.ascontiguousarray(qp_n), np.ascontiguousarray(qp_delta, dtype=float),
        np.ascontiguousarray(qp_h, dtype=float), rows, offsets, cf, lower, np.ascontiguousarray(tri),
        np.ascontiguousarray(tri_n), float(cos_min), best_f, best_bary, best_n, best_g,
    )
    return best_f, best_bary, best_n, best_g


def find_projections(qp_x, qp_n, qp_body, qp_delta, qp_h, tri, tri_n, tri_body, cos_min: float = 0.7,
                     qp_facet=None, wanted=None):
    """Closest valid opposite facet of every quadrature point (module docstring): :func:`project` of
    :func:`find_candidates`.

    Returns (facet (nq,) index into ``tri`` or -1, barycentrics (nq,3), normal n (nq,3), gap g (nq,)).

    ``wanted`` (nf,) bool with ``qp_facet`` (nq,) the facet of each point: only the pairs
    (point, facet) with the point's facet or the opposite facet wanted are asked for (under
    MPI: those touching a row the rank owns). The result is exact for them: a point of an
    unwanted facet is projected (over all its candidates, of every body: skipping a body
    pair would change the closest facet of such a point) only when one of its candidates is
    wanted; the other points get -1 without a narrow phase.
    """
    cand = find_candidates(qp_x, qp_body, qp_delta, tri, tri_body, qp_facet=qp_facet, wanted=wanted)
    return project(cand, qp_x, qp_n, qp_delta, qp_h, tri, tri_n, cos_min)
