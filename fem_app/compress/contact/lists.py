"""Candidate lists kept across contact searches, and when they still hold (a Verlet list).

A search that builds lists keeps, for every working quadrature point q, the facets within
delta_q + s of it (s the skin; exact closest-point distances), at the working nodes'
positions of that moment (Verlet, Phys. Rev. 159, 98 (1967)). A facet left out was farther
than delta_q + s; it can have come within delta_q only if the point and the facet approached
each other by more than s since. Two bounds on that approach a are used, and the smaller wins:

1. Absolute motion: with every node within d of where it was, a <= 2 d.
2. Relative motion of bodies: write a node's displacement since the build as t_b + r, t_b the
   mean displacement of its body b. A point of body A and a point of body B then approach each
   other by at most a_AB = |t_A - t_B| + r_A + r_B (r_b the largest |r| over body b's nodes),
   however far the bed as a whole has moved. When the plate presses a bed, every body moves
   with it but neighbours hardly move relative to each other, so bound 2 holds for many more
   load steps than bound 1.

Bound 2 is needed only for body pairs that can be within reach R of each other (R the
largest distance any search or exchange decision used: under MPI the exchange reach,
exchange.py): with bounding spheres (c_b, rho_b) of the bodies at the build, the surfaces of A
and B were at least G_AB = |c_A - c_B| - rho_A - rho_B apart, so a pair with
a_AB <= 0.9 s + max(0, G_AB - R) cannot have come closer than R - 0.9 s. The lists hold while
that is so for every pair; the 0.1 s left covers the narrow phase's 1e-9 h ties. Pairs whose
centres are farther than |t|-spread + 2 max r + 2 max rho + R - 0.9 s meet it whatever their
t, so only pairs within that distance are checked (a cKDTree of the centres).

The largest a_AB over pairs with G_AB <= R bounds the approach of every candidate (a
candidate was within delta + s <= R), so the narrow phase can skip a candidate whose stored
distance minus that bound exceeds delta (:func:`~.search.within_reach`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from mpi4py import MPI
from scipy.spatial import cKDTree


KEEP = 0.9  # lists hold while no point and facet can have approached each other by more than this x the skin


@dataclasses.dataclass(frozen=True)
class BodyGroups:
    """This rank's cells grouped by body, for per-body sums and maxima (``np.ufunc.reduceat``).

    ``body`` (nf,) the body of each cell; ``order`` sorts the cells by body, and the cells of body
    ``ids[k]`` are ``order[starts[k]:starts[k + 1]]``; ``nid`` is one more than the largest body id
    on any rank.
    """

    body: np.ndarray
    order: np.ndarray
    starts: np.ndarray
    ids: np.ndarray
    nid: int

    @classmethod
    def of(cls, body: np.ndarray, comm) -> "BodyGroups":
        order = np.argsort(body, kind="stable")
        ids, starts = np.unique(body[order], return_index=True)
        nid = comm.allreduce(int(body.max()) + 1 if len(body) else 0, op=MPI.MAX)
        return cls(body=np.asarray(body, dtype=np.int64), order=order, starts=starts, ids=ids, nid=nid)

    def sums(self, values: np.ndarray, comm) -> np.ndarray:
        """(nid, ...) per body id, the sum over all ranks of ``values`` (one row per cell)."""
        out = np.zeros((self.nid,) + values.shape[1:])
        if len(self.ids):
            out[self.ids] = np.add.reduceat(values[self.order], self.starts, axis=0)
        comm.Allreduce(MPI.IN_PLACE, out, op=MPI.SUM)
        return out

    def maxima(self, values: np.ndarray, comm) -> np.ndarray:
        """(nid,) per body id, the largest of ``values`` (one per cell) over all ranks (0 for none)."""
        out = np.zeros(self.nid)
        if len(self.ids):
            out[self.ids] = np.maximum.reduceat(values[self.order], self.starts)
        comm.Allreduce(MPI.IN_PLACE, out, op=MPI.MAX)
        return out


@dataclasses.dataclass(frozen=True)
class BodySpheres:
    """Bounding spheres of the bodies' surface cells at a list build, the same on every rank.

    ``ids`` (nb,) the body ids present; ``centre`` (nb, 3) the mean of their cell nodes,
    ``radius`` (nb,) the largest distance of a node from it; ``tree`` a cKDTree of the centres.
    """

    ids: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    tree: cKDTree


@dataclasses.dataclass(frozen=True)
class CandidateLists:
    """The mid phase's candidate facets of every working quadrature point, kept across searches.

    The facets within delta_q + s of quadrature point q (exact closest-point distances) at the
    working nodes' positions ``x`` (nf_W, 4, 3), from :func:`~.search.find_candidates`, kept for
    the points that have any; ``nearest`` the distance of each point's nearest candidate
    (None without a skin); ``spheres`` the bodies' bounding spheres then (module docstring).
    """

    x: np.ndarray
    points: np.ndarray  # working quadrature points (facet x nq + index) that have candidates, ascending
    candidates: tuple  # (offsets, facets, distances at x) of those points; distances None without a skin
    nearest: np.ndarray | None  # (len(points),) distance of each point's nearest candidate at x (None: no skin)
    spheres: BodySpheres


def _means(groups: BodyGroups, x: np.ndarray, comm) -> tuple[np.ndarray, np.ndarray]:
    """(per body id the mean (nid, 3) of the nodes of cells ``x`` (nf, 4, 3) over all ranks, present (nid,) bool)."""
    s = groups.sums(np.concatenate([x.sum(axis=1), np.full((len(x), 1), float(x.shape[1]))], axis=1), comm)
    present = s[:, 3] > 0
    mean = np.zeros((groups.nid, 3))
    mean[present] = s[present, :3] / s[present, 3:]
    return mean, present


def body_spheres(groups: BodyGroups, x: np.ndarray, comm) -> BodySpheres:
    """:class:`BodySpheres` of this rank's cells ``x`` (nf, 4, 3), grouped by ``groups``."""
    centre, present = _means(groups, x, comm)
    far = np.linalg.norm(x - centre[groups.body][:, None, :], axis=2).max(axis=1) if len(x) else np.zeros(0)
    radius = groups.maxima(far, comm)
    ids = np.flatnonzero(present)
    return BodySpheres(ids=ids, centre=centre[ids], radius=radius[ids], tree=cKDTree(centre[ids]))


def relative_approach(groups: BodyGroups, spheres: BodySpheres, dx: np.ndarray, reach: float, skin: float, comm):
    """Bound 2 of the module docstring for the displacements ``dx`` (nf, 4, 3) of this rank's cells
    (grouped by ``groups``) since the lists were built with bounding spheres ``spheres``.

    Returns (whether every body pair meets a_AB <= KEEP s + max(0, G_AB - R), the largest a_AB
    over pairs with G_AB <= R), the same on every rank.
    """
    mean, _ = _means(groups, dx, comm)
    t = mean[spheres.ids]
    rest = np.linalg.norm(dx - mean[groups.body][:, None, :], axis=2).max(axis=1) if len(dx) else np.zeros(0)
    r = groups.maxima(rest, comm)[spheres.ids]
    if len(t) < 2:
        return True, 0.0
    spread = float(np.linalg.norm(t.max(axis=0) - t.min(axis=0)))
    rho = spheres.radius
    cut = max(spread + 2.0 * r.max() + 2.0 * rho.max() + reach - KEEP * skin, reach + 2.0 * rho.max())
    pairs = spheres.tree.query_pairs(cut, output_type="ndarray")
    if len(pairs) == 0:
        return True, 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    a = np.linalg.norm(t[i] - t[j], axis=1) + r[i] + r[j]
    gap = np.linalg.norm(spheres.centre[i] - spheres.centre[j], axis=1) - rho[i] - rho[j]
    holds = bool(np.all(a <= KEEP * skin + np.maximum(gap - reach, 0.0)))
    near = gap <= reach
    approach = float(a[near].max()) if near.any() else 0.0
    # decided alike on every rank (the inputs are reduced, but the decision must not hinge on round-off)
    return bool(comm.allreduce(int(holds), op=MPI.MIN)), comm.allreduce(approach, op=MPI.MAX)
