"""The proximal-point passes (ProximalPasses, docs/stabilisation.md) on a mechanism, as a
one-degree-of-freedom model problem solved exactly, pass by pass.

Model: a body driven by a constant force F (a particle at the friction limit, a sphere
sliding off another) that is free over a gap g and then meets a stop of stiffness K:

    R_phys(u) = -F + K max(0, u - g),       equilibrium u* = g + F / K.

Pass k solves R_phys(u_k) + c_k (u_k - w_k) = 0 exactly (w_k = u_{k-1}, eq. S3); on the
free part the body walks F / c_k per pass with the drag F unchanged. With a fixed c the
passes reach the cap with the whole driving force left as drag when g c / F exceeds the
cap; with c shrinking after every slow pass (stabilisation_shrink) the walk grows
geometrically and the passes converge below the tolerance, to the equilibrium u*, which
does not depend on the first coefficient (alpha and alpha / 4).
"""

from types import SimpleNamespace

import numpy as np
import pytest

from fem_app.compress.config import CompressConfig
from fem_app.compress.stepping import ProximalPasses

F, K, GAP = 1.0, 1.0e3, 1.0  # driving force, stiffness of the stop, free travel before it


class Mechanism:
    """The CompressionProblem interface ProximalPasses uses, on the model R_phys above."""

    def __init__(self, c0, gap=GAP):
        self.c0, self.gap = c0, gap
        self.u = SimpleNamespace(x=SimpleNamespace(array=np.zeros(1)))
        self.anchor = SimpleNamespace(x=SimpleNamespace(array=np.zeros(1)))
        self.reg_scale = SimpleNamespace(value=1.0)

    @property
    def c(self):
        return self.reg_scale.value * self.c0

    def solve_pass(self):
        """u of R_phys(u) + c (u - w) = 0 (exact: the residual is piecewise linear, increasing)."""
        w, c = self.anchor.x.array[0], self.c
        free = w + F / c
        self.u.x.array[:] = free if free <= self.gap else (F + c * w + K * self.gap) / (c + K)

    def particle_drag(self):
        return abs(self.c * (self.u.x.array[0] - self.anchor.x.array[0]))

    def plane_forces(self):
        stop = K * max(0.0, self.u.x.array[0] - self.gap)
        return {"plate": np.array([0, 0, 0, F]), "bottom": np.array([0, 0, 0, stop])}

    def recentre_stabilisation(self):
        self.anchor.x.array[:] = self.u.x.array

    def set_anchor(self, values):
        self.anchor.x.array[:] = values

    def set_regularisation_scale(self, scale):
        self.reg_scale.value = scale


def passes(c0, gap=GAP, **keys):
    """Passes as the solver makes them (solve, then ask) until ProximalPasses stops asking; the
    shrinking coefficient switched on (shrink 1/4, up to 16 passes) unless ``keys`` say otherwise."""
    cfg = CompressConfig(**{"stabilisation_shrink": 0.25, "stabilisation_max_passes": 16, **keys})
    problem = Mechanism(c0, gap)
    prox = ProximalPasses(problem, cfg)
    problem.solve_pass()  # the first pass, anchored at u_prev = 0
    count = 1
    while prox() and count < 100:
        problem.solve_pass()
        count += 1
    return problem, prox, count


C0 = 20.0  # F / GAP units: the first pass walks 1/20 of the gap


def test_fixed_coefficient_hits_the_cap_with_the_driving_force_left_as_drag():
    # 20 passes of walking F / c0 would be needed to reach the stop
    problem, prox, count = passes(C0, stabilisation_shrink=1.0)
    assert count == prox.cfg.stabilisation_passes
    assert prox.drags[-1] == pytest.approx(F)  # nothing was removed: the drag is the driving force
    assert problem.u.x.array[0] < GAP


@pytest.mark.parametrize("c0", [C0, C0 / 4])
def test_shrinking_coefficient_converges_to_the_equilibrium(c0):
    problem, prox, count = passes(c0)
    tol = prox.cfg.stabilisation_tol
    assert count <= prox.cfg.stabilisation_passes + 4
    assert problem.particle_drag() <= tol * F
    assert problem.u.x.array[0] == pytest.approx(GAP + F / K, rel=tol)
    assert min(prox.scales) >= prox.cfg.stabilisation_floor  # never below the floor
    assert prox.settled  # the solver's passes fall back to contact_max_passes


def test_a_drag_stopped_by_the_cap_is_not_settled():
    _, prox, _ = passes(C0, stabilisation_shrink=1.0)
    assert not prox.settled  # the anchors ran out with the driving force left as drag


def test_converged_answer_does_not_depend_on_alpha():
    u = [passes(c0)[0].u.x.array[0] for c0 in (C0, C0 / 4)]
    tol = CompressConfig().stabilisation_tol
    # the drag left is below tol F in both: u differs by at most 2 tol F / K
    assert abs(u[0] - u[1]) <= 2 * tol * F / K


def test_passes_go_past_the_soft_cap_while_the_drag_halves():
    # the stop engaged from the start (no gap) and c = 0.8 K: the drag falls by c / (c + K) =
    # 0.44 per pass, so 1e-3 needs 9 passes: beyond the 8 of stabilisation_passes, each halving
    problem, prox, count = passes(0.8 * K, gap=0.0)
    assert prox.cfg.stabilisation_passes < count <= prox.cfg.stabilisation_max_passes
    assert problem.particle_drag() <= prox.cfg.stabilisation_tol * F
    assert max(prox.scales) == min(prox.scales) == 1.0  # no slow pass: the coefficient stayed
    _, capped, count = passes(0.8 * K, gap=0.0, stabilisation_max_passes=8)
    assert count == 8 and capped.drags[-1] > capped.cfg.stabilisation_tol * F


def test_recover_restores_the_pass_start_and_raises_the_coefficient():
    cfg = CompressConfig(stabilisation_shrink=0.25, stabilisation_max_passes=16)
    problem = Mechanism(C0)
    prox = ProximalPasses(problem, cfg)
    problem.solve_pass()
    assert prox()  # re-centred at u_1
    problem.solve_pass()
    assert prox()  # the drag did not fall: re-centred with c x shrink
    start = problem.u.x.array.copy()
    assert problem.reg_scale.value == pytest.approx(cfg.stabilisation_shrink)
    problem.u.x.array[:] = 123.0  # a failed Newton solve leaves some iterate
    assert prox.recover()
    assert problem.u.x.array[0] == start[0] and problem.reg_scale.value == pytest.approx(1.0)
    assert not prox.recover()  # at the first coefficient a failure stands


def test_withdraw_undoes_a_recentring_no_pass_followed():
    problem = Mechanism(C0)
    prox = ProximalPasses(problem, CompressConfig())
    problem.solve_pass()
    u1 = problem.u.x.array[0]
    drag = problem.particle_drag()
    prox()
    prox.withdraw()
    assert problem.anchor.x.array[0] == 0.0 and prox.anchors == 1
    assert problem.particle_drag() == pytest.approx(drag) and problem.u.x.array[0] == u1
