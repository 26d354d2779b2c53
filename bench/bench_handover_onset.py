"""DEM jamming fraction vs the FEM's own onset of load transmission from a hand-over packing.

For each seed (the test is tests/test_handover_onset.py):

1. ``fem-app pack``: a loose bed of equal spheres (volume fraction 0.3, narrow box);
2. ``fem-app precompact --until jammed`` from it: phi_J(DEM) +- u_DEM (summary.json
   ``jamming_volume_fraction``, ``jamming_uncertainty``: the bottom pressure first stays
   above ``load_threshold``; the uncertainty includes ``rate_check``, the change under halved
   strain increment and relaxation tolerance);
3. ``fem-app run`` with ``[precompact] final_volume_fraction = phi_J(DEM) - below`` from the
   same loose bed (hand-over below jamming, so the FEM has to find the onset itself), meshed
   coarse with ``grading = "contacts"`` and true volume, compressed to phi_J(DEM) + past;
   Also the DEM's onset by the FEM's criterion below (first persistent bottom pressure > 0, no
   threshold), from the DEM's history (its final compaction path);
4. the FEM onset: the first persistent bottom load (bottom force > 0 from that step to the
   end of the run), phi_F = midpoint of the bracketing steps +- half their distance; and,
   where the history allows, the power-law fit of ``fem_app.study.jamming`` on the bottom
   pressure (with the bottom/plate ratio condition, which fails when the stabilisation drag,
   not the bed, carries most of the plate force).

All volume fractions are in true (sphere) volume. Prints one row per seed and, with
``--json FILE``, writes the rows. Wall times are on a shared 2-core machine (noisy).

    .venv/bin/python bench/bench_handover_onset.py --seeds 4 2 7
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from fem_app.formats.history import read_rows
from fem_app.config import from_mapping
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.pipeline import run
from fem_app.precompact.config import PrecompactConfig, resolve_friction
from fem_app.precompact.runner import run_precompact
from fem_app.study.jamming import JammingNotFound, first_persistent_load, jamming_fraction, transmission_jamming


def final_path(vf, values) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the DEM's final compaction path: a state the protocol discarded (a coarse increment
    that came out loaded, redone finely from the last unloaded state) is followed by a row at a lower
    volume fraction, so keep, walking back from the end, only rows below every later one."""
    vf, values = np.asarray(vf, float), np.asarray(values, float)
    keep, lowest = [], math.inf
    for i in range(len(vf) - 1, -1, -1):
        if vf[i] < lowest:
            keep.append(i)
            lowest = vf[i]
    keep = keep[::-1]
    return vf[keep], values[keep]


def case(seed: int, count: int, friction: float, below: float, past: float, steps: int, workdir: Path,
         grading: str = "contacts", true_volume: bool = True, regularisation: float = 1e-3,
         anchors: int | None = None, element_size: float = 1.0) -> dict:
    pack = {"count": count, "shape": "sphere", "volume_fraction": 0.3, "box": [0.3, 0.3, 0.6], "seed": seed}
    compress_friction = {"friction": friction, "side_wall_friction": 0.0}
    loose, _ = generate_packing(from_mapping(PackConfig, pack, "pack"))
    t = time.perf_counter()
    dem = run_precompact(loose, resolve_friction(PrecompactConfig(frames_every=0, rate_check=True), compress_friction),
                         workdir / "jammed", progress=False)
    dem_time = time.perf_counter() - t
    phi_d, u_d = dem["jamming_volume_fraction"], dem["jamming_uncertainty"]
    # the DEM's onset by the FEM's criterion: the first persistent bottom pressure > 0 (no threshold)
    with open(workdir / "jammed" / "history.csv", newline="") as f:
        dem_rows = list(csv.DictReader(f))
    phi_d0, u_d0 = first_persistent_load(*final_path([float(r["volume_fraction"]) for r in dem_rows],
                                                     [float(r["bottom_pressure"]) for r in dem_rows]))
    passes = {} if anchors is None else {"stabilisation_passes": anchors, "stabilisation_max_passes": anchors}
    cfg = {"pack": pack,
           "precompact": {"frames_every": 0, "final_volume_fraction": round(phi_d - below, 4)},
           "mesh": {"element_size": element_size, "grading": grading, "grading_size": 0.1, "true_volume": true_volume},
           "compress": {"final_volume_fraction": round(phi_d + past, 4), "steps": steps, **compress_friction,
                        "regularisation": regularisation, "linear_solver": "mumps", "fields_every": 1000,
                        "checkpoint_every": 1000, **passes},
           "run": {"plot": False, "progress": False}}
    t = time.perf_counter()
    run(cfg, workdir / "fem")
    fem_time = time.perf_counter() - t
    handover = json.loads((workdir / "fem" / "precompact" / "summary.json").read_text())
    rows = read_rows(workdir / "fem" / "history.csv")
    vf = np.array([r["volume_fraction"] for r in rows])
    summary = json.loads((workdir / "fem" / "summary.json").read_text())
    scale = summary["box"][0] * summary["box"][1] * summary["config"]["youngs_modulus"]  # pressures over E
    plate = np.array([r["plate_force"] for r in rows]) / scale
    bottom = np.array([r["bottom_force"] for r in rows]) / scale
    phi_f, u_f = first_persistent_load(vf, bottom)
    fit, fit_note = math.nan, ""
    try:
        res = transmission_jamming(vf, plate, bottom)
        fit, fit_note = res.fraction, f"+- {res.uncertainty:.4f} (with ratio condition)"
    except JammingNotFound as e:
        fit_note = f"ratio condition fails: {str(e).split(':')[0]}"
        try:
            res = jamming_fraction(vf, bottom)
            fit, fit_note = res.fraction, f"+- {res.uncertainty:.4f} (bottom fit alone; {fit_note})"
        except JammingNotFound as e2:
            fit_note += f"; bottom fit: {e2}"
    return {"seed": seed, "count": count, "friction": friction, "dem_jamming": phi_d, "dem_uncertainty": u_d,
            "dem_any_load": phi_d0, "dem_any_load_uncertainty": u_d0,
            "handover": handover["handover_volume_fraction"], "fem_onset": phi_f, "fem_uncertainty": u_f,
            "difference": phi_f - phi_d, "combined_uncertainty": math.hypot(u_d, u_f),
            "fem_fit": fit, "fem_fit_note": fit_note, "fem_steps": len(rows) - 1,
            "final_bottom_over_plate": float(bottom[-1] / plate[-1]) if plate[-1] > 0 else math.nan,
            "dem_time_s": dem_time, "fem_time_s": fem_time}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[4, 2, 7])
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--friction", type=float, default=0.1)
    ap.add_argument("--below", type=float, default=0.02, help="hand-over at phi_J(DEM) - below")
    ap.add_argument("--past", type=float, default=0.015, help="FEM compresses to phi_J(DEM) + past")
    ap.add_argument("--steps", type=int, default=12, help="nominal FEM load steps (adaptive)")
    ap.add_argument("--grading", default="contacts", help='[mesh] grading ("contacts" or "none")')
    ap.add_argument("--no-true-volume", dest="true_volume", action="store_false", help="inscribed meshes")
    ap.add_argument("--regularisation", type=float, default=1e-3, help="[compress] regularisation (drag alpha)")
    ap.add_argument("--anchors", type=int, default=None,
                    help="[compress] stabilisation_passes = stabilisation_max_passes (default: the compress default)")
    ap.add_argument("--element-size", type=float, default=1.0, help="[mesh] element_size (edge length h / smallest semi-axis c)")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    print(f"{a.count} spheres, box 0.3 x 0.3 x 0.6 from 0.3, mu = {a.friction:g} (frictionless side walls), "
          f"hand-over at phi_J(DEM) - {a.below:g}, FEM to phi_J(DEM) + {a.past:g} in {a.steps} nominal steps; "
          f"mesh element size {a.element_size:g}, grading {a.grading}, true volume {a.true_volume}, regularisation {a.regularisation:g}, "
          f"anchors {a.anchors if a.anchors else 'default'}")
    print("seed | phi_J DEM +- u | DEM first persistent bottom pressure > 0 +- u | hand-over | "
          "FEM first persistent bottom load +- u | FEM - DEM | "
          "combined u | FEM power-law fit | FEM steps | F_b/F_p end | DEM s | FEM s")
    rows = []
    for seed in a.seeds:
        with tempfile.TemporaryDirectory() as d:
            r = case(seed, a.count, a.friction, a.below, a.past, a.steps, Path(d), a.grading, a.true_volume,
                     a.regularisation, a.anchors, a.element_size)
        rows.append(r)
        print(f"{r['seed']} | {r['dem_jamming']:.4f} +- {r['dem_uncertainty']:.4f} | "
              f"{r['dem_any_load']:.4f} +- {r['dem_any_load_uncertainty']:.4f} | {r['handover']:.4f} | "
              f"{r['fem_onset']:.4f} +- {r['fem_uncertainty']:.4f} | {r['difference']:+.4f} | "
              f"{r['combined_uncertainty']:.4f} | {r['fem_fit']:.4f} {r['fem_fit_note']} | {r['fem_steps']} | "
              f"{r['final_bottom_over_plate']:.2f} | {r['dem_time_s']:.1f} | {r['fem_time_s']:.0f}", flush=True)
    if a.json is not None:
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
