"""Adaptive load stepping in the plate-motion parameter t in [0, 1].

Each step moves the plate from t to t + dt and solves with Newton, starting from the
last converged state plus the last step's increment scaled to the new step size (a
linear extrapolation: a floating particle pushed by the plate then starts exactly
right). The stabilisation drag c (u - w) of :mod:`.problem` (eq. S1), anchored at
w = u_prev in the first pass of a step, is a viscosity in load time: its coefficient
is scaled by (1 / steps) / dt, so the drag on a particle moving
at a given rate (displacement per unit load) does not depend on the step size; a
nominal step (dt = 1 / steps) uses the configured alpha. A step that fails (SNES
diverged, or an element inverted, det F <= 0) is undone and retried with dt / 2 and,
as Abaqus' adaptive stabilisation does, with the
regularisation coefficient multiplied by ``BOOST_FACTOR`` besides (a snap-through, e.g. a
tilted frictionless particle or a faceted sphere on a mesh vertex rotating flat, needs
damping rather than a smaller step; at most ``MAX_BOOST``). The boost halves again
after every step that converged without a cut; the regularisation work of every step
is logged, so the boost is visible. After a step that needed at most
``easy_iterations`` Newton iterations in each of its solves (contact passes) dt grows
by ``grow_factor`` (capped at ``max_step``). When dt would fall below ``min_step`` the run stops with
:class:`StepTooSmall`, leaving the outputs of every converged step in place.

Proximal-point passes (docs/stabilisation.md). The first pass of a step has the drag
anchored at u_prev. Each further pass k re-centres it on the last iterate and solves

    R_phys(u_k) + c (u_k - u_{k-1}) = 0,                                   (eq. S3)

the proximal-point iteration of the physical problem R_phys = 0 (Rockafellar, SIAM J.
Control Optim. 14, 1976). A particle on which no force acts is at rest after one pass;
on a loaded one the drag force shrinks by about c / (c + K) per pass (K its stiffness in
the contact network), so the stabilisation force f_s (eq. S4) goes to zero where the bed
carries load. On a mechanism (a driving force, no stiffness) the drag stays while the body
walks F / c per pass, so after a pass that did not halve the drag c shrinks
(``stabilisation_shrink``, down to ``stabilisation_floor`` x the first one; the fixed point
does not depend on c). The passes stop when sum_b |f_s,b| (net drag per particle, summed) is at
most ``stabilisation_tol`` x max(plate force, bottom force, that sum after the first
pass), or after ``stabilisation_passes`` anchors (more while each pass halves the drag, up
to ``stabilisation_max_passes``; 1: the drag stays anchored at u_prev); the drag left is in the history (``stabilisation_force_z``, ``stabilisation_work``,
``stabilisation_passes``). The passes are the solver's outer contact passes
(:meth:`~fem_app.compress.solver.NewtonSolver.solve`): the anchor moves where the contact
projections are searched again, so a re-centred pass costs what a contact pass costs. A
pass that fails at a reduced coefficient is solved again at a larger one
(:meth:`ProximalPasses.recover`); at the first coefficient it fails the step (cut and
retried as above).
"""

from __future__ import annotations

import dataclasses

from ..errors import InfeasibleError

BOOST_FACTOR = 2.0  # regularisation multiplier per failed attempt (x 2 more from the halved step)
MAX_BOOST = 1.0e4
MAX_WALL_RESOLVES = 3  # re-solves of a step after the near-wall facet sets grew


class StepTooSmall(InfeasibleError):
    """The load step fell below the minimum without convergence."""


@dataclasses.dataclass
class StepState:
    """The stepping state after a converged step (what a checkpoint must restore)."""

    step: int = 0
    t: float = 0.0
    dt: float = 0.05
    last_step: float = 0.0  # size of the last converged step (scales the extrapolated guess)
    boost: float = 1.0  # multiplier of the regularisation coefficient


@dataclasses.dataclass
class StepResult:
    state: StepState
    iterations: int
    residuals: list
    step_size: float
    cuts: int
    stabilisation_work: float  # W of the step, eq. S5 of problem.py
    stabilisation_force: list  # f_s of eq. S4 (enters the force balance)
    stabilisation_passes: int  # anchors of the step (eq. S3; 1: w = u_prev)
    forces: dict  # problem.plane_forces() of the converged state (friction needs u_prev of the step)


def _reason_name(code: int) -> str:
    """PETSc's name of a SNES converged reason (e.g. DIVERGED_LOCAL_MIN: stagnated)."""
    from petsc4py import PETSc

    names = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if k.isupper()}
    return f"SNES {names.get(code, code)}"


def advance(problem, solver, state: StepState, log=print) -> StepResult:
    """Take one converged load step from ``state`` (cutting as needed); updates u and u_prev.

    The step control (``steps``, ``min_step``, ``grow_factor``, ``easy_iterations``, the
    stabilisation passes) is read from the solver's configuration ``solver.cfg``."""
    cfg = solver.cfg
    dt = min(state.dt, 1.0 - state.t)
    cuts = 0
    boost = state.boost
    while True:
        t_new = 1.0 if state.t + dt >= 1.0 - 1e-12 else state.t + dt
        # a viscosity in load time: the first pass's drag c (u - u_prev) with c ~ 1/dt is a drag
        # ~ velocity, the same for any step size (a nominal step 1/steps has the configured coefficient)
        problem.set_regularisation_scale(boost / (cfg.steps * (t_new - state.t)))
        problem.set_load(state.t, t_new)
        problem.initial_guess(dt / state.last_step if state.last_step > 0 else 0.0)
        problem.update_wall_facets()
        # a facet that came within reach of a wall during the solve: solved again with its terms
        prox = ProximalPasses(problem, cfg)
        ok, its, hist = _solve_with_walls(problem, solver, prox)
        if ok:
            break
        problem.undo_step()
        cuts += 1
        dt = dt / 2
        boost = min(BOOST_FACTOR * boost, MAX_BOOST)
        log(
            f"step {state.step + 1}: no convergence ({_reason_name(solver.snes.getConvergedReason())}), "
            f"cut step to {dt:.3g}, regularisation boost x{boost:g}; residuals {' '.join(f'{r:.2e}' for r in hist)}"
        )
        if dt < cfg.min_step:
            problem.set_load(state.t, state.t)
            raise StepTooSmall(
                f"load step fell below min_step = {cfg.min_step:g} at plate displacement "
                f"{state.t * problem.travel:.6g} (step {state.step}); outputs up to that step are valid; "
                "try a smaller min_step, more steps, a larger regularisation or the mumps solver"
            )
    prox.settle(solver)
    if prox.anchors > 1:
        log(f"step {state.step + 1}: {prox.summary()}")
    taken = t_new - state.t
    work = problem.stabilisation_work()
    stab_force = problem.stabilisation_force().tolist()
    forces = problem.plane_forces()
    problem.commit_step()
    # easy: no pass of the step needed more than easy_iterations (the outer contact passes
    # after the first are short corrections; their sum would never count as easy)
    hardest = max((len(h) - 1 for h in solver.pass_histories), default=its)
    grow = cfg.grow_factor if (hardest <= cfg.easy_iterations and cuts == 0) else 1.0
    new_dt = min(max(taken, dt) * grow, cfg.max_step)
    new_state = StepState(step=state.step + 1, t=t_new, dt=new_dt, last_step=taken, boost=boost if cuts else max(1.0, boost / 2))
    return StepResult(new_state, its, [float(r) for r in hist], taken, cuts, work, stab_force, prox.anchors, forces)


def _solve_with_walls(problem, solver, recentre):
    """One Newton solve, solved again while the near-wall facet sets grow; ok also needs det F > 0."""
    ok, its, hist = solver.solve(recentre)
    for _ in range(MAX_WALL_RESOLVES):
        if not (ok and problem.update_wall_facets()):
            break
        ok, more, hist = solver.solve(recentre)
        its += more
    return ok and problem.min_det_F() > 0, its, hist


SLOW_PASS = 0.5  # a proximal pass that leaves more than this fraction of the net drag is slow


class ProximalPasses:
    """The re-centring test of eq. S3, called by the solver after every converged pass.

    Measures D = sum_b |f_s,b| (:meth:`CompressionProblem.particle_drag`) and, while D >
    ``stabilisation_tol`` x max(plate force, bottom force, D of the first pass), moves the
    anchor w to the current iterate and asks for another pass:

    * a pass that left more than ``SLOW_PASS`` of the previous pass's D (a mechanism walking
      F / c per pass, or c not small against the contact stiffness) multiplies the drag
      coefficient c by ``stabilisation_shrink`` for the next passes, down to
      ``stabilisation_floor`` x the step's first-pass coefficient: the proximal parameter 1 / c
      grows over the passes, with which the rate of the proximal-point method goes to zero
      (Rockafellar 1976, Theorem 2: superlinear when it grows without bound), and a walking mechanism covers
      1 / shrink times the distance of the pass before, so it meets what stops it in a
      logarithmic number of passes;
    * the stabilisation asks for another pass within ``stabilisation_passes`` anchors, or
      beyond while each pass at least halves D; besides, the anchor is re-centred at every
      contact pass the solver makes anyway (the search found moved projections) while D is
      above the tolerance, up to ``stabilisation_max_passes`` anchors (the larger of the two)
      in all: drag does not build up over contact passes after the stabilisation's own.

    A pass after the first that fails (Newton diverged or stagnated) at a coefficient below
    the step's first one does not fail the step: :meth:`recover` puts u back where the pass
    started and multiplies the coefficient by 1 / ``stabilisation_shrink`` (at most back to
    the first one), which becomes the floor for the rest of the step, and the pass is solved
    again (the stepper's boost after a failed step, applied to the pass). A failure at the
    first coefficient fails the step (cut and retried, as before).
    """

    def __init__(self, problem, cfg):
        self.problem = problem
        self.cfg = cfg  # stabilisation_passes, stabilisation_max_passes, stabilisation_tol, _shrink, _floor
        self.anchors = 1  # anchors used in the step (1: w = u_prev)
        self.drags: list[float] = []
        self.scales: list[float] = []  # the coefficient's scale s (eq. S2) in every measured pass
        self.recovered = 0  # failed passes undone (recover)
        self._first_scale = float(problem.reg_scale.value)
        self._floor = cfg.stabilisation_floor * self._first_scale  # the coefficient's scale stays >= this
        self._previous = None  # (anchor, scale) before the last re-centring
        self._start = None  # u after the last converged pass (where the next pass starts)
        self.settled = False  # the last measured drag was within stabilisation_tol of the load

    @property
    def max_anchors(self) -> int:
        """Anchors of a step at most: 1 with ``stabilisation_passes = 1`` (the drag anchored at
        u_prev), else the larger of ``stabilisation_passes`` and ``stabilisation_max_passes``."""
        if self.cfg.stabilisation_passes == 1:
            return 1
        return max(self.cfg.stabilisation_passes, self.cfg.stabilisation_max_passes)

    def pass_limit(self, contact_passes: int) -> int:
        """Passes the solver may make, given its own limit ``contact_passes``: the anchors'
        budget (:attr:`max_anchors`) while the drag is above its tolerance, ``contact_passes``
        once a pass has ended with it below (:attr:`settled`), so that the anchors' budget is
        not spent on contact passes that no longer move the drag."""
        return contact_passes if self.settled else max(contact_passes, self.max_anchors)

    def _undo_recentring(self) -> None:
        anchor, scale = self._previous
        self.problem.set_anchor(anchor)
        self.problem.set_regularisation_scale(scale)
        self.anchors -= 1
        self._previous = None

    def settle(self, solver) -> None:
        """After the solve: a pass that followed a re-centring but needed no Newton iteration
        (the released drag was below the pass tolerance) left u where it was, so it is in
        equilibrium with the previous anchor and coefficient: restore them (f_s then closes
        the balance)."""
        if self._previous is not None and len(solver.pass_histories[-1]) == 1:
            self._undo_recentring()
        self._previous = None

    def recover(self) -> bool:
        """After a failed pass (not the first): when the coefficient is below the step's first
        one, restore u to where the pass started (the state after the last converged pass),
        raise the coefficient by 1 / shrink (at most to the first one; the step's floor from
        now on) and return True (the solver solves the pass again); False otherwise."""
        scale = float(self.problem.reg_scale.value)
        if self._start is None or scale >= self._first_scale:
            return False
        self.problem.u.x.array[:] = self._start
        raised = min(self._first_scale, scale / self.cfg.stabilisation_shrink)
        self.problem.set_regularisation_scale(raised)
        self._floor = raised
        self.recovered += 1
        return True

    def __call__(self) -> bool:
        problem, cfg = self.problem, self.cfg
        self._start = problem.u.x.array.copy()
        drag = problem.particle_drag()
        self.drags.append(drag)
        scale = float(problem.reg_scale.value)
        self.scales.append(scale)
        forces = problem.plane_forces()
        load = max(abs(forces["plate"][3]), abs(forces["bottom"][3]), self.drags[0])
        self._previous = None
        self.settled = drag <= cfg.stabilisation_tol * load
        if self.settled or self.anchors >= self.max_anchors:
            return False
        slow = len(self.drags) > 1 and drag > SLOW_PASS * self.drags[-2]
        self._previous = (problem.anchor.x.array.copy(), scale)
        problem.recentre_stabilisation()
        if slow:
            problem.set_regularisation_scale(max(self._floor, cfg.stabilisation_shrink * scale))
        self.anchors += 1
        # a pass asked for on the drag's behalf: within stabilisation_passes anchors, or while
        # the passes halve the drag; otherwise the anchor rides on the contact passes only
        return self.anchors <= cfg.stabilisation_passes or not slow

    def withdraw(self) -> None:
        """No pass follows the re-centring of the last call (the contact passes ended): undo it,
        u is in equilibrium with the anchor and coefficient before."""
        if self._previous is not None:
            self._undo_recentring()

    def summary(self) -> str:
        drags = " ".join(f"{d:.3e}" for d in self.drags)
        scales = " ".join(f"{s / self._first_scale:.3g}" for s in self.scales)
        undone = f"; {self.recovered} failed pass(es) solved again at a larger coefficient" if self.recovered else ""
        return f"stabilisation passes: net drag {drags}; coefficient / first {scales}{undone}"
