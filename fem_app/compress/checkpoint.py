"""Checkpoint and resume: the last converged step's displacement, stepping state and history.

``checkpoint.npz`` (written atomically by rank 0) holds the reference coordinates of
every displacement dof block with its displacement and last step increment (gathered
from all ranks), the stepping state (step, t, dt, last step, regularisation boost) and the history rows as
JSON. On resume every rank matches its own dofs
(owned and ghost) to the stored coordinates with a k-d tree, so the number of MPI ranks
may differ from the interrupted run. The mesh must be the same: every dof has to find a
stored dof at distance zero (to 1e-12 of the box size), else resuming is refused.

The checkpoint also holds the configuration of the run (``config``, JSON): a resume
whose configuration differs in anything but :data:`RESUME_MAY_CHANGE` (how the same end
state is reached or recorded: step control, solver choice, output cadence) is refused,
naming the key, so one history never mixes two physical set-ups.

:func:`prepare_results_dir` applies the rules of a results directory before any work:
a new run needs an absent or empty directory, or ``overwrite`` (which removes the
files a run writes, :data:`RUN_FILES`); ``resume`` needs a checkpoint there.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputFileError
from ..fileio import atomic_path, signals_deferred
from ..formats.summary import read_summary, status as summary_status
from .stepping import StepState

NAME = "checkpoint.npz"

# [compress] keys a resumed run may change: step control, solver choice and output cadence.
RESUME_MAY_CHANGE = frozenset({
    "steps", "min_step", "max_step", "grow_factor", "easy_iterations", "snes_max_it", "snes_stagnation",
    "contact_max_passes", "contact_pass_iterations", "contact_search_skin", "linear_solver", "factor_reuse", "line_search",
    "petsc_options", "fields_every", "checkpoint_every",
})
# The files a compression writes into its results directory (removed by --overwrite).
RUN_FILES = ("history.csv", "fields.xdmf", "fields.h5", "summary.json", "compress.log", NAME)


def save(outdir, problem, state: StepState, rows: list[dict], cfg) -> None:
    """Write the checkpoint of the converged state of ``problem`` with ``state``, the history
    ``rows`` and the run's configuration ``cfg``."""
    from ..config import to_mapping

    V = problem.V
    nl = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:nl]
    vals = np.hstack([problem.u.x.array.reshape(-1, 3)[:nl], problem.du_last.x.array.reshape(-1, 3)[:nl]])
    xs = problem.comm.gather(x, root=0)
    vs = problem.comm.gather(vals, root=0)
    if problem.comm.rank == 0:
        with signals_deferred(), atomic_path(Path(outdir) / NAME) as tmp:
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    coords=np.concatenate(xs),
                    values=np.concatenate(vs),
                    state=np.array([state.step, state.t, state.dt, state.last_step, state.boost]),
                    history=np.array(json.dumps(rows)),
                    config=np.array(json.dumps(to_mapping(cfg))),
                )
    problem.comm.barrier()


def load(outdir, problem, cfg) -> tuple[StepState, list[dict]]:
    """Restore the checkpointed state into ``problem``; returns (stepping state, history rows).
    Refused when ``cfg`` differs from the stored configuration (:func:`check_resume_config`)."""
    path = Path(outdir) / NAME
    if not path.exists():
        raise InputFileError(f"cannot resume: no {NAME} in '{outdir}'; run without --resume")
    check_resume_config(outdir, cfg)  # every caller, not only the command line
    if problem.comm.rank == 0:  # temporary files of a run killed while checkpointing
        for stale in Path(outdir).glob(".checkpoint.*.tmp.npz"):
            stale.unlink(missing_ok=True)
    with np.load(path) as data:
        coords, values, st, hist = data["coords"], data["values"], data["state"], str(data["history"])
    x = problem.V.tabulate_dof_coordinates()
    dist, idx = cKDTree(coords).query(x)
    tol = 1e-12 * float(np.max(problem.box))
    bad = problem.comm.allreduce(int(np.sum(dist > tol)))
    if bad:
        raise InputFileError(f"cannot resume: the checkpoint in '{outdir}' belongs to a different mesh; start a new run")
    problem.restore(values[idx, :3].ravel(), values[idx, 3:].ravel())
    state = StepState(step=int(st[0]), t=float(st[1]), dt=float(st[2]), last_step=float(st[3]), boost=float(st[4]))
    problem.set_regularisation_scale(state.boost)
    problem.set_load(state.t, state.t)
    return state, json.loads(hist)


def stored_config(outdir) -> dict | None:
    """The configuration saved with the checkpoint in ``outdir`` (None for a checkpoint without one)."""
    path = Path(outdir) / NAME
    try:
        with np.load(path) as data:
            if "config" in data.files:
                return json.loads(str(data["config"]))
    except (OSError, ValueError, KeyError, EOFError) as e:
        raise InputFileError(f"cannot resume: '{path}' is not a readable checkpoint ({e}); run again with "
                             "--overwrite") from None
    try:  # a checkpoint from before the config was stored in it: the config of summary.json
        config = read_summary(outdir).get("config")
    except (InputFileError, OSError):
        return None
    return config if isinstance(config, dict) else None


def config_differences(old: dict, new: dict, table: str = "compress",
                       may_change: frozenset[str] = RESUME_MAY_CHANGE) -> list[str]:
    """'table.key (old -> new)' for every key that differs and may not change on resume."""
    keys = sorted(set(old) | set(new))
    return [f"{table}.{k} ({old.get(k)!r} -> {new.get(k)!r})" for k in keys
            if k not in may_change and old.get(k) != new.get(k)]


def check_resume_config(outdir, cfg) -> None:
    """ConfigError naming the first key in which ``cfg`` differs from the checkpoint's configuration."""
    from ..config import to_mapping
    from ..errors import ConfigError

    from .config import AUTO_VALUES, is_auto

    old = stored_config(outdir)
    if old is None:
        return
    new = json.loads(json.dumps(to_mapping(cfg)))
    # "auto" keys of cfg: the checkpoint holds the values the run resolved them to from the mesh;
    # run_compression resolves them again from the same mesh and compares those (checkpoint.load)
    auto = {k for k in AUTO_VALUES if is_auto(cfg, k)}
    diff = config_differences({k: v for k, v in old.items() if k not in auto},
                              {k: v for k, v in new.items() if k not in auto})
    if diff:
        more = f" (and {len(diff) - 1} more)" if len(diff) > 1 else ""
        raise ConfigError(
            f"cannot resume the run in '{outdir}': {diff[0]}{more} differs from its checkpoint; a resumed run "
            f"may change only {', '.join(sorted(RESUME_MAY_CHANGE))}: restore the value, or start a new run "
            "with --overwrite or another -o")


def remove_output(path: Path) -> None:
    """Remove one output of a run: a file, or a stage's subdirectory (e.g. ``precompact/``) whole."""
    import shutil

    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def describe_dir(directory: Path) -> str:
    """Why a non-empty results directory is refused and what to do (for :func:`prepare_results_dir`)."""
    status = summary_status(directory)
    if status == "completed":
        return "holds a completed run; use --overwrite to replace it, or choose another -o"
    if status is not None or (directory / NAME).exists():
        return (f"holds an unfinished run{f' ({status})' if status else ''}; continue it with --resume, "
                "replace it with --overwrite, or choose another -o")
    names = sorted(p.name for p in directory.iterdir())
    return (f"is not empty ({', '.join(names[:3])}{', ...' if len(names) > 3 else ''}) and holds no fem-app run; "
            "choose another -o, or use --overwrite to write into it anyway")


def prepare_results_dir(directory, resume: bool, overwrite: bool, comm=None, files=RUN_FILES,
                        inputs=()) -> None:
    """Apply the results-directory rules (module docstring) before any work; ConfigError if refused.

    ``inputs``: input files the run must not overwrite (one of ``files`` inside the directory).
    Collective when ``comm`` is given: rank 0 decides (so every rank sees the same directory
    state) and removes files for ``overwrite``; every rank raises the same error.
    """
    from ..errors import ConfigError, FemAppError

    error = None
    if comm is None or comm.rank == 0:
        try:
            _prepare(Path(directory), resume, overwrite, files, inputs)
        except FemAppError as e:
            error = str(e)
    if comm is not None:
        error = comm.bcast(error, root=0)
    if error is not None:
        raise ConfigError(error)


def _prepare(directory: Path, resume: bool, overwrite: bool, files, inputs) -> None:
    from ..errors import ConfigError
    from ..fileio import check_output_dir, remove_stale_temporaries

    check_output_dir(directory, inputs=inputs)
    for src in inputs:
        if src is not None and directory.is_dir() and Path(src).name in files and \
                Path(src).resolve().parent == directory.resolve():
            raise ConfigError(f"results directory '{directory}' holds the input '{src}', which the run would "
                              "overwrite; choose another -o")
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite exclude each other: continue the run or replace it")
    if directory.is_dir():
        for name in files:  # temporary files of a killed run
            remove_stale_temporaries(directory, Path(name).stem)
    occupied = directory.is_dir() and any(directory.iterdir())
    if resume:
        return
    if occupied and not overwrite:
        raise ConfigError(f"results directory '{directory}' {describe_dir(directory)}")
    if occupied:
        for name in files:
            remove_output(directory / name)
        for p in directory.glob("fields.damaged-*"):
            p.unlink(missing_ok=True)
