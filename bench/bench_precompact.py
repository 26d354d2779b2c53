"""Benchmark of the precompact stage: 500 Table-2 ellipsoids from volume fraction 0.25 to jamming.

For each friction (particle = walls = plate) the stage runs with ``rate_check`` (a second
compaction with halved strain increment and relaxation tolerance and doubled step cap),
and prints wall and CPU time, time steps, the jamming fraction with its uncertainty and the
change under the halved rate. One core: run with NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1.

    .venv/bin/python bench/bench_precompact.py [--count 500] [--frictions 1 0.1 0] [--seeds 1] [--out DIR]
        [--box LX LY LZ] [--shape sphere] [--no-rate-check] [--side-wall-friction MU_S]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.precompact.config import PrecompactConfig
from fem_app.precompact.runner import run_precompact


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=500)
    ap.add_argument("--frictions", type=float, nargs="+", default=[1.0, 0.1, 0.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--box", type=float, nargs=3, default=None, help="default 1 1 2 (up to 1000 particles)")
    ap.add_argument("--no-rate-check", action="store_true")
    ap.add_argument("--shape", default="ellipsoid")
    ap.add_argument("--side-wall-friction", type=float, default=None,
                    help="side-wall friction (default: the particle friction; the jamming sweep uses 0)")
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_precompact"))
    args = ap.parse_args()
    box = tuple(args.box) if args.box else (1.0, 1.0, 2.0) if args.count <= 1000 else (2.0, 2.0, args.count / 1000)
    for seed in args.seeds:
        t = time.perf_counter()
        packing, _ = generate_packing(PackConfig(count=args.count, shape=args.shape, volume_fraction=0.25,
                                                 box=box, seed=seed))
        print(f"pack: {args.count} {args.shape}s at 0.25 in {time.perf_counter() - t:.1f} s", flush=True)
        for mu in args.frictions:
            run(args, packing, mu, seed)


def run(args, packing, mu: float, seed: int) -> None:
    """One compaction (with the rate check unless disabled); prints one JSON line."""
    side = mu if args.side_wall_friction is None else args.side_wall_friction
    cfg = PrecompactConfig(friction=mu, side_wall_friction=side, plate_friction=mu,
                           rate_check=not args.no_rate_check, frames_every=0)
    d = args.out / f"{args.shape}_{args.count}_mu{mu:g}_side{side:g}_seed{seed}"
    cpu = time.process_time()
    s = run_precompact(packing, cfg, d, progress=False)
    cpu = time.process_time() - cpu
    rc = s["rate_check"]
    line = {k: s[k] for k in ("count", "jamming_volume_fraction", "jamming_uncertainty", "jamming_resolution",
                              "jamming_criterion_spread", "bulk_jamming_volume_fraction",
                              "mechanical_coordination_at_jamming", "final_volume_fraction",
                              "handover_volume_fraction", "steps", "increments", "wall_time_s", "status",
                              "stop_reason", "jamming_variants", "backbone_volume_fraction")}
    # CPU time of this process (both compactions; numba kernels compiled by the first call): on the shared
    # machine wall time also counts the other developers' jobs
    line.update(friction=mu, side_wall_friction=side, rate_check=rc, shape=args.shape, seed=seed, cpu_time_s=cpu,
                cpu_ms_per_step=1e3 * cpu / max(1, s["steps"] + (rc["steps"] if rc else 0)))
    print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
