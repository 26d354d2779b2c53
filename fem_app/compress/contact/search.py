"""Contact search on the current (deformed) surfaces: broad phase, mid phase, narrow phase.

1. Broad phase (bodies): per-body axis-aligned boxes of the current facets, inflated by
   the margin delta; candidate body pairs from a cKDTree on box centres
   (``query_pairs`` with r = 2 r_max + delta, r_max the largest box half-diagonal),
   then the exact box-overlap test. A body is never paired with itself.
2. Mid phase (facets): points outside the inflated boxes of their body's partners are
   dropped; cKDTrees over facet centroids and points, grouped in size classes, give with
   ``sparse_distance_matrix`` (radius delta + rho, rho the centroid-to-vertex distance)
   the (point, facet) candidates; same-body facets and facets of body pairs rejected by
   the broad phase are dropped.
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
the signed distance (> 0 apart).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import cKDTree


@numba.njit(cache=True)
def closest_point_triangle(p, a, b, c):
    """Closest point of triangle (a, b, c) to p and its barycentrics (l_a, l_b, l_c) (Ericson 5.1.5)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = ab @ ap
    d2 = ac @ ap
    if d1 <= 0.0 and d2 <= 0.0:
        return a.copy(), 1.0, 0.0, 0.0
    bp = p - b
    d3 = ab @ bp
    d4 = ac @ bp
    if d3 >= 0.0 and d4 <= d3:
        return b.copy(), 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a + v * ab, 1.0 - v, v, 0.0
    cp = p - c
    d5 = ab @ cp
    d6 = ac @ cp
    if d6 >= 0.0 and d5 <= d6:
        return c.copy(), 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a + w * ac, 1.0 - w, 0.0, w
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return b + w * (c - b), 0.0, 1.0 - w, w
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return a + ab * v + ac * w, 1.0 - v - w, v, w


@numba.njit(cache=True)
def _narrow(qp_x, qp_n, qp_delta, qp_h, offsets, cand_f, tri, tri_n, cos_min, best_f, best_bary, best_n, best_g):
    """Closest valid candidate facet per quadrature point (module docstring, step 3).

    Candidates of point q are cand_f[offsets[q]:offsets[q+1]]. The inside/outside sign and
    the filters use the pseudo-normal of the closest feature: the sum of the normals of all
    candidate facets at the minimal distance (one facet for a face point, both facets of
    an edge, the facets around a vertex), so a point beside an edge is not taken as inside.
    """
    nq = qp_x.shape[0]
    for q in range(nq):
        k0, k1 = offsets[q], offsets[q + 1]
        if k1 == k0:
            continue
        x = qp_x[q]
        tol = 1e-9 * qp_h[q]
        dmin = np.inf
        dist = np.empty(k1 - k0)
        ys = np.empty((k1 - k0, 3))
        bs = np.empty((k1 - k0, 3))
        for k in range(k0, k1):
            f = cand_f[k]
            y, la, lb, lc = closest_point_triangle(x, tri[f, 0], tri[f, 1], tri[f, 2])
            d = y - x
            dk = np.sqrt(d @ d)
            dist[k - k0] = dk
            ys[k - k0] = y
            bs[k - k0, 0] = la
            bs[k - k0, 1] = lb
            bs[k - k0, 2] = lc
            if dk < dmin:
                dmin = dk
        if dmin >= qp_delta[q]:
            continue
        pn = np.zeros(3)
        kbest = -1
        albest = -1.0
        for k in range(k0, k1):
            if dist[k - k0] <= dmin + tol:
                f = cand_f[k]
                pn += tri_n[f]
                al = abs((ys[k - k0] - x) @ tri_n[f])
                if al > albest:
                    albest = al
                    kbest = k
        pn /= np.sqrt(pn @ pn)
        if qp_n[q] @ pn >= 0.0:
            continue
        d = ys[kbest - k0] - x
        tiny = dmin <= 1e-8 * qp_h[q]
        if not tiny and abs(d @ pn) < cos_min * dmin:
            continue
        best_f[q] = cand_f[kbest]
        best_bary[q] = bs[kbest - k0]
        if tiny:
            best_n[q] = -pn
            best_g[q] = 0.0
        else:
            s = 1.0 if (-d) @ pn > 0.0 else -1.0
            best_n[q] = s * d / dmin
            best_g[q] = s * dmin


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

    Points are first restricted to those inside the box (inflated by their margin) of a
    body paired with theirs; points and facets are then grouped in size classes (margin,
    and centroid-to-vertex radius rho, each within a factor 2) so every tree query uses a
    radius close to the points' own delta + rho instead of the global maximum.
    """
    slot = {int(b): k for k, b in enumerate(ids)}
    relevant = np.zeros(len(qp_x), dtype=bool)
    order = np.argsort(qp_body, kind="stable")
    qb_sorted = qp_body[order]
    bodies, starts = np.unique(qb_sorted, return_index=True)
    ends = np.r_[starts[1:], len(order)]
    span = {int(b): order[s:e] for b, s, e in zip(bodies, starts, ends)}
    for a, b in bpairs:
        for p, q in ((a, b), (b, a)):
            idx = span.get(int(p))
            if idx is None:
                continue
            k = slot[int(q)]
            d = qp_delta[idx, None]
            inside = np.all((qp_x[idx] >= lo[k] - d) & (qp_x[idx] <= hi[k] + d), axis=1)
            relevant[idx[inside]] = True
    qsel = np.flatnonzero(relevant)
    if len(qsel) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cen = tri.mean(axis=1)
    rho = np.linalg.norm(tri - cen[:, None, :], axis=2).max(axis=1)
    fclass = _size_classes(rho)
    qclass = _size_classes(qp_delta[qsel])
    out_q, out_f = [], []
    for qc in np.unique(qclass):
        qs = qsel[qclass == qc]
        qtree = cKDTree(qp_x[qs])
        dq = float(qp_delta[qs].max())
        for fc in np.unique(fclass):
            fs = np.flatnonzero(fclass == fc)
            sdm = qtree.sparse_distance_matrix(cKDTree(cen[fs]), dq + float(rho[fs].max()), output_type="ndarray")
            out_q.append(qs[sdm["i"]])
            out_f.append(fs[sdm["j"]])
    return np.concatenate(out_q).astype(np.int64), np.concatenate(out_f).astype(np.int64)


def find_projections(qp_x, qp_n, qp_body, qp_delta, qp_h, tri, tri_n, tri_body, cos_min: float = 0.7):
    """Closest valid opposite facet of every quadrature point (module docstring).

    Returns (facet (nq,) index into ``tri`` or -1, barycentrics (nq,3), normal n (nq,3), gap g (nq,)).
    """
    nq = len(qp_x)
    best_f = np.full(nq, -1, dtype=np.int64)
    best_bary = np.zeros((nq, 3))
    best_n = np.zeros((nq, 3))
    best_g = np.zeros(nq)
    if nq == 0 or len(tri) == 0:
        return best_f, best_bary, best_n, best_g
    dmax = float(qp_delta.max())
    ids, lo, hi = body_boxes(tri, tri_body)
    bpairs = candidate_body_pairs(ids, lo, hi, dmax)
    if len(bpairs) == 0:
        return best_f, best_bary, best_n, best_g
    cq, cf = _candidates(qp_x, qp_body, qp_delta, tri, tri_body, bpairs, lo, hi, ids)
    ba, bb = qp_body[cq], tri_body[cf]
    keep = ba != bb
    cq, cf, ba, bb = cq[keep], cf[keep], ba[keep], bb[keep]
    base = int(max(ids.max(), 0)) + 1
    allowed = bpairs[:, 0] * base + bpairs[:, 1]
    key = np.minimum(ba, bb) * base + np.maximum(ba, bb)
    keep = np.isin(key, allowed)
    cq, cf = cq[keep], cf[keep]
    order = np.argsort(cq, kind="stable")
    cq, cf = cq[order], cf[order]
    offsets = np.searchsorted(cq, np.arange(nq + 1)).astype(np.int64)
    _narrow(
        np.ascontiguousarray(qp_x), np.ascontiguousarray(qp_n), np.ascontiguousarray(qp_delta, dtype=float),
        np.ascontiguousarray(qp_h, dtype=float), offsets, cf, np.ascontiguousarray(tri), np.ascontiguousarray(tri_n),
        float(cos_min), best_f, best_bary, best_n, best_g,
    )
    return best_f, best_bary, best_n, best_g
