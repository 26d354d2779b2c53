"""Rate checks with the rest test: 500 Table-2 ellipsoids packed at 0.25, frictionless side walls (the
jamming sweep's setting), particles, bottom and plate at mu. For each (mu, seed): the default compaction
and the half-rate one (strain increment, relaxation tolerance and rest tolerance halved, step cap doubled:
the stage's rate_check). One JSON line per (mu, seed) on stdout; summaries and histories under OUT.

    NUMBA_NUM_THREADS=1 .venv/bin/python bench/results/precompact-creep-2026-12-22/run_rate.py OUT \\
        --frictions 1 --seeds 1 2 3 [--no-rate-check]
"""
import argparse, json, time
from pathlib import Path
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.precompact.config import PrecompactConfig
from fem_app.precompact.runner import run_precompact

ap = argparse.ArgumentParser()
ap.add_argument("out", type=Path)
ap.add_argument("--frictions", type=float, nargs="+", required=True)
ap.add_argument("--seeds", type=int, nargs="+", default=[1])
ap.add_argument("--no-rate-check", action="store_true")
args = ap.parse_args()
KEYS = ("jamming_volume_fraction", "jamming_uncertainty", "jamming_resolution", "jamming_criterion_spread",
        "jamming_variants", "core_jamming_volume_fraction", "inertia_number_at_jamming", "relaxations",
        "relaxations_at_cap", "relaxations_at_rest", "cap_relaxations_deciding_jamming", "steps", "increments",
        "status", "stop_reason", "rate_check")
for seed in args.seeds:
    packing, _ = generate_packing(PackConfig(count=500, shape="ellipsoid", volume_fraction=0.25, box=(1.0, 1.0, 2.0),
                                             seed=seed))
    for mu in args.frictions:
        cfg = PrecompactConfig(friction=mu, side_wall_friction=0.0, plate_friction=mu, frames_every=0,
                               rate_check=not args.no_rate_check)
        cpu = time.process_time()
        s = run_precompact(packing, cfg, args.out / f"mu{mu:g}_seed{seed}", progress=True)
        line = {"friction": mu, "seed": seed, "cpu_time_s": time.process_time() - cpu, **{k: s[k] for k in KEYS}}
        print(json.dumps(line), flush=True)
