"""PETSc SNES for the compression problem, with hooks for extra contact contributions.

Newton (``newtonls``; line search ``cfg.line_search``: ``l2`` by default, where ``bt``
had stalled and ``basic`` cycled on early contact problems (shared notes); on the
50-particle benchmark bed ``bt`` let 10x fewer Newton solves cycle between contact states
than ``l2`` (1 instead of 10 at steps up to 0.0125; bench/README.md), the benchmark and
the demo use it) drives DOLFINx assembly of the residual and
exact Jacobian of :class:`~fem_app.compress.problem.CompressionProblem`. The default
linear solver is a Krylov method with GAMG and the six rigid-body modes as near-null
space (CG for the symmetric frictionless theta = 1 variant, GMRES otherwise); MUMPS LU
is the option ``linear_solver = "mumps"`` (with ``factor_reuse``: GMRES on a kept LU,
:class:`_KeptLU`), and ``linear_solver = "particles"`` is GMRES with the per-particle
two-level preconditioner of :mod:`.particle_pc` (beds of many particles). Any PETSc option can be passed through
(``petsc_options``), overriding these defaults.

Extra contributions (particle-particle contact, :mod:`fem_app.compress.contact`) plug in through the
:class:`Contribution` protocol: they may extend the matrix sparsity, add entries to the
residual vector and blocks to the Jacobian; the solver calls them in every evaluation.
"""

from __future__ import annotations

import itertools
import time
from typing import Protocol

import numpy as np
from dolfinx.fem.petsc import assemble_matrix, assemble_vector, create_vector
from petsc4py import PETSc

from .. import _dolfinx
from .config import CompressConfig, require_resolved
from .solver_options import unused_options

_ids = itertools.count()
REUSE_KSP_LIMIT = 25  # factor_reuse: factorise again after a linear solve needing more GMRES iterations
REUSE_KSP_MAX_IT = 60  # factor_reuse: GMRES iterations per linear solve at most
REUSE_MAX_AGE = 50  # factor_reuse: Jacobians per factorisation at most
PASS_INNER_FACTOR = 0.1  # Newton of a contact pass after the first stops at this x contact_pass_rtol x R0


class Contribution(Protocol):
    """Extra terms of the residual and Jacobian (e.g. particle-particle contact).

    ``begin_step`` is called once per load step attempt (after the plate has moved, with
    u = the extrapolated initial guess, u_prev = the last converged state) and returns True when the sparsity needed by ``add_jacobian`` changed, so
    the matrix must be rebuilt (``insert_sparsity`` is then called on the new,
    unassembled pattern; insert every candidate block). ``add_residual`` adds into the
    ghosted local residual array (owned + ghost dofs, blocked layout) before the FE
    assembly; the solver then sums ghost contributions. ``add_jacobian`` adds blocks with
    ``A.setValuesBlockedLocal...(..., ADD_VALUES)``; write every candidate block in every
    call (zeros are fine), as PETSc squeezes unused slots at the first final assembly.

    Optional methods: ``create_matrix(J_form)`` returns a new preallocated matrix holding
    the form's pattern plus the contribution's couplings (columns on any rank); when a
    contribution has it, the solver builds the matrix with it instead of
    ``insert_sparsity`` (needed under MPI; at most one contribution may have it).
    ``research(problem) -> (again, pattern_changed)`` is called after a converged Newton
    solve (outer passes for large sliding): ``again`` asks for another solve from the
    converged state (e.g. the contact projections moved), ``pattern_changed`` for a new
    matrix. Passes stop when nothing asks again, when a solve needs no Newton iteration, or
    after ``cfg.contact_max_passes``, or when a pass started with a residual below
    ``cfg.contact_pass_rtol`` times the first pass's initial residual R0. The passes after the
    first are solved only to ``PASS_INNER_FACTOR`` x contact_pass_rtol x R0, the first one to
    ``cfg.contact_first_pass_factor`` x contact_pass_rtol x R0 (the projections are re-searched
    after it anyway, so the tail of a tighter solve would be spent on projections about to change;
    fewer Newton iterations and larger steps on the 50-particle benchmark bed: bench/README.md,
    "Fewer Newton iterations per load step" and "Figures quoted in docstrings"; past jamming the
    search and the drag's re-centring throw the residual back to 0.1-0.2 R0, so beds stop the
    first pass at 5e-2 R0: bench/README.md, 2026-12-22). ``cfg.contact_first_pass_iterations`` = k > 0 caps
    the first pass as the later ones (k = 1: a search after every Newton iteration). A first pass after which nothing
    moved is finished to the SNES tolerances. The later passes run, with
    ``cfg.contact_pass_iterations`` = k > 0,
    for at most k Newton iterations (a capped pass that lowered the residual goes on to the
    next search; one that raised it is solved on without the cap; the last pass allowed is
    finished without the cap to the pass tolerance).
    """

    def begin_step(self, problem) -> bool: ...

    def insert_sparsity(self, pattern) -> None: ...

    def add_residual(self, problem, b_local: np.ndarray) -> None: ...

    def add_jacobian(self, problem, A) -> None: ...


def rigid_body_modes(V) -> PETSc.NullSpace:
    """The six rigid-body modes (3 translations, 3 rotations) of a 3D vector space, orthonormalised."""
    import dolfinx.la

    imap = V.dofmap.index_map
    nl = imap.size_local
    x = V.tabulate_dof_coordinates()[:nl]
    modes = np.zeros((6, nl, 3))
    for k in range(3):
        modes[k, :, k] = 1.0
    modes[3, :, 0], modes[3, :, 1] = -x[:, 1], x[:, 0]
    modes[4, :, 0], modes[4, :, 2] = x[:, 2], -x[:, 0]
    modes[5, :, 2], modes[5, :, 1] = x[:, 1], -x[:, 2]
    vecs = [_dolfinx.petsc_block_vector(imap, 3) for _ in range(6)]
    for vec, mode in zip(vecs, modes):
        vec.array[:] = mode.ravel()
    dolfinx.la.orthonormalize(vecs)
    ns = PETSc.NullSpace().create(vectors=vecs, comm=V.mesh.comm)  # default would be COMM_WORLD
    for vec in vecs:
        vec.destroy()  # the null space keeps its own references
    return ns


def _python_pc_gmres(max_it: int, restart: int) -> dict[str, str]:
    """GMRES to 1e-10 for a preconditioner NewtonSolver sets in code (a PETSc python PC):
    right-preconditioned, so the residual it reduces is the true one; a linear solve that
    fails keeps its best iterate instead of stopping the Newton solve."""
    return {"ksp_type": "gmres", "ksp_pc_side": "right", "ksp_rtol": "1e-10", "ksp_atol": "1e-30",
            "ksp_max_it": str(max_it), "ksp_gmres_restart": str(restart), "snes_max_linear_solve_fail": "1000000",
            "pc_type": "none"}


def default_petsc_options(cfg) -> dict[str, str]:
    """SNES/KSP options from the config (before the pass-through ``petsc_options``)."""
    opts = {
        "snes_type": "newtonls",
        "snes_linesearch_type": cfg.line_search,
        "snes_rtol": f"{cfg.snes_rtol:g}",
        "snes_stol": "0",
        "snes_max_it": str(cfg.snes_max_it),
        "snes_divergence_tolerance": "-1",
    }
    if cfg.linear_solver == "particles":
        # the two-level per-particle preconditioner (particle_pc.py, set in NewtonSolver)
        opts.update(_python_pc_gmres(max_it=300, restart=100))
    elif cfg.linear_solver == "mumps":
        opts.update({"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"})
        if cfg.factor_reuse:
            # an LU factorisation kept over Newton iterations (_KeptLU.update decides when
            # to factorise again)
            opts.update(_python_pc_gmres(max_it=REUSE_KSP_MAX_IT, restart=REUSE_KSP_MAX_IT))
    else:
        symmetric = cfg.nitsche_theta == 1 and cfg.friction == 0 and cfg.wall_friction == 0
        opts.update(
            {
                "ksp_type": "cg" if symmetric else "gmres",
                "ksp_rtol": "1e-10",
                "ksp_atol": "1e-30",
                "ksp_max_it": "1000",
                "pc_type": "gamg",
                "pc_gamg_coarse_eq_limit": "1000",
                "mg_levels_ksp_type": "chebyshev",
                "mg_levels_pc_type": "jacobi",
            }
        )
    for entry in cfg.petsc_options:
        key, *val = entry.split()
        opts[key] = val[0] if val else ""
    return opts


class NewtonSolver:
    """SNES on the problem's residual/Jacobian plus any extra :class:`Contribution`."""

    def __init__(self, problem, contributions=(), options: dict[str, str] | None = None,
                 cfg: CompressConfig | None = None):
        self.problem = problem
        self.contributions = list(contributions)
        # the solver and step-control settings: the run's ("auto" keys resolved) or the problem's own
        self.cfg = cfg = problem.cfg if cfg is None else cfg
        require_resolved(cfg)
        self.prefix = f"compress{next(_ids)}_"
        self.options = default_petsc_options(cfg) if options is None else options
        self.options["snes_atol"] = f"{cfg.snes_atol * cfg.youngs_modulus * problem.length_scale**2:g}"
        self.b = create_vector(problem.residual_form)
        self.x = _dolfinx.function_vector(problem.u).copy()
        self.nullspace = rigid_body_modes(problem.V)
        self.snes = PETSc.SNES().create(problem.comm)
        self.snes.setOptionsPrefix(self.prefix)
        opts = PETSc.Options()
        for k, v in self.options.items():
            opts[self.prefix + k] = v
        self.snes.setFunction(self._residual, self.b)
        self.A = None
        self.passes = 0
        self.pass_histories: list[np.ndarray] = []  # residual norms of every pass of the last solve
        # wall time (s) by part: contribution terms (begin_step/research are timed by the
        # contributions themselves), DOLFINx assembly, and the whole SNES solve
        self.timings = {"contribution_assembly": 0.0, "bulk_assembly": 0.0, "snes": 0.0, "matrix_setup": 0.0}
        self._kept_lu = None  # set after the SNES options (a matrix may be built before)
        if not any(hasattr(c, "create_matrix") for c in self.contributions):
            self._build_matrix()  # else at the first begin_step (the couplings come from its search)
        self.snes.setFromOptions()
        if cfg.linear_solver == "mumps" and cfg.factor_reuse:
            self._kept_lu = _KeptLU(self.snes, self.prefix, self.options)
        self._particle_pc = None
        if cfg.linear_solver == "particles":
            from .particle_pc import ParticlePreconditioner

            self._particle_pc = ParticlePreconditioner(problem)
            pc = self.snes.getKSP().getPC()
            pc.setType("python")
            pc.setPythonContext(self._particle_pc)
        self.snes.setConvergenceHistory(reset=True)
        self._fnorms: list[float] = []
        self._pass_atol: float | None = None
        self._first_pass_rtol: float | None = None
        self.snes.setConvergenceTest(self._converged)

    def _converged(self, snes, it, norms):
        """PETSc's default test (snes_atol, snes_rtol, snes_max_it; snes_stol is 0) plus the
        test of the contact passes (``_pass_atol``, see :meth:`solve`) and a
        stagnation test: after ``cfg.snes_stagnation`` iterations that did not bring the
        residual below half of the best one before them, give up (DIVERGED_LOCAL_MIN). A
        Newton cycling between contact states (stick/slip, open/closed) never converges;
        the stepper then cuts the step and boosts the regularisation at once instead of
        after ``snes_max_it`` iterations."""
        R = PETSc.SNES.ConvergedReason
        fnorm = float(norms[2])
        if it == 0:
            self._fnorms = []
        h = self._fnorms
        h.append(fnorm)
        rtol, atol, _, max_it = snes.getTolerances()
        if not np.isfinite(fnorm):
            return R.DIVERGED_FNORM_NAN
        if fnorm <= atol:
            return R.CONVERGED_FNORM_ABS
        if it > 0 and fnorm <= rtol * h[0]:
            return R.CONVERGED_FNORM_RELATIVE
        if it == 0 and self._pass_atol is None and self._first_pass_rtol is not None:
            self._pass_atol = self._first_pass_rtol * fnorm  # the first pass: R0 is this residual
        if self._pass_atol is not None and fnorm <= self._pass_atol:
            return R.CONVERGED_FNORM_ABS
        if it >= max_it:
            return R.DIVERGED_MAX_IT
        window = self.cfg.snes_stagnation
        if window and len(h) >= window + 4 and min(h[-window:]) > 0.5 * min(h[:-window]):
            return R.DIVERGED_LOCAL_MIN
        return R.ITERATING

    def _build_matrix(self):
        t0 = time.perf_counter()
        if self.A is not None:
            self.A.destroy()
        makers = [c for c in self.contributions if hasattr(c, "create_matrix")]
        if len(makers) > 1 or (makers and len(self.contributions) > 1):
            raise ValueError("NewtonSolver: a contribution with create_matrix must be the only contribution")
        if makers:
            self.A = makers[0].create_matrix(self.problem.jacobian_form)
        else:
            self.A = _dolfinx.matrix_with_extra_blocks(
                self.problem.jacobian_form, [c.insert_sparsity for c in self.contributions]
            )
        self.A.setNearNullSpace(self.nullspace)
        self.snes.setJacobian(self._jacobian, self.A)
        if self._kept_lu is not None:
            self._kept_lu.invalidate()  # a new matrix gets a new factorisation
        self.timings["matrix_setup"] += time.perf_counter() - t0

    def _set_u(self, x):
        u = _dolfinx.function_vector(self.problem.u)
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(u)
        u.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)

    def _residual(self, snes, x, b):
        self._set_u(x)
        t0 = time.perf_counter()
        with b.localForm() as bl:
            bl.set(0.0)
            for c in self.contributions:
                c.add_residual(self.problem, bl.array)
        t1 = time.perf_counter()
        for form in self.problem.residual_forms:
            assemble_vector(b, form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        self.timings["contribution_assembly"] += t1 - t0
        self.timings["bulk_assembly"] += time.perf_counter() - t1

    def _jacobian(self, snes, x, A, P):
        t0 = time.perf_counter()
        A.zeroEntries()
        if self.contributions:
            for c in self.contributions:
                c.add_jacobian(self.problem, A)
            A.assemble(PETSc.Mat.AssemblyType.FLUSH)
        t1 = time.perf_counter()
        for form in self.problem.jacobian_forms:
            assemble_matrix(A, form)  # adds into A (the plane forms' pattern is inside the bulk's)
        A.assemble()
        self.timings["contribution_assembly"] += t1 - t0
        self.timings["bulk_assembly"] += time.perf_counter() - t1
        if self._kept_lu is not None:
            self._kept_lu.update(A)

    def begin_step(self):
        if any([c.begin_step(self.problem) for c in self.contributions]) or self.A is None:
            self._build_matrix()

    def _snes_solve(self) -> tuple[bool, int, np.ndarray]:
        _dolfinx.function_vector(self.problem.u).copy(self.x)
        t0 = time.perf_counter()
        self.snes.solve(None, self.x)
        self.timings["snes"] += time.perf_counter() - t0
        self._set_u(self.x)
        reason = self.snes.getConvergedReason()
        its = self.snes.getIterationNumber()
        hist = np.array(self.snes.getConvergenceHistory()[0][: its + 1])
        return reason > 0, its, hist

    def solve(self, recentre=None) -> tuple[bool, int, np.ndarray]:
        """Newton from the current u, with outer passes (``research``, class Contribution);
        returns (converged, Newton iterations summed over passes, residual norms of the last
        pass that iterated); ``pass_histories`` keeps the residual norms of every pass.

        ``recentre``: the proximal-point passes (:class:`~fem_app.compress.stepping.ProximalPasses`,
        eq. S3 of :mod:`.stepping`), called after every converged pass: it moves the
        stabilisation anchor to the current iterate and returns True when the drag left is
        too large; another pass then follows, within ``max(contact_max_passes,
        recentre.max_anchors)`` passes while the drag is above its tolerance and within
        ``contact_max_passes`` once it is below (``recentre.settled``): the anchors' budget is
        not spent on contact passes that no longer move the drag. It rides on the contact
        passes: with ``contact_pass_iterations`` = k a re-centred pass costs at most k Newton
        iterations. When a pass after the first fails, ``recentre.recover()`` may restore the
        state it started from with a larger drag coefficient (True): the pass is then solved
        again (recover raises the coefficient each time, up to the step's first one)."""
        self.begin_step()
        self.passes = 0
        total, hists = 0, []
        refiners = [c for c in self.contributions if hasattr(c, "research")]
        cfg = self.cfg
        contact_limit = cfg.contact_max_passes if refiners else 1
        # the most passes this solve may make (the first pass's tolerance and cap depend on it)
        max_passes = contact_limit if recentre is None else max(contact_limit, recentre.max_anchors)
        pass_rtol = cfg.contact_pass_rtol
        self._pass_atol = None
        if refiners and pass_rtol > 0 and max_passes > 1:
            # the first pass too is re-searched: solve it only to contact_first_pass_factor x
            # contact_pass_rtol x R0 (0.1: as far as the later ones)
            self._first_pass_rtol = cfg.contact_first_pass_factor * pass_rtol
        cap = cfg.contact_pass_iterations if refiners else 0
        first_cap = cfg.contact_first_pass_iterations if refiners and max_passes > 1 else 0
        max_it = self.snes.getTolerances()[3]
        while True:
            if recentre is not None:
                max_passes = recentre.pass_limit(contact_limit)
            pass_cap = first_cap if self.passes == 0 else cap
            if self.passes <= 1:  # the first pass's cap, then the later passes' one
                self.snes.setTolerances(max_it=min(pass_cap, max_it) if pass_cap else max_it)
            ok, its, hist = self._snes_solve()
            if pass_cap and not ok and its == pass_cap:
                if hist[-1] < hist[0]:
                    ok = True  # a capped pass that lowered the residual: search again from there
                else:
                    # its iterations raised the residual: solve this pass without the cap
                    # (failing the step here wasted a third of the failed attempts)
                    self.snes.setTolerances(max_it=max_it)
                    ok, more, rest = self._snes_solve()
                    self.snes.setTolerances(max_it=min(pass_cap, max_it))
                    its, hist = its + more, np.concatenate([hist, rest[1:]])
            self.passes += 1
            total += its
            hists.append(hist)
            if not ok and recentre is not None and self.passes > 1 and recentre.recover():
                continue  # a pass failed at a reduced drag coefficient: solved again at the one before
            if refiners and pass_rtol > 0 and self.passes == 1:
                # the passes end within contact_pass_rtol of the first residual: solving the
                # next passes' frozen projections much further than that buys nothing
                self._pass_atol = PASS_INNER_FACTOR * pass_rtol * hist[0]
            if (ok and cap and self.passes > 1 and self.passes >= max_passes and its >= cap and self._pass_atol is not None
                    and hist[-1] > self._pass_atol):
                # the last pass allowed stopped at its iteration cap short of the pass tolerance:
                # finish it, so that the step ends in equilibrium (the force balance S6 closes)
                self.snes.setTolerances(max_it=max_it)
                ok, more, rest = self._snes_solve()
                total += more
                hists[-1] = np.concatenate([hist, rest[1:]])
                while not ok and recentre is not None and recentre.recover():
                    ok, more, rest = self._snes_solve()  # again from the pass's start, larger drag
                    total += more
                    hists.append(rest)
            if not ok or (self.passes > 1 and its == 0) or self.passes >= max_passes:
                break
            # the stabilisation anchor moves (and another pass follows) before the contact
            # passes' own stopping test, which does not see the drag
            stab_again = recentre is not None and recentre()
            # the projections' fixed point converges linearly: a pass that started this close
            # to equilibrium leaves the next one less to do than the tolerance asks
            if not stab_again and self.passes > 1 and hist[0] <= pass_rtol * hists[0][0]:
                if recentre is not None:
                    recentre.withdraw()
                break
            results = [c.research(self.problem) for c in refiners]
            again = any(a for a, _ in results) or stab_again
            finish = not again and self.passes == 1 and self._first_pass_rtol is not None
            if not (again or finish):
                if recentre is not None:
                    recentre.withdraw()  # re-centred for a pass that does not follow
                break
            if any(changed for _, changed in results):
                self._build_matrix()
            if finish:
                # nothing moved after the loose first pass: finish it to the SNES tolerances
                self._pass_atol = self._first_pass_rtol = None
                self.snes.setTolerances(max_it=max_it)
                ok, its, hist = self._snes_solve()
                self.passes += 1
                total += its
                hists.append(hist)
                break
        self._pass_atol = self._first_pass_rtol = None
        self.snes.setTolerances(max_it=max_it)
        self.pass_histories = hists
        worked = [h for h in hists if len(h) > 1]
        return ok, total, (worked[-1] if worked else hists[-1])

    @property
    def options_read_elsewhere(self) -> frozenset[str]:
        """PETSc options (names without the prefix) that PETSc read through a solver object
        of its own rather than the SNES's: the LU options of ``factor_reuse``."""
        return frozenset() if self._kept_lu is None else self._kept_lu.options_read

    @property
    def factorisations(self) -> int | None:
        """LU factorisations done with ``factor_reuse`` (None without it)."""
        return None if self._kept_lu is None else self._kept_lu.factorisations

    def residual_norm(self) -> float:
        """||R(u)|| at the current u."""
        self._residual(self.snes, _dolfinx.function_vector(self.problem.u), self.b)
        return self.b.norm()

    def jacobian_matrix(self) -> PETSc.Mat:
        """The assembled Jacobian at the current u."""
        self._jacobian(self.snes, _dolfinx.function_vector(self.problem.u), self.A, self.A)
        return self.A

    def __enter__(self) -> NewtonSolver:
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()

    def destroy(self):
        """Destroy every PETSc object the solver made, explicitly: petsc4py 3.18 defers
        destroying parallel objects left to the garbage collector, and ranks holding
        different garbage at PetscFinalize deadlock (a known PETSc 3.18 problem). The
        problem is its creator's to destroy (:meth:`CompressionProblem.destroy`)."""
        if self._kept_lu is not None:
            self._kept_lu.destroy()
        if self._particle_pc is not None:
            self._particle_pc.destroy()
        for obj in (self.snes, self.A, self.b, self.x, self.nullspace):
            if obj is not None:
                obj.destroy()
        opts = PETSc.Options()
        for k in self.options:
            opts.delValue(self.prefix + k)


class _KeptLU:
    """``factor_reuse``: GMRES (right-preconditioned) on the SNES Jacobian with, as its
    preconditioner (a PETSc python PC), an LU factorisation of a copy of an earlier Jacobian.

    Late in a compression one numeric factorisation costs ~50 triangular solves, and the
    Jacobian changes little from one Newton iteration to the next (a few contact points
    change state), so a kept factorisation preconditions GMRES to 1e-10 in a few
    iterations: the Newton iterates are those of exact Newton up to that tolerance. The
    copy is factorised again (:meth:`update`, called after every Jacobian assembly) when
    the last linear solve needed more than ``REUSE_KSP_LIMIT`` GMRES iterations or
    failed, after ``REUSE_MAX_AGE`` Jacobians, and for a new matrix (:meth:`invalidate`).
    The LU package and ordering options (``pc_factor_*``) are those of the solver.
    """

    def __init__(self, snes, prefix: str, options: dict[str, str]):
        self.snes = snes
        self.outer = snes.getKSP()
        self.lu = PETSc.KSP().create(self.outer.getComm())
        self.lu.setOptionsPrefix(prefix + "kept_")
        opts = PETSc.Options()
        self._keys = [prefix + "kept_" + k for k in options if k.startswith("pc_factor_")]
        for k in options:
            if k.startswith("pc_factor_"):
                opts[prefix + "kept_" + k] = options[k]
        self.lu.setType("preonly")
        self.lu.getPC().setType("lu")
        self.lu.setFromOptions()
        # the LU options reach PETSc through this KSP, not through the SNES's own (python) PC
        forwarded = [k for k in options if k.startswith("pc_factor_")]
        unread = unused_options(prefix + "kept_", forwarded) or []
        self.options_read = frozenset(k for k in forwarded if k not in unread)
        pc = self.outer.getPC()
        pc.setType("python")
        pc.setPythonContext(self)
        self.P = None
        self.age = None  # Jacobians since the last factorisation (None: none valid)
        self.factorisations = 0

    def invalidate(self):
        self.age = None

    def update(self, A):
        """After the Jacobian A is assembled: factorise a copy of it, or keep the last factorisation."""
        last_ok = self.outer.getConvergedReason() > 0 and self.outer.getIterationNumber() <= REUSE_KSP_LIMIT
        if self.age is not None and self.age < REUSE_MAX_AGE and last_ok:
            self.age += 1
            return
        if self.P is not None:
            self.P.destroy()
        self.P = A.duplicate(copy=True)
        self.lu.setOperators(self.P)
        self.lu.setUp()  # the numeric factorisation
        self.age = 0
        self.factorisations += 1

    def apply(self, pc, x, y):  # PETSc python PC
        self.lu.solve(x, y)

    def destroy(self):
        self.lu.destroy()
        if self.P is not None:
            self.P.destroy()
        opts = PETSc.Options()
        for k in self._keys:
            opts.delValue(k)
