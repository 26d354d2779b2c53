"""One compression run: set-up (problem, contact, solver, outputs), the load-step loop, the summary.

:func:`run_compression` wires the pieces explicitly, as in the DOLFINx demos: the frozen
:class:`~fem_app.compress.config.CompressConfig` of the run goes to every part that reads
it, the problem and the solver own their PETSc objects (context managers), and each step's
history row is built from the measured state (:func:`~fem_app.compress.outputs.step_record`).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from dolfinx import fem
from mpi4py import MPI

from ..config import to_mapping
from ..mesh.tags import particle_of_tag
from . import checkpoint
from .config import CompressConfig, resolve_auto
from .outputs import RunOutputs, step_record, update_output_fields
from .problem import CompressionProblem
from .solver import NewtonSolver
from .solver_options import unused_options, user_options
from .stepping import StepState, StepTooSmall, advance
from .volume import TrueVolume

if TYPE_CHECKING:
    from .contact.particle_contact import ParticleContact


def run_compression(
    mesh,
    cell_tags,
    facet_tags,
    box,
    cfg: CompressConfig,
    outdir,
    *,
    resume: bool = False,
    shell_offset=None,
    contributions=(),
    max_steps: int | None = None,
    progress: bool = True,
    true_volumes=None,
) -> dict:
    """Compress the bodies of ``mesh`` between the rigid container and plate; write ``outdir``.

    Keyword arguments: ``resume`` (continue from the checkpoint in ``outdir``),
    ``shell_offset`` (cell tags above it are shells), ``contributions`` (extra residual and
    Jacobian terms, :class:`~fem_app.compress.solver.Contribution`), ``max_steps`` (stop
    after that many converged steps in this call; the run can be resumed), ``progress``,
    ``true_volumes`` (particle id -> true volume, :attr:`fem_app.mesh.io.LoadedMesh.true_volumes`:
    ``volume_fraction`` and ``final_volume_fraction`` then refer to it, eq. T1 of
    :mod:`fem_app.compress.volume`; without it to the mesh volume).
    Returns the summary dictionary (also written to summary.json). Raises
    :class:`~fem_app.compress.stepping.StepTooSmall` after writing the outputs when the
    load step falls below ``min_step``.

    Particle-particle contact (:mod:`fem_app.compress.contact`) is added when
    ``cfg.particle_contact`` is true, or when it is unset, the mesh holds more than one
    particle and no ``contributions`` are given; its friction is ``cfg.pair_friction``.
    The "auto" keys of ``cfg`` (:data:`~fem_app.compress.config.AUTO_VALUES`, e.g.
    ``linear_solver = "auto"``: ``particles`` with particle contact, else ``gamg``) take the bed
    values with particle contact, else the single-body ones (:func:`~fem_app.compress.config.resolve_auto`);
    the problem, the solver, the summary and the checkpoint see that resolved configuration.

    The wiring: the problem (forms, functions) and the solver (SNES, matrix) each own their
    PETSc objects and are destroyed on leaving their ``with`` blocks; the run's
    configuration, the contact and the output fields are passed to whoever needs them.
    """
    wall0 = time.perf_counter()
    particle_volume = None if true_volumes is None else float(sum(true_volumes.values()))
    with_contact = uses_particle_contact(mesh, cell_tags, shell_offset, cfg, has_contributions=bool(contributions))
    run_cfg = resolve_auto(cfg, bed=with_contact)
    with CompressionProblem(mesh, cell_tags, facet_tags, box, run_cfg, shell_offset=shell_offset,
                            particle_volume=particle_volume) as problem:
        volumes = TrueVolume(problem, true_volumes)
        resumed = checkpoint.load(outdir, problem, run_cfg) if resume else None  # before any output is touched
        contact = build_particle_contact(problem, run_cfg) if with_contact else None
        contributions = tuple(contributions) + (() if contact is None else (contact,))
        with NewtonSolver(problem, contributions, cfg=run_cfg) as solver:
            particle_pressure = (None if contact is None
                                 else fem.Function(problem.S1, name="particle_contact_pressure"))
            out = RunOutputs(outdir, problem, resume=resume, progress=progress,
                             resume_load=None if resumed is None else resumed[0].t,
                             particle_pressure=particle_pressure)
            run = _Run(problem, solver, run_cfg, Path(outdir), out, volumes, contact, particle_pressure)
            state = _start(run, resumed)
            return _load_steps(run, state, max_steps, wall0)


@dataclasses.dataclass(frozen=True)
class _Run:
    """The parts of one run, as wired by :func:`run_compression`."""

    problem: CompressionProblem
    solver: NewtonSolver
    cfg: CompressConfig  # "auto" keys resolved (resolve_auto)
    outdir: Path
    out: RunOutputs
    volumes: TrueVolume
    contact: ParticleContact | None  # also one of the solver's contributions
    particle_pressure: fem.Function | None  # output field of the particle contact pressure

    def record(self, step: int, t: float, **step_values) -> dict:
        """The history row of the current converged state, after bringing the output fields to it."""
        fields = update_output_fields(self.problem, self.contact, self.particle_pressure)
        return step_record(self.problem, self.cfg, fields, step, t, contact=self.contact, volumes=self.volumes,
                           **step_values)

    def checkpoint(self, state: StepState) -> None:
        checkpoint.save(self.outdir, self.problem, state, self.out.rows, self.cfg)


def uses_particle_contact(mesh, cell_tags, shell_offset, cfg: CompressConfig, has_contributions: bool) -> bool:
    """Whether the run has particle contact: ``cfg.particle_contact``, or when it is unset, the
    mesh holds more than one particle (cell tags, shells mapped to their cores; all ranks) and
    no extra ``contributions`` are given. Known before the problem is built, so that the
    "auto" keys (the regularisation among them) are resolved for it."""
    if cfg.particle_contact is not None:
        return cfg.particle_contact
    if has_contributions:
        return False
    local = np.unique(particle_of_tag(cell_tags.values, shell_offset))
    ids = np.unique(np.concatenate(mesh.comm.allgather(local[local >= 0])))
    return len(ids) > 1


def build_particle_contact(problem, cfg: CompressConfig, friction: float | None = None) -> ParticleContact:
    """ParticleContact of ``problem`` with the contact settings of ``cfg``: friction
    ``cfg.pair_friction`` (or ``friction``), the material law, Nitsche gamma0 (``particle_gamma0``,
    else ``nitsche_gamma0``) and theta, quadrature degree, search margin, tolerance and skin."""
    from .contact.particle_contact import ParticleContact

    gamma0 = cfg.nitsche_gamma0 if cfg.particle_gamma0 is None else cfg.particle_gamma0
    return ParticleContact.from_problem(
        problem, friction=cfg.pair_friction if friction is None else friction, law=cfg.material,
        gamma0=float(gamma0), theta=cfg.nitsche_theta, quadrature_degree=cfg.contact_quadrature_degree,
        margin=cfg.contact_margin, search_tol=cfg.contact_search_tol, search_skin=cfg.contact_search_skin)


def _start(run: _Run, resumed) -> StepState:
    """The stepping state the load steps start from: the checkpoint's, or load 0 (row 0 written)."""
    problem, cfg, out = run.problem, run.cfg, run.out
    if problem.comm.rank == 0:  # a summary of an earlier call would describe a state this run leaves behind
        (run.outdir / "summary.json").unlink(missing_ok=True)
    if resumed is not None:
        state, rows = resumed
        out.restore_history(rows)
        out.say(f"resumed at step {state.step}, load {state.t:.6g}")
        return state
    state = StepState(step=0, t=0.0, dt=min(1.0 / cfg.steps, max(cfg.max_step, 1.0 / cfg.steps)))
    problem.set_load(0.0, 0.0)
    if run.contact is not None:
        run.contact.search(problem.u, problem.u_prev)
    out.say(
        f"compress: {problem.comm.size} rank(s), {problem.V.dofmap.index_map.size_global * 3} dofs, "
        f"{len(problem.particle_ids)} particle(s), plate travel {problem.travel:.6g}, {cfg.material}, "
        f"E {cfg.youngs_modulus:g}, nu {cfg.poisson_ratio:g}, friction {cfg.friction:g}; "
        f"regularisation {cfg.regularisation:g}, max_step {cfg.max_step:g}, line search {cfg.line_search}, "
        f"linear solver {cfg.linear_solver} ({'bed' if run.contact is not None else 'single-body'} values of unset keys)"
    )
    out.add_step(run.record(0, 0.0, iterations=0, step_size=0.0), fields=True)
    run.checkpoint(state)
    return state


def _load_steps(run: _Run, state: StepState, max_steps: int | None, wall0: float) -> dict:
    """Converged load steps from ``state`` to t = 1 (or ``max_steps`` of them); every step
    writes its history row, fields and checkpoint at the configured cadence. The summary is
    written however the loop ends (a failure re-raises after it); returns it."""
    problem, solver, cfg, out = run.problem, run.solver, run.cfg, run.out
    status, message = "running", ""
    collective = True  # False once this rank failed alone: the other ranks may sit in another collective
    taken = 0
    t_loop = time.perf_counter()
    t_at_start = state.t
    try:
        while state.t < 1.0 - 1e-12:
            if max_steps is not None and taken >= max_steps:
                status, message = "paused", f"stopped after {taken} steps as requested; continue with --resume"
                if state.step % cfg.checkpoint_every:
                    run.checkpoint(state)
                break
            res = advance(problem, solver, state, log=out.say)
            state = res.state
            taken += 1
            rate = (time.perf_counter() - t_loop) / max(state.t - t_at_start, 1e-12)
            row = run.record(
                state.step,
                state.t,
                iterations=res.iterations,
                step_size=res.step_size,
                forces=res.forces,
                stab_work=out.rows[-1]["stabilisation_work"] + res.stabilisation_work,
                stab_force=res.stabilisation_force,
                passes=solver.passes,
                stab_passes=res.stabilisation_passes,
            )
            out.log(f"step {state.step} Newton residuals "
                    + " | ".join(" ".join(f"{r:.3e}" for r in h) for h in solver.pass_histories))
            out.add_step(row, fields=state.step % cfg.fields_every == 0 or state.t >= 1.0, eta=rate * (1.0 - state.t))
            if state.step % cfg.checkpoint_every == 0 or state.t >= 1.0:
                run.checkpoint(state)
        else:
            status, message = "completed", "reached the final plate position"
    except StepTooSmall as e:
        status, message = "stopped", str(e)
        raise
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM through the CLI guard
        status, message, collective = "interrupted", "interrupted by a signal; continue with --resume", False
        raise
    except Exception as e:
        status, message, collective = "failed", f"{type(e).__name__}: {e}", False
        raise
    finally:
        summary = _summary(run, state, status, message, collective, wall_time=time.perf_counter() - wall0)
        unused = unused_options(solver.prefix, user_options(cfg))
        if unused:
            unused = [name for name in unused if name not in solver.options_read_elsewhere]
        if unused:
            summary["petsc_options_unused"] = unused
            out.say(f"warning: compress.petsc_options never read by PETSc (misspelt, unknown or not used by "
                    f"this solver): {', '.join(unused)}")
        out.write_summary(summary)
        out.say(f"{status}: {message}")
    return summary


def _summary(run: _Run, state: StepState, status: str, message: str, collective: bool, wall_time: float) -> dict:
    """summary.json: status, configuration, problem size, the last history row, timings."""
    problem, out = run.problem, run.out
    comm = problem.comm
    last = out.rows[-1] if out.rows else None
    return {
        "status": status,
        "message": message,
        "config": to_mapping(run.cfg),
        "box": [float(c) for c in problem.box],
        "plate_travel": problem.travel,
        "plate_motion": problem.plate_motion.tolist(),
        "ranks": comm.size,
        "cells": problem.mesh.topology.index_map(3).size_global,
        "dofs": problem.V.dofmap.index_map.size_global * 3,
        "particles": len(problem.particle_ids),
        "volume_fraction_measure": run.volumes.measure,
        "initial_particle_volume": run.volumes.initial,
        "steps": state.step,
        "load": state.t,
        "last": last,
        # cumulative stabilisation work (eq. S5) / strain energy at the end
        "stabilisation_to_strain_energy": None if last is None else last["stabilisation_ratio"],
        "wall_time_s": _max(comm, wall_time, collective),
        "particle_contact": run.contact is not None,
        "timings_s": _timings(comm, run.solver, run.contact, out, collective),
        "lu_factorisations": run.solver.factorisations,  # with factor_reuse (else null)
        # particle contact searches of the solver, and how many of them rebuilt the candidate lists
        "contact_searches": None if run.contact is None else run.contact.searches,
        "contact_list_builds": None if run.contact is None else run.contact.list_builds,
    }


def _max(comm, value: float, collective: bool) -> float:
    """Max over ranks, or this rank's value when a collective call could hang (a failure on this rank)."""
    return comm.allreduce(value, op=MPI.MAX) if collective else value


def _timings(comm, solver, contact, out, collective: bool = True) -> dict:
    """Wall-time split (max over ranks, or this rank's after a failure): contact search (of the
    particle ``contact``'s solver searches, None without), contact assembly, bulk assembly,
    linear solve (SNES time minus its residual/Jacobian evaluations), matrix setup, output."""
    t = dict(solver.timings)
    search = 0.0 if contact is None else contact.search_time
    linear = t["snes"] - t["contribution_assembly"] - t["bulk_assembly"]
    local = {
        "contact_search": search,
        "contact_assembly": t["contribution_assembly"],
        "bulk_assembly": t["bulk_assembly"],
        "linear_solve": max(linear, 0.0),
        "matrix_setup": t["matrix_setup"],
        "output": out.output_time,
    }
    return {k: _max(comm, v, collective) for k, v in local.items()}


__all__ = ["run_compression", "StepTooSmall"]
