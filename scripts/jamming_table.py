"""Collect the DEM jamming fractions of `fem-app study sweep` results into one table and a figure.

Reads ``RESULTS/runs/<name>/precompact/summary.json`` of every finished run of the given sweep
directories (``stages = "precompact"`` sweeps, e.g. the configs in docs/results/) and writes

* ``OUT/jamming.csv``: one row per run (shape, friction, seed, count, the bottom-pressure jamming
  fraction over the box and its uncertainty, the core fraction two diameters from the walls, the
  coordination numbers at jamming, status, CPU-independent step count, wall time);
* ``OUT/jamming.png``: mean +- sample standard deviation over seeds per (shape, friction) of the
  box and core fractions, with the values stated in the paper's text (fem_app.study.paper).

Usage::

    .venv/bin/python scripts/jamming_table.py out/jamming_ellipsoid out/jamming_sphere -o docs/results
"""

from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

import numpy as np

from fem_app.fileio import write_text_atomic
from fem_app.study.paper import paper_jamming

COLUMNS = ("shape", "friction", "seed", "count", "jamming_volume_fraction", "jamming_uncertainty",
           "core_jamming_volume_fraction", "coordination_at_jamming", "mechanical_coordination_at_jamming",
           "rattler_fraction_at_jamming", "jamming_threshold_x0.1", "jamming_threshold_x10", "relaxations_at_cap",
           "cap_relaxations_deciding_jamming", "status", "stop_reason", "steps", "wall_time_s")


def rows(results: list[Path]) -> list[dict]:
    out = []
    for base in results:
        # an unsharded sweep's index.csv, or the index-K-of-N.csv of the shares that ran so far
        index = {r["name"]: r for f in sorted(base.glob("index*.csv")) for r in csv.DictReader(open(f))}
        for name, r in index.items():
            path = base / "runs" / name / "precompact" / "summary.json"
            if not path.exists():
                continue
            s = json.loads(path.read_text())
            if s.get("jamming_volume_fraction") is None:
                continue
            out.append({
                "shape": r["shape"], "friction": float(r["friction"]), "seed": int(r["seed"]), "count": s["count"],
                "jamming_volume_fraction": s["jamming_volume_fraction"], "jamming_uncertainty": s["jamming_uncertainty"],
                "core_jamming_volume_fraction": s.get("core_jamming_volume_fraction"),
                "coordination_at_jamming": s.get("coordination_at_jamming"),
                "mechanical_coordination_at_jamming": s.get("mechanical_coordination_at_jamming"),
                "rattler_fraction_at_jamming": s.get("rattler_fraction_at_jamming"),
                "jamming_threshold_x0.1": (s.get("jamming_variants") or {}).get("threshold_x0.1"),
                "jamming_threshold_x10": (s.get("jamming_variants") or {}).get("threshold_x10"),
                "relaxations_at_cap": s.get("relaxations_at_cap"),
                "cap_relaxations_deciding_jamming": s.get("cap_relaxations_deciding_jamming"),
                "status": s["status"], "stop_reason": s.get("stop_reason", ""), "steps": s.get("steps", ""),
                "wall_time_s": s.get("wall_time_s"),
            })
    return sorted(out, key=lambda r: (r["shape"], r["friction"], r["seed"]))


def write_csv(table: list[dict], path: Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in table:
        w.writerow({k: ("" if r[k] is None else r[k]) for k in COLUMNS})
    write_text_atomic(path, buf.getvalue())


def settings(table: list[dict]) -> list[tuple]:
    """(shape, friction, n, box mean, box sd, core mean, core sd) per setting; sd is the sample sd."""
    keys = sorted({(r["shape"], r["friction"]) for r in table})
    out = []
    for shape, f in keys:
        sel = [r for r in table if r["shape"] == shape and r["friction"] == f]
        box = np.array([r["jamming_volume_fraction"] for r in sel])
        core = np.array([r["core_jamming_volume_fraction"] for r in sel if r["core_jamming_volume_fraction"] is not None])
        sd = lambda a: float(a.std(ddof=1)) if len(a) > 1 else float("nan")  # noqa: E731
        out.append((shape, f, len(sel), float(box.mean()), sd(box),
                    float(core.mean()) if len(core) else float("nan"), sd(core)))
    return out


def figure(table: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    summary = settings(table)
    for shape, marker in (("ellipsoid", "o"), ("sphere", "s")):
        rows_ = [s for s in summary if s[0] == shape]
        if not rows_:
            continue
        x = np.array([max(s[1], 0.03) for s in rows_])  # friction 0 drawn at 0.03 on the log axis
        ax.errorbar(x, [s[3] for s in rows_], yerr=[0 if np.isnan(s[4]) else s[4] for s in rows_], marker=marker,
                    capsize=3, label=f"{shape}s, box (bottom-pressure onset)")
        ax.errorbar(x, [s[5] for s in rows_], yerr=[0 if np.isnan(s[6]) else s[6] for s in rows_], marker=marker,
                    capsize=3, ls="--", mfc="none", label=f"{shape}s, core (2 diameters from the walls)")
        paper = [(max(s[1], 0.03), paper_jamming(shape, s[1])) for s in rows_ if paper_jamming(shape, s[1])]
        if paper:
            ax.plot(*zip(*paper), marker="*", ls="none", ms=11, color="k" if shape == "ellipsoid" else "0.5",
                    label=f"paper, {shape}s (text of sec. 3.2)")
    ax.set_xscale("log")
    ax.set_xlabel("friction coefficient (0 drawn at 0.03)")
    ax.set_ylabel("jamming volume fraction (true particle volume)")
    n = sorted({r["count"] for r in table})
    ax.set_title(f"{'/'.join(map(str, n))} particles, 1 x 1 x 2 box, plate from 0.25; mean +- sd over seeds",
                 fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", type=Path)
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/results"))
    a = ap.parse_args()
    table = rows(a.results)
    a.output.mkdir(parents=True, exist_ok=True)
    write_csv(table, a.output / "jamming.csv")
    figure(table, a.output / "jamming.png")
    print("| shape | friction | runs | box (mean +- sd) | core | box, x0.1 | box, x10 | paper |")
    print("|---|---|---|---|---|---|---|---|")
    for shape, f, n, bm, bs, cm, cs in settings(table):
        p = paper_jamming(shape, f)
        sel = [r for r in table if r["shape"] == shape and r["friction"] == f]
        variant = {}
        for key in ("jamming_threshold_x0.1", "jamming_threshold_x10"):  # mean over the runs that reached it
            v = [r[key] for r in sel if r[key] is not None]
            variant[key] = f"{np.mean(v):.3f}" + ("" if len(v) == len(sel) else f" ({len(v)} of {len(sel)})") if v else "-"
        print(f"| {shape} | {f:g} | {n} | {bm:.4f} +- {bs:.4f} | {cm:.3f} | {variant['jamming_threshold_x0.1']} | "
              f"{variant['jamming_threshold_x10']} | {'' if p is None else p} |")


if __name__ == "__main__":
    main()
