"""`ParticleContact`: unbiased Nitsche-Coulomb contact between the particles of one mesh.

Usage from a Newton solver (serial or MPI)::

    pc = ParticleContact(mesh, cell_tags, facet_tags, V, youngs_modulus=E, poisson_ratio=nu,
                         friction=0.1, gamma0=50.0)
    pc.search(u, u_prev)                 # at the start of a load step (and between Newton passes)
    A = pc.create_matrix(J_form)         # whenever pc.pattern_changed (FE + candidate couplings)
    # residual: b.localForm() zeroed -> pc.residual_into(b, u, u_prev) -> DOLFINx assemble_vector
    # Jacobian: A.zeroEntries() -> pc.jacobian_into(A, u, u_prev) -> A.assemble(FLUSH)
    #           -> dolfinx.fem.petsc.assemble_matrix(A, J_form[, bcs]) -> A.assemble()

With :class:`fem_app.compress.solver.NewtonSolver`, ``pc`` itself is the solver's
:class:`~fem_app.compress.solver.Contribution` (``begin_step``, ``research``,
``add_residual(problem, b)``, ``add_jacobian(problem, A)``, ``create_matrix``), reading
u and u_prev from the problem: ``NewtonSolver(problem, [pc])``.

The contact normal of a point is the smoothed normal of its opposite facet at the
projection, n = -sum_j lambda_j n_j / |.| with the corner normals n_j of
:func:`~.surface.corner_normals`, and the gap is g = (y - x) . n. It turns continuously
with the surface; the signed-distance direction of the search (search.py) turns by O(1)
when a point slides past an edge or vertex of the opposite facet at a small gap, and
the outer passes below then did not settle past jamming (their residual stagnated at
1e-2 of the first; with smoothed normals it falls ~2x per pass, bench/README.md).
By default the projection of every contact point (opposite facet, barycentrics, normal) is
frozen between two calls of :meth:`search` (with ``consistent=True`` only the facet and its
corner normals are, kernels.contact_kernel_consistent); the residual and Jacobian are then exactly
consistent (kernels.py), and Newton converges quadratically. Re-searching at the
converged state and re-solving until the projection no longer moves ("outer passes")
recovers the large-sliding solution; ``search`` reports how far the projections moved
and how many points appeared or vanished. A pass whose Newton solve needs no iteration
also ends the loop (points entering the margin with p = 0 change nothing).
The couplings (each point's own cell with its opposite facet) of the points in or near
contact (gap below ``PATTERN_GAP`` cell diameters at the search) form the matrix pattern;
it is grown and the matrix rebuilt only when a new search needs a coupling outside it
(:attr:`pattern_changed`), and restarted from the current couplings once it is more than
``PATTERN_SLACK`` times their number. A candidate point farther away that closes its gap
during a Newton pass gets its slots allocated when its block is first added (PETSc's
NEW_NONZERO_ALLOCATION_ERR is switched off; PETSc then redoes the symbolic factorisation).
Most candidates never touch (4 % were active late in a 50-particle compression), so this
matrix is half as large as one holding every candidate and its LU 3.7x faster; a pattern
that adds the vertex ring of every opposite facet in advance is 3x larger still
(bench/README.md).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from ... import _dolfinx
from ...errors import ConfigError
from ...mesh.tags import particle_of_tag
from ..materials import lame
from . import assembly
from .exchange import SurfaceExchange
from .lists import KEEP, BodyGroups, CandidateLists, body_spheres, relative_approach
from .kernels import (SLIP, STICK, FrozenProjection, KernelOutput, OppositeFacet, PointCoefficients, PointSide,
                      contact_kernel, contact_kernel_consistent)
from .material_np import LAW_CODES
from .search import find_candidates, project, within_reach
from .surface import (FACET_VERTS, SurfaceFacets, cell_basis_at_quadrature, corner_normals, facet_quadrature,
                      local_surface, triangle_normals)


PATTERN_SLACK = 2.0  # pattern size / current couplings above which the pattern restarts
PATTERN_GAP = 0.1  # points with a gap below this x their cell diameter are in the matrix pattern


@dataclasses.dataclass
class SearchReport:
    """Outcome of one :meth:`ParticleContact.search` (counts are global)."""

    points: int  # contact points with a valid projection (both sides of every pair)
    pattern_changed: bool  # this search needed couplings outside the pattern: recreate the matrix
    moved: float  # largest shift of the projected point y of points kept since the previous search
    new_points: int = 0  # points found now but not in the previous search (all, on the first search)
    lost_points: int = 0  # points of the previous search not found now


@dataclasses.dataclass(frozen=True)
class WorkingSurface:
    """The surface facets a rank evaluates contact on at the last search: its own, then those received.

    Per working facet: ``surface`` (:class:`~.surface.SurfaceFacets`: cell nodes, reference
    positions X, body, materials, owner), ``fv`` (3,) local cell vertices of the facet,
    ``phi`` (nq, 4) the P1 cell basis at the facet quadrature points, ``h`` the cell diameter,
    ``N`` (3,) the reference outward normal, ``area`` the reference area, ``gphi`` (4, 3) the
    reference basis gradients.
    """

    surface: SurfaceFacets
    fv: np.ndarray
    phi: np.ndarray
    h: np.ndarray
    N: np.ndarray
    area: np.ndarray
    gphi: np.ndarray


@dataclasses.dataclass(frozen=True)
class ContactPoints:
    """The contact points of the last search: quadrature point ``qi`` of working facet ``fi``
    projected on working facet ``fj`` of another body.

    ``lam`` (3,) barycentrics and ``y`` (3,) the projected point y = sum_j lambda_j y_j, ``n`` (3,)
    the contact normal, ``cn`` (3, 3) the corner normals c_j of facet fj (zeros without smooth
    normals), ``nodes`` (7,) global nodes (the 4 of fi's cell, then the 3 of fj), ``owned`` (7,)
    which of them are owned rows carrying residual, ``own_facet`` whether fi is this rank's,
    ``key`` an identity of the point (facet nodes, quadrature index) that survives a new search.
    """

    fi: np.ndarray
    qi: np.ndarray
    fj: np.ndarray
    lam: np.ndarray
    n: np.ndarray
    cn: np.ndarray
    nodes: np.ndarray
    owned: np.ndarray
    y: np.ndarray
    own_facet: np.ndarray
    key: np.ndarray


def _per_cell(value, cell_body: np.ndarray, name: str) -> np.ndarray:
    """A float, a {body id: value} mapping or a per-cell array -> per-cell array."""
    if isinstance(value, dict):
        missing = set(np.unique(cell_body[cell_body >= 0]).tolist()) - set(value)
        if missing:
            raise ConfigError(f"{name}: no value for particles {sorted(missing)[:5]}; give one per particle")
        out = np.zeros(len(cell_body))
        for b, v in value.items():
            out[cell_body == b] = float(v)
        return out
    arr = np.asarray(value, float)
    if arr.ndim == 0:
        return np.full(len(cell_body), float(arr))
    if len(arr) != len(cell_body):
        raise ConfigError(f"{name}: expected one value per local cell ({len(cell_body)}), got {len(arr)}")
    return arr


@dataclasses.dataclass(frozen=True)
class PointStatic:
    """Per contact point, the kernel inputs fixed between two searches (:class:`~.kernels.PointSide` and
    :class:`~.kernels.PointCoefficients` without the positions and increments): reference basis
    gradients, basis values, reference normal, weight w0, Lame parameters, Nitsche gamma, and the
    opposite facet's local cell vertices ``fvj`` (n, 3)."""

    grad_phi: np.ndarray
    phi: np.ndarray
    N: np.ndarray
    w0: np.ndarray
    mu: np.ndarray
    lmbda: np.ndarray
    gamma: np.ndarray
    fvj: np.ndarray


def _in_sorted(values: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """(len(values),) bool: whether each entry of ``values`` occurs in the ascending array ``sorted_keys``."""
    if len(sorted_keys) == 0:
        return np.zeros(len(values), dtype=bool)
    pos = np.minimum(np.searchsorted(sorted_keys, values), len(sorted_keys) - 1)
    return sorted_keys[pos] == values


def _all_in_sorted(values: np.ndarray, sorted_keys: np.ndarray) -> bool:
    """Whether every entry of ``values`` occurs in the ascending array ``sorted_keys``."""
    return bool(np.all(_in_sorted(values, sorted_keys)))


def _point_keys(facet_nodes: np.ndarray, fi: np.ndarray, qi: np.ndarray) -> np.ndarray:
    """One opaque key per point: the sorted global nodes of its facet and its quadrature index."""
    rows = np.column_stack([np.sort(facet_nodes[fi], axis=1), qi]).astype(np.int64)
    return np.ascontiguousarray(rows).view(np.dtype((np.void, rows.dtype.itemsize * 4))).ravel()


class ParticleContact:
    """Particle-particle contact terms for a P1 vector space ``V`` (module docstring).

    ``youngs_modulus``, ``poisson_ratio``: float, {particle id: value}, or per local cell
    (owned + ghost) arrays. ``law``: 'neo_hookean' or 'svk' (same energies as
    :mod:`fem_app.compress.materials`). ``gamma0``: Nitsche parameter, gamma = gamma0 E/h.
    ``margin``: search radius in units of the cell diameter h of the contact point.
    ``cos_min``: direction filter of the narrow phase. Only theta = 0 is implemented.
    ``smooth_normals``: the contact normal of a point is the interpolated corner normal of its
    opposite facet (:func:`~.surface.corner_normals`) and the gap is measured along it; with
    False, the signed-distance direction of the search (module docstring of search.py).
    ``consistent`` (with smooth normals): the closest point on the opposite facet and the
    normal interpolated there follow the iterate, with their exact linearisation
    (:func:`~.kernels.contact_kernel_consistent`); with False (the default) the projection
    is frozen between searches (:func:`~.kernels.contact_kernel`). Past jamming on the
    50-particle benchmark bed the consistent variant needed 1.24x more Newton iterations near
    the onset (bench/README.md, 2026-12-16) and 1.19x deep past jamming (2026-12-25), so it is an
    option, not the default.
    ``search_tol``: as a solver contribution, the outer passes stop when the projections move
    less than search_tol x the smallest contact cell diameter and no point appears or vanishes.
    ``search_skin``: the candidate lists of the mid phase are built with the search radius
    widened by search_skin x the smallest contact cell diameter and kept while no point and facet
    can have approached each other by more than 0.9 of that, by the nodes' largest move or by the
    bodies' relative motion (lists.py; 0: the whole search every time).
    """

    def __init__(self, mesh, cell_tags, facet_tags, V, youngs_modulus, poisson_ratio, friction=0.0, gamma0=50.0,
                 theta=0, law="neo_hookean", quadrature_degree=4, margin=0.5, cos_min=0.7, shell_offset=None,
                 smooth_normals=True, consistent=False, search_tol=1.0e-3, search_skin=0.5):
        if theta != 0:
            raise ConfigError("particle contact: only nitsche_theta = 0 is implemented for particle pairs; set it to 0")
        if friction < 0:
            raise ConfigError(f"particle contact: friction {friction} must be >= 0 (0 = frictionless)")
        if gamma0 <= 0:
            raise ConfigError(f"particle contact: gamma0 {gamma0} must be > 0")
        if law not in LAW_CODES:
            raise ConfigError(f"particle contact: unknown material law '{law}'; use one of {sorted(LAW_CODES)}")
        if _dolfinx.element_degree_and_block_size(V) != (1, 3):
            raise ConfigError("particle contact needs a P1 vector space (compress.degree = 1)")
        self.mesh, self.V, self.comm = mesh, V, mesh.comm
        self.friction, self.gamma0, self.law = float(friction), float(gamma0), LAW_CODES[law]
        self.margin, self.cos_min = float(margin), float(cos_min)
        self.smooth_normals = bool(smooth_normals)
        self.consistent = bool(consistent) and self.smooth_normals
        cmap = mesh.topology.index_map(3)
        ncell = cmap.size_local + cmap.num_ghosts
        tags = np.full(ncell, -1, dtype=np.int64)
        tags[cell_tags.indices] = cell_tags.values
        body = particle_of_tag(tags, shell_offset)
        E = _per_cell(youngs_modulus, body, "youngs_modulus")
        nu = _per_cell(poisson_ratio, body, "poisson_ratio")
        mu, lmbda = lame(E, nu)
        self.local, self.facets = local_surface(mesh, cell_tags, facet_tags, V, mu, lmbda, E, shell_offset)
        self._cells = np.array([mesh.topology.connectivity(2, 3).links(f)[0] for f in self.facets], dtype=np.int64)
        self._local_dofs = _dolfinx.cell_dofs(V)[self._cells].astype(np.int64)
        self.bary, self.qw = facet_quadrature(quadrature_degree)
        imap = V.dofmap.index_map
        self.n_global = imap.size_global
        self.owned_range = tuple(imap.local_range)
        self.node_starts = np.array([r[0] for r in self.comm.allgather(self.owned_range)], dtype=np.int64)
        self.n_bodies = len(np.unique(np.concatenate(self.comm.allgather(np.unique(body[body >= 0])))))
        self.keys = None
        self._covered = np.zeros(0, dtype=np.int64)  # (cell, opposite facet) codes whose couplings are in keys
        self.pattern_version = 0
        self._last_version_consumed = -1
        self._W = None
        self._pts = None
        self._xch = None
        h = self.local.diameter()
        self.h_min = self.comm.allreduce(float(h.min()) if len(h) else np.inf, op=MPI.MIN)
        self.search_tol = float(search_tol)
        if search_skin < 0:
            raise ConfigError(f"particle contact: search skin {search_skin} must be >= 0 (0 = a full search every time)")
        self.skin = float(search_skin) * self.h_min if np.isfinite(self.h_min) else 0.0
        # the farthest any search or exchange decision looks (the exchange reach, exchange.py): a
        # body pair farther apart than that at a list build cannot matter before it has closed the gap
        h_max = self.comm.allreduce(float(h.max()) if len(h) else 0.0, op=MPI.MAX)
        self.reach = (self.margin + 2.0) * h_max + self.skin
        self._groups = BodyGroups.of(self.local.body, self.comm)
        self._lists = None
        self._static = None
        self.list_builds = 0  # searches that rebuilt the candidate lists
        self.last_report = None
        self.searches = 0  # searches made through the solver protocol (begin_step, research)
        self.search_time = 0.0  # wall time (s) of those searches

    @classmethod
    def from_problem(cls, problem, *, friction, law, gamma0, theta=0, quadrature_degree=4, **kw):
        """Contact with the per-cell materials of a :class:`~fem_app.compress.problem.CompressionProblem`.

        The contact settings are given explicitly (:func:`fem_app.compress.runner.build_particle_contact`
        takes them from a :class:`~fem_app.compress.config.CompressConfig`); ``kw`` goes to the constructor.
        """
        cells = _dolfinx.cell_dofs(problem.Q0)[:, 0]  # DG0: one dof per cell
        E = problem.E.x.array[cells]
        mu, lm = problem.mu.x.array[cells], problem.lmbda.x.array[cells]
        nu = lm / (2.0 * (lm + mu))
        return cls(problem.mesh, problem.cell_tags, problem.facet_tags, problem.V, E, nu, friction=friction,
                   gamma0=gamma0, theta=theta, law=law, quadrature_degree=quadrature_degree,
                   shell_offset=problem.shell_offset, **kw)

    # -- nodal values on the working surface ---------------------------------
    def _local_values(self, u) -> np.ndarray:
        return u.x.array.reshape(-1, 3)[self._local_dofs]

    def _working_values(self, u) -> np.ndarray:
        """(nf_W, 4, 3) nodal values of ``u`` on the cells of the working facets (local, then received)."""
        loc = self._local_values(u)
        if self._xch is None:
            return loc
        return np.concatenate([loc, self._xch.values(loc)])

    # -- search -----------------------------------------------------------------
    def search(self, u, u_prev) -> SearchReport:
        """(Re)build the contact points on the current surfaces x = X + u (module docstring).

        The candidate lists (and, under MPI, the received facets) are kept from the last
        search while no point and facet can have approached each other by more than 0.9 of the
        skin since they were built (:meth:`_reusable_positions`); only the narrow phase runs then,
        with the same result as a full search (lists.py).
        """
        u.x.scatter_forward()
        u_prev.x.scatter_forward()
        y_now = self._current_y(u, u_prev)  # the previous points' projections at this u
        xW, approach = self._reusable_positions(u)
        if xW is None:
            Wd, xW = self._working_surface(u)
        else:
            Wd = self._W
        W, fv, h = Wd.surface, Wd.fv, Wd.h
        nf = len(W.lf)
        r = np.arange(nf)
        tri = xW[r[:, None], fv]
        tri_n, tri_area = triangle_normals(xW, W.lf)
        nq = len(self.qw)
        fnodes = W.cell_nodes[r[:, None], fv]
        start, end = self.owned_range
        if Wd is not self._W:
            # a pair is kept when it touches an owned row (a facet vertex of either side) or
            # lies on an owned facet: the search asks only for those (exact, search.py)
            wanted = None
            if self.comm.size > 1:
                wanted = np.any((fnodes >= start) & (fnodes < end), axis=1) | (W.owner == self.comm.rank)
            qh = np.repeat(h, nq)
            offsets, cf, dist = find_candidates(np.einsum("fqa,fai->fqi", Wd.phi, xW).reshape(-1, 3),
                                                np.repeat(W.body, nq), self.margin * qh + self.skin, tri, W.body,
                                                qp_facet=np.repeat(r, nq), wanted=wanted, exact=self.skin > 0)
            points = np.flatnonzero(np.diff(offsets))  # the rest have no candidate
            kept = np.append(offsets[points], offsets[-1])
            nearest = None if dist is None or len(points) == 0 else np.minimum.reduceat(dist, kept[:-1])
            spheres = body_spheres(self._groups, xW[:len(self.local.lf)], self.comm) if self.skin > 0 else None
            self._lists = CandidateLists(x=xW, points=points, candidates=(kept, cf, dist), nearest=nearest,
                                         spheres=spheres)
            self.list_builds += 1
            approach = 0.0
        # the narrow phase on the points that may have a facet within delta (lists.py)
        L = self._lists
        if L.nearest is None:
            rows = np.arange(len(L.points))
        else:
            hp = h[L.points // nq]
            rows = np.flatnonzero(within_reach(L.nearest, approach, self.margin * hp, hp))
        p = L.points[rows]
        fp, qp = p // nq, p % nq
        qx = np.einsum("pa,pai->pi", Wd.phi[fp, qp], xW[fp])
        f_opp, lam, n, g = project(L.candidates, qx, tri_n[fp], self.margin * h[fp], h[fp], tri, tri_n,
                                   self.cos_min, rows=rows, approach=approach)
        s = np.flatnonzero(f_opp >= 0)
        fi, qi, fj = fp[s], qp[s], f_opp[s]
        lam, n, g, xq = lam[s], n[s], g[s], qx[s]
        y = np.einsum("pj,pji->pi", lam, tri[fj])
        cn = np.zeros((len(s), 3, 3))
        if self.smooth_normals and len(s):
            # n = -(sum_j lambda_j n_j)/|.| from the corner normals of the opposite facet, g = (y - x) . n
            cn = corner_normals(fnodes, tri_n, tri_area)[fj]
            n = -np.einsum("pj,pji->pi", lam, cn)
            n /= np.linalg.norm(n, axis=1)[:, None]
            g = np.einsum("pi,pi->p", y - xq, n)
        nodes = np.concatenate([W.cell_nodes[fi], fnodes[fj]], axis=1)
        owned = (nodes >= start) & (nodes < end)
        owned[np.arange(len(fi)), W.lf[fi]] = False  # the cell vertex off the facet carries no residual
        # points touching an owned row, and every point of an owned facet (for the diagnostics)
        keep = owned.any(axis=1) | (W.owner[fi] == self.comm.rank)
        old = None if self._pts is None else dataclasses.replace(self._pts, y=y_now)
        same_surface = self._W is not None and self._W.surface is W  # old fi index the same facets
        self._W = Wd
        self._static = None
        self._pts = ContactPoints(fi=fi[keep], qi=qi[keep], fj=fj[keep], lam=lam[keep], n=n[keep],
                                  cn=cn[keep], nodes=nodes[keep], owned=owned[keep], y=y[keep],
                                  own_facet=(W.owner[fi[keep]] == self.comm.rank),
                                  key=_point_keys(fnodes, fi[keep], qi[keep]))
        moved, new_points, lost_points = self._moved(old, same_surface)
        # the pattern holds the couplings of the points in (or near) contact; a point that
        # closes a larger gap during the pass gets its slots allocated on insertion
        near = np.flatnonzero((g < PATTERN_GAP * h[fi])[keep])
        # one row per (cell, opposite facet): the points of a facet share their nodes
        codes, first = np.unique(self._pts.fi[near] * nf + self._pts.fj[near], return_index=True)
        near = near[first]
        # only the (cell, facet) pairs not seen since the working surface was made can need new couplings
        if not same_surface:
            self._covered = np.zeros(0, dtype=np.int64)
        fresh = ~_in_sorted(codes, self._covered)
        missing = self.keys is None or not _all_in_sorted(
            assembly.pair_keys(self._pts.nodes[near[fresh]], self._pts.owned[near[fresh]], self.n_global), self.keys)
        if self.comm.allreduce(int(missing), op=MPI.MAX):
            # grow the pattern by what is missing; start afresh once it holds mostly stale couplings
            required = assembly.pair_keys(self._pts.nodes[near], self._pts.owned[near], self.n_global)
            grown = required if self.keys is None else np.union1d(self.keys, required)
            restart = len(grown) > PATTERN_SLACK * max(len(required), 1)
            self.keys = required if restart else grown
            self._covered = codes if restart else np.union1d(self._covered, codes)
            self.pattern_version += 1
            changed = True
        else:
            self._covered = np.union1d(self._covered, codes[fresh])
            changed = False
        npts = self.comm.allreduce(int(np.sum(self._pts.own_facet)), op=MPI.SUM)
        return SearchReport(points=npts, pattern_changed=changed, moved=moved, new_points=new_points,
                            lost_points=lost_points)

    def _working_surface(self, u):
        """(:class:`WorkingSurface`, (nf_W, 4, 3) current cell node positions): the rank's own
        facets and, under MPI, those it receives within reach (exchange.py), reach widened by the skin."""
        loc = self.local
        x_loc = loc.X + self._local_values(u)
        if self.comm.size > 1:
            self._xch = SurfaceExchange.plan(self.comm, loc, x_loc, self.node_starts, self.reach)
            W = loc.concatenate(self._xch.received)
            xW = np.concatenate([x_loc, W.X[len(loc.lf):] + self._xch.values(self._local_values(u))])
        else:
            W, xW = loc, x_loc
        N, area = W.reference_normal_and_area()
        Wd = WorkingSurface(surface=W, fv=FACET_VERTS[W.lf], phi=cell_basis_at_quadrature(W.lf, self.bary),
                            h=W.diameter(), N=N, area=area, gphi=W.grad_phi())
        return Wd, xW

    def _reusable_positions(self, u):
        """(current positions (nf_W, 4, 3) on the working surface, the most a point and a facet can have
        approached each other since the lists were built) when the candidate lists still hold, else
        (None, None).

        They hold while that approach is at most 0.9 skin by either bound of lists.py: twice the
        largest node move, or the bodies' relative motion (their mean translations subtracted). The
        same decision and bound on every rank.
        """
        if self._lists is None or self.skin <= 0.0:
            return None, None
        xW = self._W.surface.X + self._working_values(u)
        dx = xW - self._lists.x
        d = float(np.sqrt(np.max(np.sum(dx ** 2, axis=-1)))) if len(xW) else 0.0
        absolute = 2.0 * self.comm.allreduce(d, op=MPI.MAX)
        holds, relative = relative_approach(self._groups, self._lists.spheres, dx[:len(self.local.lf)], self.reach,
                                            self.skin, self.comm)
        if absolute <= KEEP * self.skin or holds:
            return xW, min(absolute, relative) if holds else absolute
        return None, None

    def _moved(self, old, same_surface: bool):
        """(largest shift of y over points in both searches, new points, lost points), global.

        Points are matched by their keys, or, when both searches ran on the same working
        facets (``same_surface``), by (facet, quadrature point) index, which orders both sets.
        """
        own = self._pts.own_facet
        if old is None:
            return 0.0, self.comm.allreduce(int(own.sum()), op=MPI.SUM), 0
        if same_surface:
            nq = len(self.qw)
            ka, kb = self._pts.fi * nq + self._pts.qi, old.fi * nq + old.qi  # both ascending
            pos = np.minimum(np.searchsorted(kb, ka), max(len(kb) - 1, 0))
            hit = kb[pos] == ka if len(kb) else np.zeros(len(ka), dtype=bool)
            ia, ib = np.flatnonzero(hit), pos[hit]
        else:
            _, ia, ib = np.intersect1d(self._pts.key, old.key, return_indices=True)
        d = np.linalg.norm(self._pts.y[ia] - old.y[ib], axis=1).max() if len(ia) else 0.0
        new = int(own.sum()) - int(own[ia].sum())
        lost = int(old.own_facet.sum()) - int(old.own_facet[ib].sum())
        return (float(self.comm.allreduce(d, op=MPI.MAX)), self.comm.allreduce(new, op=MPI.SUM),
                self.comm.allreduce(lost, op=MPI.SUM))

    def _current_y(self, u, u_prev):
        """(npts, 3) projected points y of the current points at ``u`` (the stored y when the projection is frozen)."""
        if self._pts is None or not self.consistent:
            return None if self._pts is None else self._pts.y
        lam = self._evaluate(u, u_prev, want_jac=False)[6]
        W, fv = self._W.surface, self._W.fv
        xW = W.X + self._working_values(u)
        fj = self._pts.fj
        return np.einsum("pj,pji->pi", lam, xW[fj[:, None], fv[fj]])

    # -- evaluation -------------------------------------------------------------
    def _point_static(self) -> "PointStatic":
        """The per-point inputs of the kernels that stay fixed until the next search (cached)."""
        if self._static is None:
            pts, Wd = self._pts, self._W
            W, fi = Wd.surface, pts.fi
            c = np.ascontiguousarray
            self._static = PointStatic(grad_phi=c(Wd.gphi[fi]), phi=c(Wd.phi[fi, pts.qi]), N=c(Wd.N[fi]),
                                       w0=c(self.qw[pts.qi] * 2.0 * Wd.area[fi]), mu=c(W.mu[fi]), lmbda=c(W.lmbda[fi]),
                                       gamma=c(self.gamma0 * W.E[fi] / Wd.h[fi]), fvj=c(Wd.fv[pts.fj]))
        return self._static

    def _evaluate(self, u, u_prev, want_jac: bool, only=None):
        """Kernel outputs for the points ``only`` (all by default): res, jac, p, g, state, active, lambda.

        With ``want_jac`` the kernel runs twice: residual-only on all points, then with the
        Jacobian on the active ones (p > 0); ``jac`` then holds the blocks of
        ``sel[active]`` and the returned ``active`` lists those point indices.
        """
        if self._pts is None:
            raise RuntimeError("ParticleContact.search(u, u_prev) must be called before evaluating contact terms")
        u.x.scatter_forward()
        pts, Wd = self._pts, self._W
        W = Wd.surface
        sel = np.arange(len(pts.fi)) if only is None else np.asarray(only)
        uW = self._working_values(u)
        dW = uW - self._working_values(u_prev)
        xW = W.X + uW
        st = self._point_static()

        def run(idx, jac_wanted):
            every = len(idx) == len(pts.fi)  # idx is then arange: the cached arrays as they are

            def take(a):
                return a if every else np.ascontiguousarray(a[idx])

            fi, fj, fvj = take(pts.fi), take(pts.fj), take(st.fvj)
            npt = len(fi)
            out = KernelOutput(res=np.zeros((npt, 21)), jac=np.zeros((npt, 21, 21) if jac_wanted else (1, 21, 21)),
                               p=np.zeros(npt), g=np.zeros(npt), state=np.zeros(npt, dtype=np.int64),
                               lam=np.array(pts.lam[idx]))
            if npt:
                pt = PointSide(x=xW[fi], grad_phi=take(st.grad_phi), phi=take(st.phi), N=take(st.N), w0=take(st.w0),
                               du=dW[fi])
                facet = OppositeFacet(y=xW[fj[:, None], fvj], du=dW[fj[:, None], fvj])
                coef = PointCoefficients(mu=take(st.mu), lmbda=take(st.lmbda), gamma=take(st.gamma))
                if self.consistent:
                    contact_kernel_consistent(pt, facet, take(pts.cn), coef, self.friction, self.law, jac_wanted, out)
                else:
                    proj = FrozenProjection(lam=take(pts.lam), n=take(pts.n))
                    contact_kernel(pt, facet, proj, coef, self.friction, self.law, jac_wanted, out)
            return out.res, out.jac, out.p, out.g, out.state, out.lam

        res, _, p, g, state, lam = run(sel, False)
        if not want_jac:
            return res, None, p, g, state, None, lam
        active = sel[p > 0]
        _, jac, _, _, _, _ = run(active, True)
        return res, jac, p, g, state, active, lam

    def residual_into(self, b, u, u_prev) -> None:
        """Add the contact residual (kernels.py, R) to ``b``: a PETSc Vec or its ghosted local array.

        Only owned rows are written, so a following ``ghostUpdate(ADD, REVERSE)`` is harmless.
        """
        res, _, p, _, _, _, _ = self._evaluate(u, u_prev, want_jac=False)
        act = p > 0
        local_nodes = self._pts.nodes[act] - self.owned_range[0]
        owned, res = self._pts.owned[act], res[act]
        if hasattr(b, "localForm"):
            with b.localForm() as bl:
                assembly.add_vector(bl.array, local_nodes, owned, res)
        else:
            assembly.add_vector(b, local_nodes, owned, res)

    def jacobian_into(self, A, u, u_prev) -> None:
        """Add the contact Jacobian blocks (kernels.py, K) to ``A`` with ADD_VALUES (global indices).

        Only active points (p > 0) have nonzero blocks and are written. On a matrix not
        yet assembled, zero blocks are first written at every candidate coupling, so the
        first final assembly keeps all of them (later assemblies keep the slots).
        """
        _, jac, _, _, _, active, _ = self._evaluate(u, u_prev, want_jac=True)
        A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)  # points that closed a gap
        if not A.assembled and self.keys is not None:
            assembly.write_zero_blocks(A, self.keys, self.n_global)
        assembly.add_blocks(A, self._pts.nodes[active], self._pts.owned[active], jac)

    def create_matrix(self, J_form):
        """A PETSc matrix with the pattern of ``J_form`` plus all candidate couplings, nonzeros checked."""
        if self.keys is None:
            raise RuntimeError("ParticleContact.search must run before create_matrix")
        self._last_version_consumed = self.pattern_version
        return assembly.create_contact_matrix(J_form, self.V, self.keys)

    def insert_sparsity(self, pattern) -> None:
        """Insert the candidate couplings into an unassembled DOLFINx pattern of the form (local columns only)."""
        if self.keys is not None:
            assembly.insert_into_form_pattern(pattern, self.V, self.keys)
        self._last_version_consumed = self.pattern_version

    @property
    def pattern_changed(self) -> bool:
        """True when the candidate couplings changed since the last create_matrix/insert_sparsity."""
        return self.pattern_version != self._last_version_consumed

    # -- diagnostics ------------------------------------------------------------
    def diagnostics(self, u, u_prev=None) -> dict:
        """Pairs in contact, mean coordination number, max penetration, contact force, facet pressure.

        Counts use each rank's own facets only (no double counting under MPI). Returns a dict:
        ``pairs`` (number of distinct particle pairs with p > 0 somewhere; ``pair_list``: their
        (n, 2) particle ids, the same on every rank), ``coordination``
        (2 pairs / number of particles), ``max_penetration`` (max of -g over points with
        p > 0, 0 if none), ``stick``/``slip`` point counts, ``normal_force`` (sum over all
        points of w0 p / 2: the total normal force transmitted between particles, each pair
        counted once), and ``facet_pressure`` (per owned contact facet in ``facets`` order,
        the mean of p over its quadrature points weighted by w0).
        """
        u_prev = u if u_prev is None else u_prev
        own = np.flatnonzero(self._pts.own_facet)
        res, _, p, g, state, _, _ = self._evaluate(u, u_prev, want_jac=False, only=own)
        W = self._W.surface
        fi, fj = self._pts.fi[own], self._pts.fj[own]
        act = p > 0
        bb = np.sort(np.column_stack([W.body[fi[act]], W.body[fj[act]]]), axis=1)
        allp = np.concatenate([x for x in self.comm.allgather(bb) if len(x)] or [np.zeros((0, 2), np.int64)])
        pair_list = np.unique(allp, axis=0) if len(allp) else np.zeros((0, 2), np.int64)
        pairs = len(pair_list)
        pen = self.comm.allreduce(float((-g[act]).max()) if act.any() else 0.0, op=MPI.MAX)
        w0 = self.qw[self._pts.qi[own]] * 2.0 * self._W.area[fi]
        force = self.comm.allreduce(float(np.sum(0.5 * w0 * p)), op=MPI.SUM)
        nloc = len(self.local.lf)
        num = np.bincount(fi, weights=w0 * p, minlength=nloc)[:nloc]
        den = self.qw.sum() * 2.0 * self._W.area[:nloc]
        return dict(
            pairs=pairs,
            pair_list=pair_list,
            coordination=2.0 * pairs / max(self.n_bodies, 1),
            max_penetration=max(pen, 0.0),
            stick=self.comm.allreduce(int(np.sum(state == STICK)), op=MPI.SUM),
            slip=self.comm.allreduce(int(np.sum(state == SLIP)), op=MPI.SUM),
            normal_force=force,
            facets=self.facets,
            facet_pressure=num / den,
        )

    def add_nodal_pressure(self, pressure, weight, u, u_prev=None) -> None:
        """Add the particle-contact pressure to P1 scalar functions for output (lumped L2 projection).

        ``pressure`` += int p phi_i dGamma_0 and ``weight`` += int phi_i dGamma_0 over this
        rank's contact points (ghost entries summed into their owners); the caller divides
        pressure by weight where weight > 0 (as the compress stage does for the rigid planes),
        so plane and particle pressures can share one field. Each side of a contact carries
        its own pressure p (kernels.py) on its own surface.
        """
        u_prev = u if u_prev is None else u_prev
        own = np.flatnonzero(self._pts.own_facet)
        _, _, p, _, _, _, _ = self._evaluate(u, u_prev, want_jac=False, only=own)
        fi, qi = self._pts.fi[own], self._pts.qi[own]
        S = pressure.function_space
        sdofs = _dolfinx.cell_dofs(S)[self._cells]
        phi = self._W.phi[fi, qi]  # (n, 4)
        w0 = self.qw[qi] * 2.0 * self._W.area[fi]
        contrib = np.zeros_like(pressure.x.array)
        np.add.at(contrib, sdofs[fi].ravel(), (phi * (w0 * p)[:, None]).ravel())
        # the weight: every quadrature point of every local contact facet
        nloc, nq = len(self.local.lf), len(self.qw)
        phi_all = self._W.phi[:nloc].reshape(-1, 4)
        w_all = (self.qw[None, :] * 2.0 * self._W.area[:nloc, None]).ravel()
        wcon = np.zeros_like(weight.x.array)
        np.add.at(wcon, np.repeat(sdofs, nq, axis=0).ravel(), (phi_all * w_all[:, None]).ravel())
        tmp_p, tmp_w = pressure.copy(), weight.copy()
        tmp_p.x.array[:] = contrib
        tmp_w.x.array[:] = wcon
        _dolfinx.scatter_reverse_add(tmp_p)
        _dolfinx.scatter_reverse_add(tmp_w)
        n_own = S.dofmap.index_map.size_local
        pressure.x.array[:n_own] += tmp_p.x.array[:n_own]
        weight.x.array[:n_own] += tmp_w.x.array[:n_own]
        pressure.x.scatter_forward()
        weight.x.scatter_forward()

    # -- the NewtonSolver's Contribution protocol (fem_app.compress.solver) --------
    def _timed_search(self, problem) -> SearchReport:
        t0 = time.perf_counter()
        self.last_report = self.search(problem.u, problem.u_prev)
        self.search_time += time.perf_counter() - t0
        self.searches += 1
        return self.last_report

    def begin_step(self, problem) -> bool:
        """Search at the start of a load step attempt; True when the matrix must be rebuilt."""
        self._timed_search(problem)
        return self.pattern_changed

    def research(self, problem) -> tuple[bool, bool]:
        """Search again at the converged state: (projections moved or points changed, new pattern needed)."""
        rep = self._timed_search(problem)
        again = rep.moved >= self.search_tol * self.h_min or rep.new_points > 0 or rep.lost_points > 0
        return again, self.pattern_changed

    def add_residual(self, problem, b_local) -> None:
        """:meth:`residual_into` at the problem's u and u_prev."""
        self.residual_into(b_local, problem.u, problem.u_prev)

    def add_jacobian(self, problem, A) -> None:
        """:meth:`jacobian_into` at the problem's u and u_prev."""
        self.jacobian_into(A, problem.u, problem.u_prev)
