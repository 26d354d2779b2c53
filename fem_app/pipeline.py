"""The whole pipeline in one call: pack -> mesh -> compress, each stage's output kept.

``run(config, directory, resume)`` takes a configuration mapping with the tables
``[pack]`` (:class:`fem_app.pack.config.PackConfig`), ``[mesh]``
(:class:`fem_app.mesh.config.MeshConfig`), ``[compress]``
(:class:`fem_app.compress.config.CompressConfig`) and an optional ``[run]``
(:class:`RunConfig`), and writes into ``directory``:

* ``config.json``: the configuration actually used (every key, defaults filled in);
* ``packing.csv`` (+ ``packing.vtu``): the pack stage (generated on rank 0, broadcast);
* ``precompact/`` (only with a ``[precompact]`` table): the DEM compaction of the packing
  (:mod:`fem_app.precompact`); its overlap-free ``precompact/packing.csv`` is what is meshed;
* ``mesh.msh``, ``mesh.json``, ``mesh.xdmf`` (+ ``.h5``): the mesh stage (built on rank 0);
* ``history.csv``, ``fields.xdmf`` (+ ``.h5``), ``summary.json``, ``compress.log``,
  ``checkpoint.npz``: the compress stage (collective, see :mod:`fem_app.compress.runner`);
* ``plate_force.png``: plate pressure F / (Lx Ly) over E vs volume fraction (log scale)
  with the coordination number, drawn from ``history.csv``
  (:func:`fem_app.study.plots.plate_force_figure`);
* ``run.json``: which stages ran or were skipped and their wall times.

With ``resume=True`` a stage whose output is complete is skipped (packing.csv for pack,
mesh.msh + mesh.json for mesh, a ``completed`` summary.json for compress) and an
interrupted compression continues from its checkpoint. Without it every stage runs
again. A study sweep (:mod:`fem_app.study.sweep`) calls this function once per run.
Collective under MPI: every rank calls it; only rank 0 writes the small files.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Literal, Mapping

from mpi4py import MPI

from .config import from_mapping, to_mapping
from .errors import ConfigError
from .fileio import json_text, write_text_atomic
from .formats.history import read_history
from .formats.summary import read_summary, status as summary_status
from .parallel import on_root

TABLES = ("pack", "precompact", "mesh", "compress", "run")
IGNORED_TABLES = ("study", "afm")  # other commands' tables, allowed in a shared file


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """The ``[run]`` table: ``plot`` (write plate_force.png), ``progress`` (terminal output), ``stop_after``
    (``"compress"``: every stage; ``"precompact"``: pack and precompact only, no mesh or FEM, e.g. the
    DEM-only runs of a study sweep; needs a ``[precompact]`` table)."""

    plot: bool = True
    progress: bool = True
    stop_after: Literal["compress", "precompact"] = "compress"


@dataclasses.dataclass(frozen=True)
class PipelineConfig:
    pack: Any
    precompact: Any  # PrecompactConfig (frictions resolved from [compress]) or None: no DEM stage
    mesh: Any
    compress: Any
    run: RunConfig


def parse_config(config: Mapping[str, Any]) -> PipelineConfig:
    """Typed, validated stage configurations of a pipeline mapping (unknown tables rejected)."""
    from .compress.config import CompressConfig
    from .mesh.config import MeshConfig
    from .pack.config import PackConfig
    from .precompact.config import PrecompactConfig, resolve_friction

    unknown = sorted(set(config) - set(TABLES) - set(IGNORED_TABLES))
    if unknown:
        raise ConfigError(f"unknown table(s) [{'], ['.join(unknown)}] in the run configuration; "
                          f"allowed: {', '.join(f'[{t}]' for t in TABLES)}")
    for name in TABLES:
        if not isinstance(config.get(name, {}), Mapping):
            raise ConfigError(f"'{name}' must be a table ([{name}]) in the run configuration")
    comp = from_mapping(CompressConfig, config.get("compress", {}), "compress")
    pre = None
    if "precompact" in config:
        pre = resolve_friction(from_mapping(PrecompactConfig, config["precompact"], "precompact"),
                               config.get("compress", {}))
    run_cfg = from_mapping(RunConfig, config.get("run", {}), "run")
    # a run that stops after the DEM stage never moves the FEM's plate
    if run_cfg.stop_after == "compress" and comp.plate_travel is None and comp.final_volume_fraction is None:
        raise ConfigError("[compress] has no plate motion: set plate_travel or final_volume_fraction")
    if run_cfg.stop_after == "precompact" and pre is None:
        raise ConfigError("'run.stop_after' = 'precompact' needs a [precompact] table (its keys may all be defaults: "
                          "add an empty [precompact])")
    return PipelineConfig(
        pack=from_mapping(PackConfig, config.get("pack", {}), "pack"),
        precompact=pre,
        mesh=from_mapping(MeshConfig, config.get("mesh", {}), "mesh"),
        compress=comp,
        run=run_cfg,
    )


# The files a pipeline run writes into its directory besides the compression's (removed by --overwrite).
PIPELINE_FILES = ("config.json", "packing.csv", "packing.vtu", "mesh.msh", "mesh.json", "mesh.xdmf", "mesh.h5",
                  "plate_force.png", "run.json", "precompact")  # precompact/: the DEM stage's directory


def check_stages(cfg: PipelineConfig) -> None:
    """Settings of different stages that cannot work together, found before packing (ConfigError).

    The mesh stage refuses overlapping outer surfaces, so the packing must be impermeable
    (``hard_core = 1``, coatings not penetrable).

    The particle volume V follows from the [pack] table alone (sizes are drawn first, with
    the run's seed), so the plate motion of [compress] is checked against the [pack] box:
    a plate travel must leave the particles room, V / (Lx Ly (Lz - travel)) < 1, and a
    final volume fraction must exceed the initial one V / (Lx Ly Lz) and stay below 1.
    """
    import numpy as np

    from .geometry.ellipsoid import ellipsoid_volume
    from .pack.population import particle_axes

    p, c = cfg.pack, cfg.compress
    if p.hard_core < 1:
        raise ConfigError(f"invalid 'pack.hard_core' = {p.hard_core:g} in a run: permeable particles overlap, and the "
                          "mesh stage meshes separate bodies only; set hard_core = 1")
    if p.shell_thickness > 0 and p.shell_penetrable:
        raise ConfigError("invalid 'pack.shell_penetrable' = true with coated particles in a run: the coatings would "
                          "overlap, and the mesh stage meshes separate bodies only; set shell_penetrable = false")
    Lx, Ly, Lz = p.box
    volume = float(ellipsoid_volume(particle_axes(p, np.random.default_rng(p.seed)) + p.shell_thickness).sum())
    vf0 = volume / (Lx * Ly * Lz)
    if vf0 >= 1:
        raise ConfigError(f"invalid [pack]: the {p.count} particles (volume {volume:.4g}) do not fit in the "
                          f"{Lx:g} x {Ly:g} x {Lz:g} box (volume {Lx * Ly * Lz:.4g}); use fewer or smaller particles")
    if c.plate_travel is not None:
        limit = Lz - volume / (Lx * Ly)
        if c.plate_travel >= limit:
            raise ConfigError(
                f"invalid 'compress.plate_travel': {c.plate_travel:g} would press the {p.count} particles of [pack] "
                f"(volume {volume:.4g}) into less than their own volume in the {Lx:g} x {Ly:g} x {Lz:g} box; it "
                f"must be below {limit:.4g} (volume fraction 1), or set final_volume_fraction instead")
    if c.final_volume_fraction is not None and c.final_volume_fraction <= vf0:
        raise ConfigError(
            f"invalid 'compress.final_volume_fraction': {c.final_volume_fraction:g} is not above the initial volume "
            f"fraction {vf0:.4f} of the [pack] particles in their box; raise it or pack more or larger particles")


def check_resume_config(directory: Path, cfg: PipelineConfig) -> None:
    """On resume: [pack], [precompact] and [mesh] must equal the run's config.json, [compress] may change only
    the keys of :data:`fem_app.compress.checkpoint.RESUME_MAY_CHANGE` (ConfigError naming the key)."""
    from .compress.checkpoint import RESUME_MAY_CHANGE, config_differences

    path = Path(directory) / "config.json"
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return  # nothing ran yet
    new = json.loads(json_text({name: to_mapping(getattr(cfg, name)) for name in TABLES
                                if getattr(cfg, name) is not None}))
    for table, may_change in (("pack", frozenset()), ("precompact", frozenset()), ("mesh", frozenset()),
                              ("compress", RESUME_MAY_CHANGE)):
        diff = config_differences(old.get(table, {}), new.get(table, {}), table, may_change)
        if diff:
            raise ConfigError(
                f"cannot resume the run in '{directory}': {diff[0]} differs from its config.json; restore the "
                "value, or start a new run with --overwrite or another -o")


def _say(comm, progress: bool, message: str) -> None:
    if progress and comm.rank == 0:
        print(message, flush=True)


def _pack_stage(cfg, directory: Path, resume: bool, comm, say):
    """packing.csv (+ .vtu): read it back on resume, else generate on rank 0; the Packing on every rank."""
    from .pack.generate import generate_packing
    from .pack.packing import read_packing, write_packing, write_packing_vtu

    path = directory / "packing.csv"
    if resume and comm.bcast(path.is_file() if comm.rank == 0 else None, root=0):
        say(f"pack: {path.name} exists, skipped")
        return read_packing(path), True

    def make():
        packing, report = generate_packing(cfg)
        write_packing(packing, path)
        if cfg.export_vtu:
            write_packing_vtu(packing, path.with_suffix(".vtu"))
        return packing, report

    result = on_root(comm, make)
    packing, report = comm.bcast(result, root=0)
    say(f"pack: {report.count} {cfg.shape}s in {' x '.join(f'{v:g}' for v in cfg.box)}, volume fraction "
        f"{report.volume_fraction:.4f} ({report.seconds:.1f} s) -> {path.name}")
    return packing, False


def _precompact_stage(cfg, packing, directory: Path, resume: bool, comm, say, progress: bool):
    """precompact/ (DEM compaction of the packing, rank 0): the hand-over packing on every rank.

    On resume a completed DEM is skipped and an interrupted one continues from its checkpoint
    (the DEM of a large bed takes minutes to tens of minutes); its progress goes to stderr."""
    from .pack.packing import read_packing
    from .precompact.outputs import CHECKPOINT
    from .precompact.runner import run_precompact

    out = directory / "precompact"

    if resume and comm.bcast(summary_status(out) == "completed" if comm.rank == 0 else None, root=0):
        say("precompact: precompact/summary.json says completed, skipped")
        return read_packing(out / "packing.csv"), True
    partial = resume and comm.bcast((out / CHECKPOINT).is_file() if comm.rank == 0 else None, root=0)
    if partial:
        say(f"precompact: continuing from precompact/{CHECKPOINT}")
    summary = comm.bcast(on_root(comm, lambda: run_precompact(packing, cfg, out, resume=partial, progress=progress,
                                                              source="packing.csv")), root=0)
    say(f"precompact: jamming volume fraction {summary['jamming_volume_fraction']:.4f} +- "
        f"{summary['jamming_uncertainty']:.4f}, hand-over {summary['handover_volume_fraction']:.4f} "
        f"({summary['wall_time_s']:.1f} s) -> precompact/packing.csv")
    return read_packing(out / "packing.csv"), False


def _mesh_stage(cfg, packing, directory: Path, resume: bool, comm, say) -> bool:
    """mesh.msh/.json/.xdmf from the packing (skipped on resume when present); True if skipped."""
    from .mesh.pipeline import mesh_packing

    path = directory / "mesh.msh"
    done = path.is_file() and path.with_suffix(".json").is_file()
    if resume and comm.bcast(done if comm.rank == 0 else None, root=0):
        say(f"mesh: {path.name} exists, skipped")
        return True
    s = mesh_packing(packing, path, cfg, comm, source="precompact/packing.csv" if packing.metadata.get(
        "precompact_from") else "packing.csv")
    say(f"mesh: {s['count']} particles, {s['cells']} tets, {s['nodes']} nodes -> {path.name}")
    return False


def _compress_stage(cfg, directory: Path, resume: bool, comm, progress: bool, say):
    """Compress the mesh (resuming from checkpoint.npz when asked); returns (summary, skipped)."""
    from .compress.checkpoint import NAME as CHECKPOINT
    from .compress.runner import run_compression
    from .mesh.io import load_mesh

    if resume and comm.bcast(summary_status(directory) == "completed" if comm.rank == 0 else None, root=0):
        say("compress: summary.json says completed, skipped")
        return read_summary(directory), True
    can_resume = resume and comm.bcast((directory / CHECKPOINT).is_file() if comm.rank == 0 else None, root=0)
    loaded = load_mesh(directory / "mesh.xdmf" if (directory / "mesh.xdmf").is_file() else directory / "mesh.msh",
                       comm)
    summary = run_compression(loaded.mesh, loaded.cell_tags, loaded.facet_tags, loaded.box, cfg, directory,
                              resume=can_resume, shell_offset=loaded.shell_offset, progress=progress,
                              true_volumes=loaded.true_volumes)
    return summary, False


def run(config: Mapping[str, Any], directory: Path, resume: bool = False, comm=None) -> dict:
    """Run pack -> mesh -> compress into ``directory`` (module docstring); returns the compress summary
    (with ``[run] stop_after = "precompact"``: pack -> precompact only, returns the precompact summary).

    A compression stopped at the minimum load step (StepTooSmall) still gets its plot and
    run.json, then the error is raised again.
    """
    comm = MPI.COMM_WORLD if comm is None else comm
    from .compress.solver_options import check_petsc_options

    cfg = parse_config(config)
    check_stages(cfg)
    check_petsc_options(cfg.compress, comm.size)
    directory = Path(directory)
    if resume:
        check_resume_config(directory, cfg)
    say = lambda m: _say(comm, cfg.run.progress, m)  # noqa: E731
    if comm.rank == 0:
        directory.mkdir(parents=True, exist_ok=True)
        from .fileio import remove_stale_temporaries

        for stem in ("packing", "mesh", "config", "run"):  # left by a killed run
            remove_stale_temporaries(directory, stem)
        used = {name: to_mapping(getattr(cfg, name)) for name in TABLES if getattr(cfg, name) is not None}
        write_text_atomic(directory / "config.json", json_text(used))
    comm.barrier()
    stages: dict[str, dict] = {}

    t = time.perf_counter()
    packing, skipped = _pack_stage(cfg.pack, directory, resume, comm, say)
    stages["pack"] = {"skipped": skipped, "wall_time_s": time.perf_counter() - t}
    if cfg.precompact is not None:
        t = time.perf_counter()
        packing, skipped = _precompact_stage(cfg.precompact, packing, directory, resume and skipped, comm, say,
                                              cfg.run.progress)
        stages["precompact"] = {"skipped": skipped, "wall_time_s": time.perf_counter() - t}
        stages["pack"]["skipped"] = stages["pack"]["skipped"] and skipped  # a new hand-over invalidates the mesh
        if cfg.run.stop_after == "precompact":  # DEM only: the precompact summary is the result
            summary = comm.bcast(read_summary(directory / "precompact") if comm.rank == 0 else None, root=0)
            if comm.rank == 0:
                write_text_atomic(directory / "run.json", json_text({"stages": stages, "plot": None, "status": "done",
                                                                     "error": None, "stop_after": "precompact"}))
            comm.barrier()
            return summary
    t = time.perf_counter()
    # a fresh packing invalidates an old mesh
    skipped = _mesh_stage(cfg.mesh, packing, directory, resume and stages["pack"]["skipped"], comm, say)
    stages["mesh"] = {"skipped": skipped, "wall_time_s": time.perf_counter() - t}
    t = time.perf_counter()
    error = None
    summary = None
    try:
        fresh_mesh = not (stages["pack"]["skipped"] and stages["mesh"]["skipped"])
        summary, skipped = _compress_stage(cfg.compress, directory, resume and not fresh_mesh, comm,
                                           cfg.run.progress, say)
    except (Exception, KeyboardInterrupt) as e:  # StepTooSmall, Ctrl-C or a failure: record, plot, re-raise
        error, skipped = e, False
    # after a failure of this rank alone the others may sit in another collective call: no collectives
    # then (the CLI guard ends the job); StepTooSmall is decided on every rank alike
    from .compress.stepping import StepTooSmall

    collective = error is None or isinstance(error, StepTooSmall)
    wall = time.perf_counter() - t
    stages["compress"] = {"skipped": skipped, "wall_time_s": comm.allreduce(wall, op=MPI.MAX) if collective else wall}
    if comm.rank == 0:
        plot = protocol = None
        if cfg.run.plot and (directory / "history.csv").is_file():
            from .study.plots import plate_force_figure

            box = read_summary(directory)["box"]
            plot = plate_force_figure(read_history(directory), box, cfg.compress.youngs_modulus,
                                      directory / "plate_force.png", title=_title(cfg))
            if cfg.precompact is not None and (directory / "precompact" / "history.csv").is_file():
                protocol = _protocol_plot(cfg, directory, say)
        info = {"stages": stages, "plot": plot.name if plot else None,
                "protocol_plot": protocol.name if protocol else None,
                "status": ("interrupted" if isinstance(error, KeyboardInterrupt) else "failed")
                if error is not None and summary is None else "done",
                "error": None if error is None else str(error)}
        write_text_atomic(directory / "run.json", json_text(info))
        if plot:
            say(f"plot: {plot}")
        if protocol:
            say(f"plot: {protocol}")
    if collective:
        comm.barrier()
    if error is not None:
        raise error
    return summary


def _protocol_plot(cfg: PipelineConfig, directory: Path, say) -> Path:
    """``protocol.png`` (DEM then FEM, :func:`fem_app.study.plots.protocol_figure`), and one line
    comparing the FEM's own onset of load transmission (bottom-force criterion) with the DEM's
    jamming fraction: the hand-over check of docs/volume.md."""
    from .precompact.outputs import read_history as read_dem_history
    from .study.history import read_run
    from .study.jamming import JammingNotFound, run_jamming
    from .study.plots import protocol_figure

    dem_summary = read_summary(directory / "precompact")
    fem = read_run(directory)
    onset = None
    try:
        onset = run_jamming(fem).fraction
    except JammingNotFound as e:
        say(f"FEM onset of load transmission: not found ({e})")
    phi_j, unc = dem_summary.get("jamming_volume_fraction"), dem_summary.get("jamming_uncertainty")
    if onset is not None and phi_j is not None:
        say(f"FEM onset of load transmission {onset:.4f}; DEM jamming fraction {phi_j:.4f} +- {unc:.4f}"
            f" (both in true particle volume)")
    return protocol_figure(read_dem_history(directory / "precompact" / "history.csv"), dem_summary,
                           fem, directory / "protocol.png", title=_title(cfg), fem_onset=onset)


def _title(cfg: PipelineConfig) -> str:
    c = cfg.compress
    return f"{cfg.pack.count} {cfg.pack.shape}s, E = {c.youngs_modulus:g}, f = {c.friction:g}"
