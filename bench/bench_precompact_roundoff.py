"""How much of a DEM jamming fraction is the trajectory's sensitivity to round-off.

A compaction of hundreds of frictional particles is chaotic: two runs of the same packing whose
arithmetic differs in the last bits (another CPU's SIMD paths in numpy, a summation order) part
after a few thousand steps and jam at different states. The stage's ``jamming_uncertainty``
(criterion variants, increment resolution, optional rate check) does not contain that spread;
a seed sweep does, mixed with the packings' own variation. This benchmark isolates it: the
same loose packing (500 Table-2 ellipsoids, ``PackConfig(volume_fraction=0.25, box 1 x 1 x 2,
seed=--seed)``; not the sweep's packing of the same seed, whose config leaves the fraction to the
count and box) is compacted once as generated and ``--copies`` times with every centre moved by a random vector
of length ``--eps`` times the smallest semi-axis (about 1e-12: far below any physical scale,
above the last bit), at the stage's default rate, and the spread of phi_J is printed beside
the criterion's uncertainty. One core; run with NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1.

    .venv/bin/python bench/bench_precompact_roundoff.py --friction 0.5 --seed 1 --copies 3 [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.precompact.config import PrecompactConfig
from fem_app.precompact.runner import run_precompact


def perturbed(packing, eps: float, rng: np.random.Generator):
    """The packing with every centre moved by a random vector of length eps x the smallest semi-axis."""
    d = rng.normal(size=packing.centres.shape)
    d *= eps * packing.axes[:, 2:3] / np.linalg.norm(d, axis=1, keepdims=True)
    return dataclasses.replace(packing, centres=packing.centres + d)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=500)
    ap.add_argument("--friction", type=float, default=0.5, help="particles, bottom and plate (side walls frictionless)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--copies", type=int, default=3)
    ap.add_argument("--eps", type=float, default=1e-12)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    packing, _ = generate_packing(PackConfig(count=a.count, volume_fraction=0.25, box=(1.0, 1.0, 2.0), seed=a.seed))
    cfg = PrecompactConfig(friction=a.friction, side_wall_friction=0.0, plate_friction=a.friction, frames_every=0)
    rng = np.random.default_rng(12345)
    print(f"{a.count} Table-2 ellipsoids, seed {a.seed}, friction {a.friction:g} (side walls 0), default rate; "
          f"copies moved by {a.eps:g} x c")
    print("copy | phi_J +- u (criterion) | hand-over | steps | CPU s")
    rows = []
    for k in range(a.copies + 1):
        start = packing if k == 0 else perturbed(packing, a.eps, rng)
        cpu = time.process_time()
        with tempfile.TemporaryDirectory() as d:
            s = run_precompact(start, cfg, Path(d), progress=False)
        cpu = time.process_time() - cpu
        rows.append({"copy": k, "eps": 0.0 if k == 0 else a.eps, "jamming_volume_fraction": s["jamming_volume_fraction"],
                     "jamming_uncertainty": s["jamming_uncertainty"], "handover": s["handover_volume_fraction"],
                     "steps": s["steps"], "cpu_s": cpu})
        print(f"{k} | {s['jamming_volume_fraction']:.4f} +- {s['jamming_uncertainty']:.4f} | "
              f"{s['handover_volume_fraction']:.4f} | {s['steps']} | {cpu:.0f}", flush=True)
    phi = np.array([r["jamming_volume_fraction"] for r in rows])
    print(f"spread over the {len(phi)} runs: sd {phi.std(ddof=1):.4f}, range {phi.max() - phi.min():.4f}; "
          f"criterion uncertainty (mean) {np.mean([r['jamming_uncertainty'] for r in rows]):.4f}")
    if a.json is not None:
        a.json.write_text(json.dumps({"friction": a.friction, "seed": a.seed, "count": a.count, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
