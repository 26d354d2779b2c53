"""One compression run: problem, Newton solver, adaptive load stepping, outputs, checkpoints."""

from __future__ import annotations

import time

from mpi4py import MPI

from ..config import to_mapping
from . import checkpoint
from .outputs import RunOutputs, step_record
from .problem import CompressionProblem
from .solver import NewtonSolver
from .stepping import StepState, StepTooSmall, advance


def run_compression(mesh, cell_tags, facet_tags, box, cfg, outdir, **kw) -> dict:
    """Compress the bodies of ``mesh`` between the rigid container and plate; write ``outdir``.

    Keyword arguments: ``resume`` (continue from the checkpoint in ``outdir``),
    ``shell_offset`` (cell tags above it are shells), ``contributions`` (extra residual and
    Jacobian terms, :class:`~fem_app.compress.solver.Contribution`), ``max_steps`` (stop
    after that many converged steps in this call; the run can be resumed), ``progress``.
    Returns the summary dictionary (also written to summary.json). Raises
    :class:`~fem_app.compress.stepping.StepTooSmall` after writing the outputs when the
    load step falls below ``min_step``.
    """
    return _run(mesh, cell_tags, facet_tags, box, cfg, outdir, **kw)


def _run(
    mesh,
    cell_tags,
    facet_tags,
    box,
    cfg,
    outdir,
    *,
    resume: bool = False,
    shell_offset=None,
    contributions=(),
    max_steps: int | None = None,
    progress: bool = True,
) -> dict:
    wall0 = time.perf_counter()
    problem = CompressionProblem(mesh, cell_tags, facet_tags, box, cfg, shell_offset=shell_offset)
    if resume:
        state, rows = checkpoint.load(outdir, problem)  # before any output is touched
    solver = NewtonSolver(problem, contributions)
    out = RunOutputs(outdir, problem, resume=resume, progress=progress)
    if resume:
        out.rows = rows
        out.write_history()
        out.say(f"resumed at step {state.step}, load {state.t:.6g}")
    else:
        state = StepState(step=0, t=0.0, dt=min(1.0 / cfg.steps, max(cfg.max_step, 1.0 / cfg.steps)))
        problem.set_load(0.0, 0.0)
        out.say(
            f"compress: {problem.comm.size} rank(s), {problem.V.dofmap.index_map.size_global * 3} dofs, "
            f"{len(problem.particle_ids)} particle(s), plate travel {problem.travel:.6g}, {cfg.material}, "
            f"E {cfg.youngs_modulus:g}, nu {cfg.poisson_ratio:g}, friction {cfg.friction:g}"
        )
        out.add_step(step_record(problem, 0, 0.0, 0, 0.0), fields=True)
        checkpoint.save(outdir, problem, state, out.rows)
    status, message = "running", ""
    taken = 0
    t_loop = time.perf_counter()
    t_at_start = state.t
    try:
        while state.t < 1.0 - 1e-12:
            if max_steps is not None and taken >= max_steps:
                status, message = "paused", f"stopped after {taken} steps as requested; continue with --resume"
                break
            res = advance(problem, solver, state, log=out.say)
            state = res.state
            taken += 1
            rate = (time.perf_counter() - t_loop) / max(state.t - t_at_start, 1e-12)
            row = step_record(
                problem,
                state.step,
                state.t,
                res.iterations,
                res.step_size,
                res.forces,
                out.rows[-1]["regularisation_work"] + res.regularisation_work,
                res.regularisation_force,
            )
            out.log(f"step {state.step} Newton residuals {' '.join(f'{r:.3e}' for r in res.residuals)}")
            out.add_step(row, fields=state.step % cfg.fields_every == 0 or state.t >= 1.0, eta=rate * (1.0 - state.t))
            if state.step % cfg.checkpoint_every == 0 or state.t >= 1.0:
                checkpoint.save(outdir, problem, state, out.rows)
        else:
            status, message = "completed", "reached the final plate position"
    except StepTooSmall as e:
        status, message = "stopped", str(e)
        raise
    finally:
        summary = {
            "status": status,
            "message": message,
            "config": to_mapping(cfg),
            "box": [float(c) for c in problem.box],
            "plate_travel": problem.travel,
            "plate_motion": problem.plate_motion.tolist(),
            "ranks": problem.comm.size,
            "cells": problem.mesh.topology.index_map(3).size_global,
            "dofs": problem.V.dofmap.index_map.size_global * 3,
            "particles": len(problem.particle_ids),
            "steps": state.step,
            "load": state.t,
            "last": out.rows[-1] if out.rows else None,
            "wall_time_s": problem.comm.allreduce(time.perf_counter() - wall0, op=MPI.MAX),
        }
        out.write_summary(summary)
        out.say(f"{status}: {message}")
        solver.destroy()
    return summary


__all__ = ["run_compression", "StepTooSmall"]
