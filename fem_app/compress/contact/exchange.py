"""MPI: gather, on each rank, the surface facets of other ranks that its contact terms need.

Each rank adds the contact terms of the rows (P1 nodes) it owns, and evaluates every
contact point that touches such a row, whether the point's facet is local or not. A
rank r therefore needs (1) every facet with a vertex owned by r, and (2) every facet
within reach of those, reach = search margin + 2 x the largest facet size (the opposite
facet of any point within the margin of r's facets). Two rounds of ``alltoall``:

1. each rank sends to r its facets having a vertex owned by r;
2. r's per-body boxes (of its own and round-1 facets) are allgathered; each rank sends
   to r its facets whose box meets one of r's boxes inflated by the reach.

A rank never receives whole bodies it does not touch, and never the whole mesh. The
facets travel with their static data (:class:`~.surface.SurfaceFacets`); the nodal
displacements of the received cells are exchanged at every evaluation
(:meth:`SurfaceExchange.values`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from .search import body_boxes
from .surface import FACET_VERTS, SurfaceFacets


def _boxes_hit(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Mask of triangles (nf,3,3) whose boxes overlap any of the boxes (lo, hi)."""
    hit = np.zeros(len(tri), dtype=bool)
    if len(tri) == 0 or len(lo) == 0:
        return hit
    tlo, thi = tri.min(axis=1), tri.max(axis=1)
    cen = 0.5 * (tlo + thi)
    rt = 0.5 * np.linalg.norm(thi - tlo, axis=1).max()
    bc = 0.5 * (lo + hi)
    rb = 0.5 * np.linalg.norm(hi - lo, axis=1)
    tree = cKDTree(cen)
    for k in range(len(lo)):
        cand = np.asarray(tree.query_ball_point(bc[k], rb[k] + rt + 1e-12), dtype=np.int64)
        if len(cand):
            ok = np.all((tlo[cand] <= hi[k]) & (lo[k] <= thi[cand]), axis=1)
            hit[cand[ok]] = True
    return hit


@dataclasses.dataclass
class SurfaceExchange:
    """Send lists and received facets of one search (module docstring)."""

    comm: object
    send: list  # per rank: indices of local facets sent to it
    received: SurfaceFacets

    @classmethod
    def plan(cls, comm, local: SurfaceFacets, x_local: np.ndarray, node_starts: np.ndarray, reach: float):
        """Build the send lists from the local facets' current cell node positions ``x_local`` (nf,4,3)."""
        size, rank = comm.size, comm.rank
        r = np.arange(len(local.lf))
        fnodes = local.cell_nodes[r[:, None], FACET_VERTS[local.lf]]
        owner = np.searchsorted(node_starts, fnodes, side="right") - 1
        send1 = [np.flatnonzero(np.any(owner == q, axis=1)) if q != rank else np.zeros(0, np.int64)
                 for q in range(size)]
        got1 = comm.alltoall([(local.take(i), x_local[i]) for i in send1])
        # round 2: boxes of what each rank now holds
        held = [local] + [g[0] for g in got1 if g[0].size]
        xh = np.concatenate([x_local] + [g[1] for g in got1 if g[0].size])
        hb = np.concatenate([h.body for h in held])
        lfh = np.concatenate([h.lf for h in held])
        tri_h = xh[np.arange(len(lfh))[:, None], FACET_VERTS[lfh]]
        if len(hb):
            _, lo, hi = body_boxes(tri_h, hb)
        else:
            lo = hi = np.zeros((0, 3))
        boxes = comm.allgather((lo - reach, hi + reach))
        tri_l = x_local[r[:, None], FACET_VERTS[local.lf]]
        send = []
        for q in range(size):
            if q == rank:
                send.append(np.zeros(0, np.int64))
                continue
            hit = _boxes_hit(tri_l, *boxes[q])
            hit[send1[q]] = True
            send.append(np.flatnonzero(hit))
        got = comm.alltoall([(local.take(i), x_local[i]) for i in send])
        parts = [g[0] for g in got if g[0].size]
        received = parts[0] if parts else local.take(np.zeros(0, np.int64))
        for p in parts[1:]:
            received = received.concatenate(p)
        return cls(comm=comm, send=send, received=received)

    def values(self, local_values: np.ndarray) -> np.ndarray:
        """Per received facet, the (4, 3) nodal values matching ``local_values`` (nf_local, 4, 3) on their owners."""
        got = self.comm.alltoall([local_values[i] for i in self.send])
        parts = [g for g in got if len(g)]
        return np.concatenate(parts) if parts else np.zeros((0,) + local_values.shape[1:])
