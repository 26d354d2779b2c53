"""The contact-pass logic of NewtonSolver.solve (search / solve / search ...) on scripted
Newton solves: which tolerance each pass gets, when a pass is finished or solved uncapped.

The solves are stand-ins (``_snes_solve`` returns scripted residual histories and records the
tolerances it was called with), so the tests pin the control flow exactly; the physics of the
passes is tested on packed boxes (test_packed_box.py)."""

from types import SimpleNamespace

import numpy as np
import pytest
from petsc4py import PETSc

from fem_app.compress.solver import PASS_INNER_FACTOR, NewtonSolver
from fem_app.compress.stepping import ProximalPasses

R = PETSc.SNES.ConvergedReason


class _Snes:
    def __init__(self, max_it=50):
        self.tol = [1e-8, 1e-12, 0.0, max_it]

    def getTolerances(self):
        return tuple(self.tol)

    def setTolerances(self, max_it=None):
        self.tol[3] = max_it


class _Refiner:
    """A contribution whose search asks for ``again`` passes, then reports nothing moved."""

    def __init__(self, again):
        self.again = list(again)

    def research(self, problem):
        return (self.again.pop(0) if self.again else False), False


def _solver(script, again, pass_rtol=1e-2, cap=1, max_passes=12, first_factor=PASS_INNER_FACTOR, first_cap=0):
    """A NewtonSolver without PETSc objects: ``script`` is a list of (ok, residual history)
    handed out by successive solves; ``calls`` records (max_it, pass_atol, first_pass_rtol)."""
    s = object.__new__(NewtonSolver)
    s.problem = SimpleNamespace()
    s.cfg = SimpleNamespace(contact_max_passes=max_passes, contact_pass_rtol=pass_rtol,
                            contact_pass_iterations=cap, snes_stagnation=8,
                            contact_first_pass_factor=first_factor, contact_first_pass_iterations=first_cap)
    s.contributions = [_Refiner(again)]
    s.snes = _Snes()
    s.begin_step = lambda: None
    s._build_matrix = lambda: None
    s._pass_atol = s._first_pass_rtol = None
    s.calls = []
    script = list(script)

    def snes_solve():
        s.calls.append((s.snes.getTolerances()[3], s._pass_atol, s._first_pass_rtol))
        ok, hist = script.pop(0)
        return ok, len(hist) - 1, np.array(hist)

    s._snes_solve = snes_solve
    return s


def test_the_first_pass_is_solved_loosely_and_the_later_ones_capped():
    # the third pass starts below contact_pass_rtol x R0 = 1e-2: the last one
    s = _solver([(True, [1.0, 1e-2, 1e-4]), (True, [5e-2, 2e-2]), (True, [5e-3, 1e-3])], again=[True, True])
    ok, its, _ = s.solve()
    assert ok and its == 4 and s.passes == 3
    # first pass: no absolute pass tolerance yet, its relative one armed (set from its R0)
    assert s.calls[0] == (50, None, PASS_INNER_FACTOR * 1e-2)
    # later passes: capped at one iteration, pass tolerance from the first residual
    assert s.calls[1][:2] == (1, pytest.approx(PASS_INNER_FACTOR * 1e-2 * 1.0))
    assert s._pass_atol is None and s._first_pass_rtol is None and s.snes.getTolerances()[3] == 50


def test_a_first_pass_after_which_nothing_moved_is_finished_to_the_snes_tolerance():
    s = _solver([(True, [1.0, 1e-2, 1e-4]), (True, [1e-4, 1e-8, 1e-12])], again=[False])
    ok, its, _ = s.solve()
    assert ok and s.passes == 2 and its == 4
    assert s.calls[1] == (50, None, None)  # uncapped, no pass tolerance: SNES's own


def test_a_capped_pass_that_raised_the_residual_is_solved_on_uncapped():
    s = _solver([(True, [1.0, 1e-3]), (False, [2e-2, 3e-2]), (True, [3e-2, 1e-3, 1e-5]), (True, [5e-3, 1e-3])],
                again=[True, True])
    ok, its, _ = s.solve()
    assert ok, "the step must not fail because one capped iteration raised the residual"
    assert [c[0] for c in s.calls] == [50, 1, 50, 1]
    assert s.pass_histories[1].tolist() == [2e-2, 3e-2, 1e-3, 1e-5] and its == 1 + 3 + 1


def test_a_capped_pass_that_fails_uncapped_fails_the_step():
    s = _solver([(True, [1.0, 1e-3]), (False, [2e-2, 3e-2]), (False, [3e-2, 4e-2, 5e-2])], again=[True])
    ok, _, _ = s.solve()
    assert not ok and s.passes == 2


def test_converged_uses_the_first_residual_for_the_loose_first_pass():
    s = _solver([], again=[])
    s._first_pass_rtol = 1e-3
    snes = _Snes()
    assert s._converged(snes, 0, (0, 0, 2.0)) == R.ITERATING
    assert s._pass_atol == pytest.approx(2e-3)
    assert s._converged(snes, 1, (0, 0, 3e-3)) == R.ITERATING
    assert s._converged(snes, 2, (0, 0, 1.9e-3)) == R.CONVERGED_FNORM_ABS


class _Recentre:
    """A stand-in for ProximalPasses: ``asks`` answers of successive calls, ``recovers`` of
    successive recover() calls; records what was called."""

    def __init__(self, asks, recovers=(), max_anchors=16, settles=()):
        self.asks, self.recovers, self.settles = list(asks), list(recovers), list(settles)
        self.max_anchors = max_anchors
        self.settled = False  # ``settles``: the drag within tolerance after successive calls
        self.log = []

    def __call__(self):
        self.log.append("call")
        self.settled = self.settles.pop(0) if self.settles else False
        return self.asks.pop(0) if self.asks else False

    def recover(self):
        self.log.append("recover")
        return self.recovers.pop(0) if self.recovers else False

    def withdraw(self):
        self.log.append("withdraw")

    pass_limit = ProximalPasses.pass_limit  # the solver's pass limit is the real rule


def test_a_failed_pass_that_recovers_is_solved_again():
    s = _solver([(True, [1.0, 1e-3]), (False, [2e-2, 3e-2]), (False, [3e-2, 4e-2]),
                 (True, [2e-2, 5e-3]), (True, [5e-3, 1e-3])], again=[False, False])
    rec = _Recentre(asks=[True, True], recovers=[True])
    ok, its, _ = s.solve(rec)
    assert ok, "a pass that failed at a reduced drag coefficient must not fail the step"
    # pass 2 (capped, raised the residual, then failed uncapped) recovers and is solved again
    assert rec.log[:3] == ["call", "recover", "call"]
    assert [c[0] for c in s.calls] == [50, 1, 50, 1, 1]


def test_a_failed_pass_that_does_not_recover_fails_the_step():
    s = _solver([(True, [1.0, 1e-3]), (False, [2e-2, 3e-2]), (False, [3e-2, 4e-2])], again=[])
    rec = _Recentre(asks=[True], recovers=[False])
    ok, _, _ = s.solve(rec)
    assert not ok and rec.log == ["call", "recover"]


def test_a_recentring_no_pass_follows_is_withdrawn():
    # the stabilisation does not ask, the search finds nothing moved: the passes end there
    s = _solver([(True, [1.0, 1e-3]), (True, [5e-2, 1e-3])], again=[True, False])
    rec = _Recentre(asks=[False, False])
    ok, _, _ = s.solve(rec)
    assert ok and s.passes == 2 and rec.log == ["call", "call", "withdraw"]


def test_the_last_pass_allowed_is_finished_without_the_cap():
    # max(contact_max_passes, the stabilisation's anchors) = 3 passes; the third, capped at
    # one iteration, ends above the pass tolerance (1e-3 x R0): finished uncapped
    s = _solver([(True, [1.0, 1e-3]), (True, [5e-2, 2e-2]), (True, [2e-2, 1e-2]), (True, [1e-2, 1e-3, 1e-4])],
                again=[True, True, True], max_passes=3)
    rec = _Recentre(asks=[True, True], max_anchors=3)
    ok, its, _ = s.solve(rec)
    assert ok and s.passes == 3 and its == 1 + 1 + 1 + 2
    assert [c[0] for c in s.calls] == [50, 1, 1, 50]
    assert s.pass_histories[-1].tolist() == [2e-2, 1e-2, 1e-3, 1e-4]


def _many_passes(n):
    return [(True, [1.0, 1e-3])] + [(True, [5e-2, 4e-2])] * (n - 1)


def test_contact_passes_may_use_the_anchors_budget_while_the_drag_is_above_tolerance():
    # the search keeps finding moved projections, the drag never settles: max(3, 6) passes
    s = _solver(_many_passes(8) + [(True, [4e-2, 1e-6])], again=[True] * 8, max_passes=3)
    rec = _Recentre(asks=[False] * 8, max_anchors=6)
    ok, _, _ = s.solve(rec)
    assert ok and s.passes == 6


def test_contact_passes_stop_at_contact_max_passes_once_the_drag_is_settled():
    # the same passes, but the drag is within its tolerance after the second pass: the
    # anchors' budget no longer applies, the passes end at contact_max_passes = 3
    s = _solver(_many_passes(8) + [(True, [4e-2, 1e-6])], again=[True] * 8, max_passes=3)
    rec = _Recentre(asks=[True, False], max_anchors=6, settles=[False, True, True, True])
    ok, _, _ = s.solve(rec)
    assert ok and s.passes == 3


def test_a_drag_that_rises_again_gives_the_passes_the_anchors_budget_back():
    s = _solver(_many_passes(8) + [(True, [4e-2, 1e-6])], again=[True] * 8, max_passes=3)
    rec = _Recentre(asks=[False] * 8, max_anchors=5, settles=[True, False, False, False, False])
    ok, _, _ = s.solve(rec)
    assert ok and s.passes == 5


def test_the_first_pass_tolerance_follows_contact_first_pass_factor():
    # factor 1: the first pass is solved to contact_pass_rtol x R0 itself; the later passes
    # keep PASS_INNER_FACTOR x contact_pass_rtol x R0
    s = _solver([(True, [1.0, 5e-3]), (True, [4e-2, 2e-2]), (True, [6e-3, 1e-3])], again=[True, True],
                first_factor=1.0)
    ok, its, _ = s.solve()
    assert ok and s.passes == 3 and its == 3
    assert s.calls[0] == (50, None, 1e-2)
    assert s.calls[1][:2] == (1, pytest.approx(PASS_INNER_FACTOR * 1e-2))


def test_a_first_pass_cap_searches_after_every_iteration():
    # contact_first_pass_iterations = 1: the first pass too stops after one Newton iteration
    # that lowered the residual and the projections are searched again (passes merged with
    # Newton); the passes end once one starts below contact_pass_rtol x R0
    s = _solver([(False, [1.0, 0.3]), (False, [0.3, 0.05]), (True, [8e-3, 1e-3])], again=[True, True],
                first_cap=1)
    ok, its, _ = s.solve()
    assert ok and s.passes == 3 and its == 3
    assert [c[0] for c in s.calls] == [1, 1, 1]
    assert s.snes.getTolerances()[3] == 50  # restored after the solve


def test_a_capped_first_pass_that_raised_the_residual_is_solved_on_uncapped():
    s = _solver([(False, [1.0, 2.0]), (True, [2.0, 0.1, 1e-3]), (True, [5e-3, 1e-3])], again=[True],
                first_cap=1)
    ok, its, _ = s.solve()
    assert ok and [c[0] for c in s.calls] == [1, 50, 1]
    assert s.pass_histories[0].tolist() == [1.0, 2.0, 0.1, 1e-3] and its == 1 + 2 + 1


def test_a_capped_first_pass_after_which_nothing_moved_is_finished_uncapped():
    s = _solver([(False, [1.0, 0.1]), (True, [0.1, 1e-5, 1e-9])], again=[False], first_cap=1)
    ok, its, _ = s.solve()
    assert ok and s.passes == 2 and its == 3
    assert s.calls[1] == (50, None, None)
