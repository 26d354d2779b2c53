"""Two-level per-particle preconditioner for the Jacobian of a compressed bed (``linear_solver = "particles"``).

The Jacobian of a bed of P1 particles coupled only by contact is, block by block, each
particle's tangent stiffness plus the drag of the regularisation, and the contact
couplings between particles in touch. A direct LU of the whole matrix fills in along the
contact network (5-10 s for 200 particles, 65k dofs, before jamming); this preconditioner
never factorises more than one particle and a small coarse problem:

* smoother B: block Jacobi over the particles (PETSc ASM, one subdomain per particle, no
  overlap, each block factorised by LU), B = sum_k R_k^T A_kk^-1 R_k;
* coarse space: the six rigid-body modes of every particle about its centroid (current
  positions), the columns of Z (n x 6 N); coarse operator A_c = Z^T A Z (Galerkin, PtAP),
  factorised by LU.

One application is the symmetric two-level cycle (Toselli & Widlund, Domain Decomposition
Methods, 2005, sec. 2.5.2, "hybrid" Schwarz; Mandel, 1993, balancing): y = B x,
y += Z A_c^-1 Z^T (x - A y), y += B (x - A y). The coarse step carries the force
network (rigid motions of particles pushing each other), the blocks the deformation of
each particle. Used as the right preconditioner of GMRES (the Jacobian is not symmetric:
theta = 0 Nitsche, friction). Under MPI a particle split between ranks gives one block per
rank (its locally owned dofs); the coarse columns of particle k live on rank k * size / N.
"""

from __future__ import annotations

import itertools

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

_ids = itertools.count()


def node_particles(problem) -> np.ndarray:
    """Particle index (0..N-1, into ``problem.particle_ids``) of every local node of the vector space (owned + ghost)."""
    V, msh = problem.V, problem.mesh
    imap = msh.topology.index_map(3)
    nall = imap.size_local + imap.num_ghosts
    tags = np.full(nall, -1, dtype=np.int64)
    tags[problem.cell_tags.indices] = problem.cell_tags.values
    if problem.shell_offset is not None:
        tags = np.where(tags > problem.shell_offset, tags - problem.shell_offset, tags)
    vmap = V.dofmap.index_map
    nodes = np.full(vmap.size_local + vmap.num_ghosts, -1, dtype=np.int64)
    cells = V.dofmap.list.array.reshape(nall, -1)
    known = tags >= 0
    nodes[cells[known].ravel()] = np.repeat(np.searchsorted(problem.particle_ids, tags[known]), cells.shape[1])
    return nodes


class ParticlePreconditioner:
    """PETSc python PC implementing the two-level cycle of the module docstring for ``problem``'s matrices."""

    def __init__(self, problem):
        self.problem = problem
        self.comm = problem.comm
        V = problem.V
        imap = V.dofmap.index_map
        self.n_owned = imap.size_local
        self.start = imap.local_range[0]
        self.node_particle = node_particles(problem)[: self.n_owned]
        self.n_particles = len(problem.particle_ids)
        self.prefix = f"particle_pc{next(_ids)}_"
        self.asm = None
        self.coarse = None
        self.Z = None
        self.Ac = None
        self.A = None
        self.work = None

    # -- pieces -------------------------------------------------------------------
    def _subdomains(self) -> list:
        """One IS (global block-scalar indices) per particle with owned nodes on this rank."""
        order = np.argsort(self.node_particle, kind="stable")
        ks, first = np.unique(self.node_particle[order], return_index=True)
        bounds = np.r_[first, len(order)]
        out = []
        for j in range(len(ks)):
            nodes = np.sort(order[bounds[j] : bounds[j + 1]]) + self.start
            idx = (3 * nodes[:, None] + np.arange(3)).ravel().astype(PETSc.IntType)
            out.append(PETSc.IS().createGeneral(idx, comm=PETSc.COMM_SELF))
        return out

    def _rigid_modes(self) -> PETSc.Mat:
        """Z (n x 6 N): rigid-body modes of each particle about its current centroid."""
        p = self.problem
        nl = self.n_owned
        x = p.V.tabulate_dof_coordinates()[:nl] + p.u.x.array[: 3 * nl].reshape(nl, 3)
        k = self.node_particle
        N = self.n_particles
        sums = np.zeros((N, 4))
        np.add.at(sums, k, np.column_stack([x, np.ones(nl)]))
        sums = self.comm.allreduce(sums, op=MPI.SUM)
        centre = sums[:, :3] / np.maximum(sums[:, 3:], 1)
        r = x - centre[k]
        size = self.comm.size
        owner_start = [(q * N) // size for q in range(size + 1)]
        ncols_local = 6 * (owner_start[self.comm.rank + 1] - owner_start[self.comm.rank])
        vals = np.zeros((nl, 3, 6))
        for d in range(3):
            vals[:, d, d] = 1.0  # translations
        # rotations e_m x r: e_x x r = (0, -r_z, r_y), e_y x r = (r_z, 0, -r_x), e_z x r = (-r_y, r_x, 0)
        vals[:, 1, 3], vals[:, 2, 3] = -r[:, 2], r[:, 1]
        vals[:, 0, 4], vals[:, 2, 4] = r[:, 2], -r[:, 0]
        vals[:, 0, 5], vals[:, 1, 5] = -r[:, 1], r[:, 0]
        cols = np.repeat(6 * k[:, None] + np.arange(6), 3, axis=0)  # (3 nl, 6): the row of node i, component d
        indptr = np.arange(0, 18 * nl + 1, 6, dtype=PETSc.IntType)
        Z = PETSc.Mat().createAIJ(((3 * nl, PETSc.DECIDE), (ncols_local, 6 * N)),
                                  csr=(indptr, cols.ravel().astype(PETSc.IntType), vals.reshape(-1)), comm=self.comm)
        Z.assemble()
        return Z

    # -- PETSc python PC interface -------------------------------------------------
    def setUp(self, pc):
        A, _ = pc.getOperators()
        if self.asm is None:
            self.asm = PETSc.PC().create(self.comm)
            self.asm.setOptionsPrefix(self.prefix)
            opts = PETSc.Options()
            opts[self.prefix + "sub_ksp_type"] = "preonly"
            opts[self.prefix + "sub_pc_type"] = "lu"
            self.asm.setType("asm")
            self.asm.setASMType(PETSc.PC.ASMType.BASIC)
            self.asm.setASMOverlap(0)
            subs = self._subdomains()
            self.asm.setASMLocalSubdomains(len(subs), subs)
            self.asm.setFromOptions()
            for sub in subs:
                sub.destroy()
            self.coarse = PETSc.KSP().create(self.comm)
            self.coarse.setType("preonly")
            self.coarse.getPC().setType("lu")
            if self.comm.size > 1:
                self.coarse.getPC().setFactorSolverType("mumps")
        self.asm.setOperators(A)
        self.asm.setUp()
        for old in (self.Ac, self.Z):
            if old is not None:
                old.destroy()
        self.Z = self._rigid_modes()  # about the current centroids, at the current positions
        self.Ac = A.PtAP(self.Z)
        self.A = A
        self.coarse.setOperators(self.Ac)
        self.coarse.setUp()
        if self.work is None:
            self.work = [A.createVecLeft() for _ in range(2)] + [self.Z.createVecRight() for _ in range(2)]

    def apply(self, pc, x, y):
        r, t, rc, ec = self.work
        self.asm.apply(x, y)  # y = B x
        self.A.mult(y, r)
        r.aypx(-1.0, x)  # r = x - A y
        self.Z.multTranspose(r, rc)
        self.coarse.solve(rc, ec)
        self.Z.multAdd(ec, y, y)  # y += Z A_c^-1 Z^T r
        self.A.mult(y, r)
        r.aypx(-1.0, x)
        self.asm.apply(r, t)
        y.axpy(1.0, t)

    def destroy(self, pc=None):
        for obj in [self.asm, self.coarse, self.Z, self.Ac] + list(self.work or []):
            if obj is not None:
                obj.destroy()
        self.asm = self.coarse = self.Z = self.Ac = self.work = None
        opts = PETSc.Options()
        for k in ("sub_ksp_type", "sub_pc_type"):
            opts.delValue(self.prefix + k)
