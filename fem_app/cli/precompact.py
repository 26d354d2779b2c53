"""``fem-app precompact PACKING -o DIR``: frictional rigid-particle DEM compaction to jamming.

Reads a packing file, compacts it quasi-statically between the walls and the plate
(:mod:`fem_app.precompact`), and writes DIR/packing.csv (overlap-free, box z = final
plate height; mesh it with ``fem-app mesh DIR/packing.csv``), DIR/history.csv,
DIR/summary.json and a ParaView series DIR/precompact.pvd. The friction keys default to
the ``[compress]`` table of ``--config`` (see :mod:`fem_app.precompact.config`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import CONFIG_TABLES, load_toml, section
from ._config_flags import add_config_flags, config_from_args

HELP = {
    "until": "stop criterion: 'jammed' (default) or 'volume_fraction' (needs --final-volume-fraction)",
    "final_volume_fraction": "compress to this volume fraction instead of stopping at jamming",
    "past_jamming": "with --until jammed: continue this far (volume fraction) past the jamming onset",
    "friction": "Coulomb coefficient particle-particle and bottom (default: [compress] friction, else 0)",
    "side_wall_friction": "Coulomb coefficient of the side walls (default: [compress], else friction)",
    "plate_friction": "Coulomb coefficient of the plate (default: [compress], else friction)",
    "rolling_friction": "rolling resistance coefficient (constant-torque model)",
    "density": "particle density (unit of mass)",
    "normal_stiffness": "normal contact stiffness k_n (unit of force / length)",
    "stiffness_ratio": "tangential / normal stiffness k_t / k_n",
    "restitution": "restitution coefficient of the normal dashpot",
    "local_damping": "Cundall local non-viscous damping alpha",
    "minimiser": "relaxation: FIRE velocity rules or plain damped dynamics",
    "viscous_damping": "background viscous damping ratio (1: critical for one contact)",
    "time_step_factor": "dt = factor sqrt(m_min / k_n)",
    "protocol": "'plate' (default: the plate presses the column, loaded = bottom pressure) or 'isotropic' "
                "(all six walls move in, loaded = mean wall pressure; the jamming literature's protocol)",
    "strain_increment": "volume strain per compress-and-relax increment near and past jamming (the rate parameter)",
    "max_strain_increment": "largest volume strain per increment while the bed is not loaded",
    "growth": "increment growth factor after an unloaded state",
    "relax_tolerance": "relaxed when mean |net force| / mean contact force is below this",
    "max_relax_steps": "time-step cap of one relaxation, a safety net (relaxations end free, balanced or at rest; "
                       "cap ends are counted in summary.json)",
    "rest_window": "time steps per window of the at-rest test (largest particle displacement per window)",
    "rest_tolerance": "at rest when the motion still to come, extrapolated over the decaying windows, stays below "
                      "this x half the noise overlap (0: no at-rest test)",
    "check_every": "time steps between relaxation checks",
    "load_threshold": "bottom loaded when p_bottom d / k_n exceeds this",
    "overlap_limit": "stop before an overlap exceeds this fraction of the smallest semi-axis (also the wall inset)",
    "max_increments": "increment budget",
    "rate_check": "repeat with halved strain increment, relaxation and rest tolerances (cap doubled) and report "
                  "the change of the jamming fraction",
    "core_margin": "core region of the core volume fraction: this many mean diameters from every wall",
    "gap": "hand-over clearance: particles scaled by 1+gap do not overlap (the pack stage's gap)",
    "frames_every": "increments between ParaView frames (0: none)",
    "checkpoint_seconds": "seconds between checkpoints (for --resume)",
}


def add_parser(sub) -> None:
    p = sub.add_parser(
        "precompact", help="frictional rigid-particle DEM compaction of a packing to jamming",
        description="Compact a loose packing quasi-statically (compress-and-relax increments with an affine "
                    "remap, FIRE relaxation, Cundall-Strack friction) to jamming or a target volume fraction, "
                    "and write an overlap-free hand-over packing for 'fem-app mesh'. See docs/precompact.md.",
    )
    p.add_argument("packing", type=Path, metavar="PACKING", help="input packing file (CSV, from 'fem-app pack')")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="output directory")
    p.add_argument("--config", type=Path, help="TOML file: its [precompact] table, friction from [compress]")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run from DIR/checkpoint.npz")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the precompact run in DIR (without it a non-empty DIR is refused)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    add_config_flags(p, _config_class(), HELP)
    p.set_defaults(func=run)


def _config_class():
    from ..precompact.config import PrecompactConfig
    return PrecompactConfig


def run(args: argparse.Namespace) -> int:
    from ..pack.packing import read_packing
    from ..precompact.config import resolve_friction
    from ..precompact.runner import run_precompact

    from ..compress.checkpoint import prepare_results_dir
    from ..precompact.outputs import RUN_FILES

    cfg = config_from_args(_config_class(), "precompact", args, CONFIG_TABLES)
    # the results-directory rules of docs/errors.md, checked before any work
    prepare_results_dir(args.output, args.resume, args.overwrite, files=RUN_FILES, inputs=(args.packing, args.config))
    compress_table = section(load_toml(args.config), "compress", CONFIG_TABLES) if args.config else {}
    cfg = resolve_friction(cfg, compress_table)
    packing = read_packing(args.packing)
    summary = run_precompact(packing, cfg, args.output, resume=args.resume, progress=not args.quiet,
                             source=str(args.packing))
    print(f"precompact {summary['count']} particles: {summary['status']}, jamming volume fraction "
          f"{summary['jamming_volume_fraction']:.4f} +- {summary['jamming_uncertainty']:.4f}, final "
          f"{summary['final_volume_fraction']:.4f} (hand-over {summary['handover_volume_fraction']:.4f}), "
          f"{summary['steps']} steps, {summary['wall_time_s']:.1f} s -> {args.output}")
    return 0
