"""``fem-app run CONFIG.toml [-o DIR] [--resume]``: pack -> mesh -> compress in one go.

The TOML file holds the ``[pack]``, ``[mesh]`` and ``[compress]`` tables of the stage
commands and an optional ``[run]`` table (``plot``, ``progress``); see
:mod:`fem_app.pipeline` for the files written. The results directory defaults to
``results/<config name>``. ``--resume`` skips the stages whose output exists and
continues an interrupted compression from its checkpoint. Runs serial or under
``mpirun -n P``.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "run",
        help="the whole pipeline (pack, mesh, compress) from one configuration file",
        description="Pack, mesh and compress as configured by the [pack], [mesh], [compress] (and optional [run]) "
        "tables of CONFIG.toml, keeping every stage's output in DIR, and plot the plate force vs volume fraction.",
    )
    p.add_argument("config", metavar="CONFIG.toml", type=Path, help="configuration file")
    p.add_argument("-o", "--output", type=Path, metavar="DIR", help="results directory (default results/<config name>)")
    p.add_argument("--resume", action="store_true",
                   help="skip finished stages, continue the compression (refused if [pack] or [mesh] differ from "
                        "DIR/config.json, or [compress] in more than step control, solver choice, output cadence)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run in DIR (by default an existing run or a non-empty DIR is refused)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on the terminal")
    p.set_defaults(func=run)


def _remove_outputs(directory: Path, names) -> None:
    """Remove the files a run writes (and the directory if that leaves it empty)."""
    from ..compress.checkpoint import remove_output
    from ..fileio import remove_stale_temporaries

    for name in names:
        remove_output(directory / name)
        remove_stale_temporaries(directory, Path(name).stem)
    if directory.is_dir() and not any(directory.iterdir()):
        directory.rmdir()


def run(args: argparse.Namespace) -> int:
    from mpi4py import MPI

    from ..config import load_toml
    from ..errors import FemAppError
    from ..pipeline import run as run_pipeline

    from ..compress.checkpoint import RUN_FILES, prepare_results_dir
    from ..compress.solver_options import check_petsc_options
    from ..pipeline import PIPELINE_FILES, check_stages, parse_config

    config = load_toml(args.config)
    if args.quiet:
        config = dict(config)
        config["run"] = {**config.get("run", {}), "progress": False}
    out = args.output if args.output is not None else Path("results") / args.config.stem
    cfg = parse_config(config)  # every check that needs no work, before the directory is touched
    check_stages(cfg)
    check_petsc_options(cfg.compress, MPI.COMM_WORLD.size)
    prepare_results_dir(out, args.resume, args.overwrite, MPI.COMM_WORLD, files=RUN_FILES + PIPELINE_FILES,
                        inputs=(args.config,))
    try:
        summary = run_pipeline(config, out, resume=args.resume)
    except FemAppError:
        # a new run that failed before the compression wrote its history leaves nothing behind
        if not args.resume and MPI.COMM_WORLD.rank == 0 and not (out / "history.csv").exists():
            _remove_outputs(out, RUN_FILES + PIPELINE_FILES)
        raise
    if MPI.COMM_WORLD.rank == 0 and summary is not None:
        if cfg.run.stop_after == "precompact":  # the DEM's summary (fem_app/precompact/runner.py)
            phi_j = summary["jamming_volume_fraction"]
            jam = "not reached" if phi_j is None else f"{phi_j:.4f} +- {summary['jamming_uncertainty']:.4f}"
            print(f"{out}: {summary['status']}, {summary['steps']} DEM steps, jamming volume fraction {jam}, "
                  f"hand-over {summary['handover_volume_fraction']:.4f}")
        else:
            last = summary["last"]
            print(f"{out}: {summary['status']}, {summary['steps']} steps, final volume fraction "
                  f"{last['volume_fraction']:.4f}, plate force {last['plate_force']:.4g}")
    return 0
