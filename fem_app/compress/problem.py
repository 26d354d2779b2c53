"""The quasi-static compression problem: forms for bodies, rigid walls and plate.

Weak form (reference configuration Omega_0 = union of all particles, surfaces Gamma_0):

    R(u; v) = int_Omega0 P(F) : grad v dX                                  (hyperelastic bulk)
            + int_Omega0 c (u - w) . v dX                                   (stabilisation, eq. S1)
            + sum_planes int_Gamma0 [Lambda.v - theta/gamma (T+Lambda).DT[v]] dGamma_0   (contact)

with F = I + grad u, P = d psi/dF (:mod:`.materials`), the Nitsche contact terms of
:mod:`.contact.walls`, and the stabilisation of floating bodies, a drag towards the anchor w
(docs/stabilisation.md) with coefficient

    c = s alpha E_b / L_b^2,                                                (eq. S2)

where L_b = (6 V_b / pi)^(1/3) is the equivalent diameter of particle b, alpha the config
key ``regularisation`` and s = ``reg_scale`` = (1 / steps) / dt times a boost after failed
attempts (:mod:`.stepping`). It makes the Jacobian non-singular for particles that touch
nothing. The anchor w starts every load step at u_prev, the last converged step (then
eq. S1 is a viscous drag on the load-time velocity); the stepper's proximal-point passes
(eq. S3 of :mod:`.stepping`) move it to the last iterate, so that the stabilisation force

    f_s = int_Omega0 c (u - w) dX                                           (eq. S4)

vanishes as the passes converge. Its work over the step, W = |int c (u - w) . (u - u_prev) dX|
(eq. S5), is logged against the strain energy int psi dX.

The plane contact terms are integrated only over the exterior facets near a plane
(:meth:`CompressionProblem.update_wall_facets`); the others contribute exact zeros.

The plate moves by t * D (t in [0, 1] the load parameter, D = (s_x, s_y, -travel)).
"""

from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI

from .. import _dolfinx
from ..errors import InfeasibleError, InputFileError
from ..mesh.tags import particle_of_tag
from .config import CompressConfig, require_resolved
from .materials import Material, cauchy_stress, lame, von_mises
from .contact.walls import container_planes, nitsche_plane_contact


def _owned_cell_vertices(msh) -> np.ndarray:
    """(owned cells, 4, 3) reference coordinates of the tetrahedra's vertices."""
    nloc = msh.topology.index_map(3).size_local
    return msh.geometry.x[_dolfinx.cell_nodes(msh)[:nloc, :4]]


def _cell_volumes(msh) -> np.ndarray:
    """Volumes of the owned cells (affine tetrahedra: |det(x1-x0, x2-x0, x3-x0)| / 6)."""
    x = _owned_cell_vertices(msh)
    return np.abs(np.linalg.det(x[:, 1:] - x[:, :1])) / 6.0


WALL_REACH = 0.5  # plane terms are integrated on facets closer than 2 x WALL_REACH x (largest edge)


def _max_edge(comm, msh) -> float:
    """Largest edge length of the (reference) mesh, over all ranks."""
    x = _owned_cell_vertices(msh)
    edges = [np.linalg.norm(x[:, a] - x[:, b], axis=1) for a in range(4) for b in range(a + 1, 4)]
    local = float(np.max(edges)) if len(x) else 0.0
    return comm.allreduce(local, op=MPI.MAX)


class CompressionProblem:
    """Forms, functions and derived quantities of one compression run.

    ``mesh, cell_tags, facet_tags, box`` are the mesh stage's objects (cell tag = particle
    id, shells id + ``shell_offset``); ``cfg`` is the configuration the forms are built
    from (kept as ``cfg``, never replaced; its "auto" keys resolved, :func:`~fem_app.compress.config.resolve_auto`).
    The problem owns the PETSc vectors of its
    functions: whoever creates it destroys it, :meth:`destroy` or a ``with`` block.
    """

    def __init__(self, mesh, cell_tags, facet_tags, box, cfg: CompressConfig, shell_offset=None,
                 particle_volume: float | None = None):
        require_resolved(cfg)
        self.mesh, self.cell_tags, self.facet_tags = mesh, cell_tags, facet_tags
        self.box = np.asarray(box, float).reshape(3)
        self.cfg = cfg
        self.comm = mesh.comm
        self.shell_offset = shell_offset
        self.material = Material(
            cfg.material, cfg.youngs_modulus, cfg.poisson_ratio, cfg.shell_youngs_modulus, cfg.shell_poisson_ratio
        )
        self.V = _dolfinx.vector_function_space(mesh, cfg.degree)
        self.u = fem.Function(self.V, name="u")
        self.u_prev = fem.Function(self.V, name="u_prev")
        self.du_last = fem.Function(self.V, name="du_last")  # increment of the last converged step
        self.anchor = fem.Function(self.V, name="stabilisation_anchor")  # w of eq. S1
        self.Q0 = _dolfinx.scalar_function_space(mesh, "DG", 0)
        self.S1 = _dolfinx.scalar_function_space(mesh, "Lagrange", 1)
        self.reg_scale = fem.Constant(mesh, 1.0)  # adaptive boost of the regularisation (stepping)
        self._setup_regions()
        # the particles' volume that final_volume_fraction refers to (true volume, fem_app.compress.volume)
        self.reference_volume = self.initial_volume if particle_volume is None else float(particle_volume)
        self._setup_plate()
        self._setup_forms()

    # -- regions ------------------------------------------------------------
    def _setup_regions(self):
        msh, ct = self.mesh, self.cell_tags
        imap = msh.topology.index_map(3)
        nloc, nall = imap.size_local, imap.size_local + imap.num_ghosts
        tags = np.full(nall, -1, dtype=np.int64)
        tags[ct.indices] = ct.values
        if np.any(tags[:nloc] < 0):
            raise InputFileError("mesh has cells without a region tag; re-run the mesh stage")
        pid = particle_of_tag(tags, self.shell_offset)
        # particle equivalent diameters from the owned cell volumes
        ids = np.unique(np.concatenate(self.comm.allgather(np.unique(pid[:nloc]))))
        slot = np.searchsorted(ids, pid[:nloc])
        vol = np.zeros(len(ids))
        np.add.at(vol, slot, _cell_volumes(msh))
        vol = self.comm.allreduce(vol, op=MPI.SUM)
        self.particle_ids = ids
        self.cell_particle = pid  # particle id of every local cell (owned + ghost; -1: untagged ghost)
        self.particle_volumes = vol
        self.initial_volume = float(vol.sum())
        size = (6.0 * vol / np.pi) ** (1.0 / 3.0)
        self.particle_size = size
        E, nu = self.material.region_values(tags[:nloc], self.shell_offset)
        mu, lmbda = lame(E, nu)
        c = self.cfg.regularisation * E / size[slot] ** 2

        def dg0(values, name):
            f = fem.Function(self.Q0, name=name)
            f.x.array[_dolfinx.cell_dofs(self.Q0)[:nloc, 0]] = values
            f.x.scatter_forward()
            return f

        self.E = dg0(E, "E")
        self.mu, self.lmbda, self.reg_coeff = dg0(mu, "mu"), dg0(lmbda, "lambda"), dg0(c, "c_reg")
        self.particle_id = dg0(pid[:nloc].astype(float), "particle_id")
        self.length_scale = float(np.mean(size))
        # scalar P1 dof -> particle id (particles are disjoint, so each node has one id)
        s_dofs = _dolfinx.cell_dofs(self.S1)[:nall]
        node_pid = np.full(self.S1.dofmap.index_map.size_local + self.S1.dofmap.index_map.num_ghosts, -1)
        node_pid[s_dofs.ravel()] = np.repeat(pid, 4)
        self.node_particle = node_pid

    # -- plate ----------------------------------------------------------------
    def _setup_plate(self):
        cfg, (Lx, Ly, Lz) = self.cfg, self.box
        if cfg.final_volume_fraction is not None:
            travel = Lz - self.reference_volume / (Lx * Ly * cfg.final_volume_fraction)
            if travel < 0:
                raise InfeasibleError(
                    f"final_volume_fraction {cfg.final_volume_fraction} is below the initial volume fraction "
                    f"{self.reference_volume / (Lx * Ly * Lz):.4f}; ask for a larger one"
                )
        elif cfg.plate_travel is not None:
            travel = cfg.plate_travel
        else:
            raise InfeasibleError("no plate motion given: set compress.plate_travel or compress.final_volume_fraction")
        if travel >= Lz or self.initial_volume / (Lx * Ly * (Lz - travel)) >= 1.0:
            raise InfeasibleError(
                f"plate travel {travel:g} would squeeze the particles (volume {self.initial_volume:.4g}) into a "
                f"container of volume {Lx * Ly * max(Lz - travel, 0):.4g}, inverting elements; reduce the travel"
            )
        self.travel = float(travel)
        self.plate_motion = np.array([cfg.plate_shear[0], cfg.plate_shear[1], -travel], float)
        c = self.cfg
        fr = {"bottom": c.friction, "plate": c.friction if c.plate_friction is None else c.plate_friction}
        fr.update({w: c.wall_friction for w in ("x0", "x1", "y0", "y1")})
        self.frictions = fr
        self.planes = container_planes(self.mesh, self.box, fr)
        self.plate = next(p for p in self.planes if p.name == "plate")

    def set_load(self, t_prev: float, t: float) -> None:
        """Place the plate at load parameter t; the step from t_prev gives the plate increment."""
        self.plate.point.value[:] = np.array([0.0, 0.0, self.box[2]]) + t * self.plate_motion
        self.plate.increment.value[:] = (t - t_prev) * self.plate_motion

    def set_regularisation_scale(self, scale: float) -> None:
        """s of eq. S2: the drag coefficient is s alpha E_b / L_b^2."""
        self.reg_scale.value = scale

    def initial_guess(self, scale: float) -> None:
        """u = u_prev + scale * (last converged increment): linear extrapolation in the load;
        the stabilisation anchor w (eq. S1) restarts at u_prev."""
        self.u.x.array[:] = self.u_prev.x.array + scale * self.du_last.x.array
        self.anchor.x.array[:] = self.u_prev.x.array

    def recentre_stabilisation(self) -> None:
        """w = u: one proximal-point pass (eq. S3 of :mod:`.stepping`) starts from the current iterate."""
        self.anchor.x.array[:] = self.u.x.array

    def undo_step(self) -> None:
        """u = u_prev: back to the last converged state (a failed step attempt)."""
        self.u.x.array[:] = self.u_prev.x.array

    def set_anchor(self, values: np.ndarray) -> None:
        """w = ``values`` (the local array of an earlier anchor, eq. S1)."""
        self.anchor.x.array[:] = values

    def restore(self, u: np.ndarray, du_last: np.ndarray) -> None:
        """A converged state from a checkpoint: u = u_prev = ``u``, last increment ``du_last`` (local arrays)."""
        self.u.x.array[:] = u
        self.du_last.x.array[:] = du_last
        self.u_prev.x.array[:] = self.u.x.array

    def commit_step(self) -> None:
        """Accept the current u as converged: remember its increment, then u_prev = u."""
        self.du_last.x.array[:] = self.u.x.array - self.u_prev.x.array
        self.u_prev.x.array[:] = self.u.x.array

    # -- forms --------------------------------------------------------------
    def _setup_forms(self):
        cfg, msh, u = self.cfg, self.mesh, self.u
        v = ufl.TestFunction(self.V)
        du = ufl.TrialFunction(self.V)
        d = msh.geometry.dim
        F = ufl.variable(ufl.Identity(d) + ufl.grad(u))
        psi = self.material.energy(F, self.mu, self.lmbda)
        P = ufl.diff(psi, F)
        qb = 1 if cfg.degree == 1 else 4
        dx_b = ufl.dx(domain=msh, metadata={"quadrature_degree": qb})
        dx_m = ufl.dx(domain=msh, metadata={"quadrature_degree": 2 * cfg.degree})
        ds_c = ufl.ds(domain=msh, metadata={"quadrature_degree": cfg.contact_quadrature_degree})
        N = ufl.FacetNormal(msh)
        h = ufl.CellDiameter(msh)
        gamma = fem.Constant(msh, float(cfg.nitsche_gamma0)) * self.E / h  # a Constant: no recompilation per value
        du_step = u - self.u_prev
        drag = u - self.anchor  # eq. S1
        c = self.reg_scale * self.reg_coeff
        R = ufl.inner(P, ufl.grad(v)) * dx_b + c * ufl.inner(drag, v) * dx_m
        self.contacts = [
            nitsche_plane_contact(pl, u, self.u_prev, v, P, N, gamma, cfg.nitsche_theta, 1e-12 * self.E)
            for pl in self.planes
        ]
        self.residual_form = fem.form(R)  # bulk terms; the plane terms are separate forms (below)
        self.jacobian_form = fem.form(ufl.derivative(R, u, du))
        # plane terms, integrated only over the facets near each plane (update_wall_facets)
        tdim = msh.topology.dim
        self._ext_facets = _dolfinx.exterior_facets(msh)
        msh.topology.create_connectivity(tdim - 1, tdim)
        f2c = msh.topology.connectivity(tdim - 1, tdim)
        ext_cells = np.array([f2c.links(f)[0] for f in self._ext_facets], dtype=np.int64)
        self._ext_cell_dofs = _dolfinx.cell_dofs(self.V)[ext_cells]
        self._dof_X = self.V.tabulate_dof_coordinates()
        self.wall_reach = WALL_REACH * _max_edge(self.comm, msh)
        placeholder = _dolfinx.facet_tags(msh, self._ext_facets)
        ds_w = ufl.ds(domain=msh, subdomain_data=placeholder, subdomain_id=1,
                      metadata={"quadrature_degree": cfg.contact_quadrature_degree})
        w = ufl.TestFunction(self.S1)
        wall_residual = sum(ct.residual for ct in self.contacts) * ds_w  # one kernel: one insertion per facet
        self._wall_templates = {
            "residual": _dolfinx.FacetMovableForm(wall_residual),
            "jacobian": _dolfinx.FacetMovableForm(ufl.derivative(wall_residual, u, du)),
            "force": {ct.plane.name: [_dolfinx.FacetMovableForm(ct.force[i] * ds_w) for i in range(d)]
                      + [_dolfinx.FacetMovableForm(ct.pressure * ds_w)] for ct in self.contacts},
            "pressure_node": {ct.plane.name: _dolfinx.FacetMovableForm(ct.pressure * w * ds_w) for ct in self.contacts},
        }
        self._wall_mask = None
        self.wall_facet_rebuilds = 0
        self.update_wall_facets()
        self.surface_node_form = fem.form(w * ds_c)
        self.strain_energy_form = fem.form(psi * dx_b)
        self.stab_work_form = fem.form(c * ufl.inner(drag, du_step) * dx_m)  # eq. S5 (before |.|)
        self.stab_force_form = [fem.form(c * drag[i] * dx_m) for i in range(d)]  # eq. S4
        self.stab_nodal_form = fem.form(c * ufl.inner(drag, v) * dx_m)  # its nodal forces
        self._node_particle = None
        self.volume_form = fem.form(ufl.det(F) * dx_b)
        ip = _dolfinx.interpolation_points(self.Q0)
        sigma = cauchy_stress(P, F)
        self.von_mises_expr = fem.Expression(von_mises(sigma), ip)
        self.detF_expr = fem.Expression(ufl.det(F), ip)
        self.von_mises = fem.Function(self.Q0, name="von_Mises")
        self.contact_pressure = fem.Function(self.S1, name="contact_pressure")
        self._detF = fem.Function(self.Q0)

    def update_wall_facets(self) -> bool:
        """Keep the plane contact terms on the facets that may touch a plane; True if the set grew.

        The terms of all planes (one form, so one matrix insertion per facet) are
        integrated over the exterior facets whose cell has a node (current position, plate
        at its current position) closer to some plane than ``2 wall_reach``; the set is
        rebuilt when a facet comes within ``wall_reach`` (= WALL_REACH x the largest edge)
        of a plane without being in it. A facet left out has a gap g > wall_reach >= h / 2
        to every plane, so its trial pressure -T.n - gamma0 E g / h could only be positive
        under a traction above gamma0 E / 2: its terms are exactly zero, and the results
        equal those of integrating over every surface facet (tested).
        """
        x = self._dof_X + self.u.x.array.reshape(-1, 3)
        xc = x[self._ext_cell_dofs]
        gap = np.min([((xc - ct.plane.point.value) @ ct.plane.normal).min(axis=1) for ct in self.contacts], axis=0)
        mask = self._wall_mask
        stale = mask is None or bool(np.any((gap < self.wall_reach) & ~mask))
        if not self.comm.allreduce(stale, op=MPI.LOR):
            return False
        grew = mask is not None
        self._wall_mask = gap < 2.0 * self.wall_reach
        tags = _dolfinx.facet_tags(self.mesh, self._ext_facets[self._wall_mask])
        tpl = self._wall_templates
        self.wall_residual_form = tpl["residual"].on_facets(tags)
        self.wall_jacobian_form = tpl["jacobian"].on_facets(tags)
        self.force_forms = {name: [f.on_facets(tags) for f in forms] for name, forms in tpl["force"].items()}
        self.pressure_node_forms = {name: f.on_facets(tags) for name, f in tpl["pressure_node"].items()}
        self.wall_facet_rebuilds += 1
        return grew

    @property
    def residual_forms(self) -> list:
        """The linear forms of the residual: bulk, then the planes' contact terms."""
        return [self.residual_form, self.wall_residual_form]

    @property
    def jacobian_forms(self) -> list:
        """The bilinear forms of the Jacobian (the planes' pattern lies inside the bulk's)."""
        return [self.jacobian_form, self.wall_jacobian_form]

    def __enter__(self) -> CompressionProblem:
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()

    def destroy(self) -> None:
        """Destroy the PETSc vectors wrapping the functions' arrays (see NewtonSolver.destroy)."""
        _dolfinx.destroy_function_vectors(
            (self.u, self.u_prev, self.du_last, self.anchor, self.von_mises, self.contact_pressure, self.particle_id))

    # -- evaluation helpers -------------------------------------------------
    def assemble_scalar(self, form) -> float:
        return self.comm.allreduce(fem.assemble_scalar(form), op=MPI.SUM)

    def plane_forces(self) -> dict[str, np.ndarray]:
        """Per plane: (Fx, Fy, Fz, Fn) = force the bodies exert on it and its compressive normal part."""
        return {name: np.array([self.assemble_scalar(f) for f in forms]) for name, forms in self.force_forms.items()}

    def min_det_F(self) -> float:
        self._detF.interpolate(self.detF_expr)
        nloc = self.mesh.topology.index_map(3).size_local
        local = self._detF.x.array[:nloc].min() if nloc else np.inf
        return self.comm.allreduce(local, op=MPI.MIN)

    def update_von_mises(self) -> float:
        """Cellwise (DG0) von Mises stress of the Cauchy stress; returns its maximum."""
        self.von_mises.interpolate(self.von_mises_expr)
        nloc = self.mesh.topology.index_map(3).size_local
        local = self.von_mises.x.array[:nloc].max() if nloc else 0.0
        return self.comm.allreduce(local, op=MPI.MAX)

    def update_contact_pressure(self) -> int:
        """Nodal contact pressure (lumped L2 projection of sum of plane pressures on the surfaces).

        Returns the number of active (particle, plane) contacts: pairs with a nodal pressure
        above 1e-9 E (rounding noise of a touching but unloaded surface stays below).
        """
        from dolfinx.fem.petsc import assemble_vector
        from petsc4py import PETSc

        nloc = self.S1.dofmap.index_map.size_local
        denom = assemble_vector(self.surface_node_form)
        denom.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        total = np.zeros(nloc)
        threshold = 1e-9 * self.cfg.youngs_modulus * denom.norm(PETSc.NormType.NORM_INFINITY)
        pairs = []
        for k, (name, form) in enumerate(self.pressure_node_forms.items()):
            vec = assemble_vector(form)
            vec.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
            arr = vec.array_r[:nloc].copy()
            total += arr
            active = np.unique(self.node_particle[:nloc][arr > threshold])
            pairs.append(np.stack([active, np.full(len(active), k)], axis=1))
            vec.destroy()
        d = denom.array_r[:nloc]
        self.contact_pressure.x.array[:nloc] = np.divide(total, d, out=np.zeros(nloc), where=d > 0)
        self.contact_pressure.x.scatter_forward()
        denom.destroy()
        allpairs = np.concatenate(self.comm.allgather(np.concatenate(pairs)))
        # (particle id, plane index) of every active wall contact, the same on every rank
        self.wall_contacts = np.unique(allpairs, axis=0) if len(allpairs) else np.zeros((0, 2), np.int64)
        return len(self.wall_contacts)

    def stabilisation_force(self) -> np.ndarray:
        """f_s of eq. S4 (3 components, over all ranks)."""
        return np.array([self.assemble_scalar(f) for f in self.stab_force_form])

    def stabilisation_work(self) -> float:
        """W of eq. S5: |int c (u - w) . (u - u_prev) dX|, the work of the drag over the step."""
        return abs(self.assemble_scalar(self.stab_work_form))

    def particle_drag(self) -> float:
        """sum_b |f_s,b|: the net stabilisation force (eq. S4) on each particle b, summed in
        magnitude (drags on different particles cannot cancel each other here)."""
        from dolfinx.fem.petsc import assemble_vector
        from petsc4py import PETSc

        if self._node_particle is None:
            from .particle_pc import node_particles

            self._node_particle = node_particles(self)[: self.V.dofmap.index_map.size_local]
        vec = assemble_vector(self.stab_nodal_form)
        vec.ghostUpdate(PETSc.InsertMode.ADD, PETSc.ScatterMode.REVERSE)
        nodal = vec.array_r.reshape(-1, 3)[: len(self._node_particle)]
        per = np.zeros((len(self.particle_ids), 3))
        np.add.at(per, self._node_particle, nodal)
        vec.destroy()
        per = self.comm.allreduce(per, op=MPI.SUM)
        return float(np.linalg.norm(per, axis=1).sum())

    def volume(self) -> float:
        return self.assemble_scalar(self.volume_form)
