"""The FEM's onset of load transmission after a DEM hand-over, against the mesh: does the lag behind
the DEM's jamming fraction shrink as the meshes approach the ellipsoids?

On the whole-protocol beds (docs/results.md "Hand-over onset of the whole-protocol runs") the FEM's
bottom load starts 0.004-0.007 after the DEM's jamming fraction, and the meshes there are 2.9-3.1 %
below the ellipsoids' volume (clearance-limited growth). This bench takes one bed through the same
protocol (pack at 0.25 -> ``precompact`` until jammed + 0.001, the default hand-over) and meshes the
same hand-over packing with several mesh variants, then compresses each a little past the onset
with small load steps and measures the FEM onset as `scripts/handover_table.py` does for the study
beds (same columns): the first persistent bottom load (bottom force > 0 from that step to the end,
the midpoint of the bracketing steps +- half their distance) and the study's jamming fraction
(``fem_app.study.jamming.run_jamming``: the power-law onset of the bottom pressure with the bottom /
plate ratio condition).

Variants are ``element_size:grading_size:grading_radius`` (edge lengths over the smallest semi-axis;
grading at the hand-over's contacts, ``[mesh] grading = "contacts"``); ``0.5:0.25:0.5`` is the
study's mesh (docs/results/curves_200.toml). For each run the inscribed volume error, the step and
Newton counts and the FEM's time are printed, then the table. The DEM runs
once per seed and every variant's pipeline re-runs it from the same loose packing: its hand-over is
checked to be identical (same machine, same inputs, deterministic).

All fractions are in true (ellipsoid) volume. One row per (seed, variant); ``--output DIR`` keeps the
run directories (histories, logs, sidecars) and writes ``rows.json``.

    .venv/bin/python bench/bench_onset_mesh.py --output out/onset_mesh --seeds 2 \
        --variants 0.5:0.25:0.5 0.5:0.1:1.0
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from fem_app.formats.history import read_rows
from fem_app.pipeline import run

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from handover_table import HEADER, row as handover_row  # noqa: E402  (the study beds' table, same columns)

# the main demo's box: the 500-particle bed's particles per volume, 1 : 1 : 2 (demos/main_demo.toml)
BOX_50 = [0.4641589, 0.4641589, 0.9283178]


def case(seed: int, count: int, box: list[float], friction: float, variant: str, past: float, steps: int,
         directory: Path, resume: bool) -> dict:
    h, gs, gr = (float(x) for x in variant.split(":"))
    cfg = {"pack": {"count": count, "box": box, "seed": seed, "shape": "ellipsoid"},
           "precompact": {"frames_every": 0},
           "mesh": {"element_size": h, "grading": "contacts", "grading_size": gs, "grading_radius": gr},
           # the plate's final height from a fraction just past the hand-over: set below from the DEM
           "compress": {"friction": friction, "side_wall_friction": 0.0, "steps": steps, "max_step": 1.0 / steps,
                        "linear_solver": "mumps", "factor_reuse": True,
                        "petsc_options": ["pc_factor_mat_solver_type petsc", "pc_factor_mat_ordering_type amd"],
                        "fields_every": 1000},
           "run": {"plot": False, "progress": False}}
    # the DEM first (stop_after = precompact; the compress table's fraction is unused there), so that the
    # FEM's end can be set past its hand-over
    dem_dir = directory / "dem"
    dem = run({"pack": cfg["pack"], "precompact": cfg["precompact"], "run": {**cfg["run"], "stop_after": "precompact"},
               "compress": {"friction": friction, "side_wall_friction": 0.0, "final_volume_fraction": 0.70}},
              dem_dir, resume=resume)
    handover = dem["handover_volume_fraction"]
    cfg["compress"]["final_volume_fraction"] = round(handover + past, 4)
    t = time.perf_counter()
    fem_dir = directory / f"h{h:g}-g{gs:g}-r{gr:g}"
    run(cfg, fem_dir, resume=resume)
    fem_time = time.perf_counter() - t
    again = json.loads((fem_dir / "precompact" / "summary.json").read_text())
    if again["handover_volume_fraction"] != handover:
        raise RuntimeError(f"the DEM hand-over differs between runs: {again['handover_volume_fraction']} "
                           f"against {handover}")
    rows = read_rows(fem_dir / "history.csv")
    mesh = json.loads((fem_dir / "mesh.json").read_text())
    pv = mesh["particle_volumes"]
    return {"seed": seed, "variant": variant, "directory": str(fem_dir), "tets_per_particle": mesh["cells"] / count,
            "inscribed_error_mean": pv["inscribed_error"]["mean"], "error_mean": pv["error"]["mean"],
            "fem_steps": len(rows) - 1, "newton_iterations": int(sum(r["newton_iterations"] for r in rows[1:])),
            "fem_time_s": fem_time, "row": handover_row(fem_dir)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--box", type=float, nargs=3, default=BOX_50)
    ap.add_argument("--friction", type=float, default=0.5)
    ap.add_argument("--variants", nargs="+", default=["0.5:0.25:0.5", "0.5:0.1:1.0"],
                    help="element_size:grading_size:grading_radius (over the smallest semi-axis)")
    ap.add_argument("--past", type=float, default=0.03, help="FEM to the hand-over fraction + past")
    ap.add_argument("--steps", type=int, default=40, help="load steps (fixed size; cut on failure)")
    ap.add_argument("--output", type=Path, required=True)
    ap.add_argument("--resume", action="store_true")
    a = ap.parse_args()
    print(f"{a.count} Table-2 ellipsoids, box {a.box}, from 0.25, mu = {a.friction:g} (frictionless side walls); "
          f"precompact defaults (until jammed + 0.001); FEM to the hand-over + {a.past:g} in {a.steps} steps")
    rows = []
    out = a.output
    for seed in a.seeds:
        for variant in a.variants:
            r = case(seed, a.count, list(a.box), a.friction, variant, a.past, a.steps, out / f"s{seed}", a.resume)
            rows.append(r)
            print(f"seed {seed}, mesh {variant}: {r['tets_per_particle']:.0f} tets per particle, inscribed volume "
                  f"error {100 * r['inscribed_error_mean']:.1f} %, {r['fem_steps']} steps, {r['newton_iterations']} "
                  f"Newton iterations, {r['fem_time_s']:.0f} s", flush=True)
            (out / "rows.json").write_text(json.dumps(rows, indent=1))
    print(HEADER)
    print("\n".join(r["row"] for r in rows))


if __name__ == "__main__":
    main()
