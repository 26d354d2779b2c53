"""NewtonSolver's convergence test (stagnation) and the stepper's viscous regularisation scale."""

import dataclasses

import pytest
from mpi4py import MPI
from petsc4py import PETSc

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.problem import CompressionProblem
from fem_app.compress.solver import NewtonSolver
from fem_app.compress.stepping import StepState, advance

R = PETSc.SNES.ConvergedReason
BOX = [1.0, 1.0, 1.0]


@pytest.fixture(scope="module")
def block():
    return simple_meshes.blocks(MPI.COMM_WORLD, [[0.25, 0.25, 0.0]], [[0.5, 0.5, 1.0]], 0.25)


class _Tolerances:
    """Stands in for the SNES in the convergence test: (rtol, atol, stol, max_it)."""

    def getTolerances(self):
        return 1e-9, 1e-12, 0.0, 25


def _reasons(solver, norms):
    snes = _Tolerances()
    return [solver._converged(snes, it, (0.0, 0.0, f)) for it, f in enumerate(norms)]


def test_stagnation_stops_a_cycling_newton(block):
    problem = CompressionProblem(*block, BOX, resolve_auto(CompressConfig(plate_travel=0.1, snes_stagnation=8), bed=False))
    solver = NewtonSolver(problem)
    try:
        cycling = [1.0, 0.1, 0.02] + [3e-3, 2e-3] * 6  # two contact states visited in turn
        reasons = _reasons(solver, cycling)
        stop = reasons.index(R.DIVERGED_LOCAL_MIN)
        assert all(r == R.ITERATING for r in reasons[:stop])
        assert stop == 11  # window 8 + 4 iterations, well before snes_max_it = 25
        # linear but steady progress (x0.8 per iteration) is not stagnation
        steady = [0.8**k for k in range(24)]
        assert R.DIVERGED_LOCAL_MIN not in _reasons(solver, steady)
        # the PETSc tests still apply: relative, absolute, max_it, NaN
        assert _reasons(solver, [1.0, 1e-10])[-1] == R.CONVERGED_FNORM_RELATIVE
        assert _reasons(solver, [1e-13])[-1] == R.CONVERGED_FNORM_ABS
        assert _reasons(solver, steady + [0.8**24, 0.8**25])[-1] == R.DIVERGED_MAX_IT
        assert _reasons(solver, [1.0, float("nan")])[-1] == R.DIVERGED_FNORM_NAN
        with NewtonSolver(problem, cfg=dataclasses.replace(problem.cfg, snes_stagnation=0)) as off:  # disabled
            assert R.DIVERGED_LOCAL_MIN not in _reasons(off, cycling)
    finally:
        solver.destroy()
        problem.destroy()


def test_regularisation_scales_with_the_inverse_step(block):
    """c is a viscosity in load time: reg_scale = boost / (steps dt); a nominal step has 1."""
    cfg = resolve_auto(CompressConfig(plate_travel=0.05, steps=4, max_step=0.25), bed=False)
    problem = CompressionProblem(*block, BOX, cfg)
    solver = NewtonSolver(problem)
    try:
        res = advance(problem, solver, StepState(dt=0.25), log=lambda m: None)
        assert res.cuts == 0 and problem.reg_scale.value == pytest.approx(1.0)
        advance(problem, solver, StepState(step=1, t=res.state.t, dt=0.0625, last_step=0.25), log=lambda m: None)
        assert problem.reg_scale.value == pytest.approx(4.0)
    finally:
        solver.destroy()
        problem.destroy()


def test_line_search_reaches_petsc_and_is_checked():
    """``line_search`` sets SNES's line search (auto: l2 for single bodies, bt for beds); other
    values are refused by name."""
    from fem_app.compress.solver import default_petsc_options
    from fem_app.config import from_mapping
    from fem_app.errors import ConfigError

    assert default_petsc_options(resolve_auto(CompressConfig(), bed=False))["snes_linesearch_type"] == "l2"
    assert default_petsc_options(resolve_auto(CompressConfig(), bed=True))["snes_linesearch_type"] == "bt"
    cfg = from_mapping(CompressConfig, {"line_search": "bt"}, "compress")
    assert default_petsc_options(resolve_auto(cfg, bed=False))["snes_linesearch_type"] == "bt"
    with pytest.raises(ConfigError, match=r"'compress.line_search': expected one of 'auto', 'l2', 'bt', 'basic', 'cp'"):
        from_mapping(CompressConfig, {"line_search": "nleqerr"}, "compress")
