"""Collect FEM compression histories into the study's curve table and its figures (Figs. 7 and 9).

Reads, for every run directory given (a ``fem-app run`` / ``study sweep`` run: ``history.csv``, or
``history_partial.csv`` of a run still going, and ``config.json``), the rows past the hand-over and
writes

* ``OUT/curves.csv``: one row per load step: ``count, friction, seed, complete, step,
  volume_fraction, plate_pressure_over_E, bottom_pressure_over_E, von_mises_p99_over_E,
  von_mises_max_over_E, von_mises_mean_over_E, stabilisation_ratio``. Pressures are the plate's and
  the bottom's force over the box's cross-section Lx Ly, divided by Young's modulus; von Mises are
  the bed statistics of the history (volume-weighted 99th percentile, cell maximum, mean;
  docs/observables.md); volume fractions in true particle volume;
* ``OUT/curves.png``: plate pressure / E against volume fraction (Fig. 7) and von Mises p99 and
  maximum / E against volume fraction (Fig. 9), one line per run.

Usage::

    .venv/bin/python scripts/curves_table.py docs/results/curves_200/ellipsoid-f0.1-s1 ... -o docs/results
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path

from fem_app.fileio import write_text_atomic
from fem_app.study.history import read_run

COLUMNS = ("count", "friction", "seed", "complete", "step", "volume_fraction", "plate_pressure_over_E",
           "bottom_pressure_over_E", "von_mises_p99_over_E", "von_mises_max_over_E", "von_mises_mean_over_E",
           "stabilisation_ratio")


class CurveInputError(ValueError):
    """A run directory without the files this table is made from."""


def run_rows(run: Path) -> list[dict]:
    """The table's rows of one run directory (``history.csv`` if the run completed, else
    ``history_partial.csv``); the config gives count, friction, seed, the box and E, and the
    normalisations are the study stage's (:class:`fem_app.study.history.Run`)."""
    config_path = run / "config.json"
    if not config_path.exists():
        raise CurveInputError(f"{config_path} not found: give a run directory of fem-app run or study sweep")
    complete = (run / "history.csv").exists()
    history = run / ("history.csv" if complete else "history_partial.csv")
    if not history.exists():
        raise CurveInputError(f"{run}: neither history.csv nor history_partial.csv")
    cfg = json.loads(config_path.read_text())
    compress = cfg["compress"]
    curve = read_run(history, box=cfg["pack"]["box"], youngs_modulus=compress["youngs_modulus"],
                     friction=compress["friction"])
    columns = {
        "step": curve.history["step"], "volume_fraction": curve.history["volume_fraction"],
        "plate_pressure_over_E": curve.normalised_pressure(),
        "bottom_pressure_over_E": curve.normalised_bottom_pressure(),
        "von_mises_p99_over_E": curve.von_mises_over_E("p99"),
        "von_mises_max_over_E": curve.von_mises_over_E("max"),
        "von_mises_mean_over_E": curve.von_mises_over_E("mean"),
        "stabilisation_ratio": curve.history["stabilisation_ratio"],
    }
    fixed = {"count": cfg["pack"]["count"], "friction": compress["friction"], "seed": cfg["pack"]["seed"],
             "complete": int(complete)}
    return [{**fixed, **{k: (int(v[i]) if k == "step" else float(v[i])) for k, v in columns.items()}}
            for i in range(len(columns["step"]))]


def curves_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r[k] for k in COLUMNS})
    return buf.getvalue()


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a7, a9) = plt.subplots(1, 2, figsize=(11, 4.2))
    for key in sorted({(r["count"], r["friction"], r["seed"]) for r in rows}):
        sel = [r for r in rows if (r["count"], r["friction"], r["seed"]) == key and r["step"] > 0]
        label = f"{key[0]} particles, friction {key[1]:g}, seed {key[2]}" + ("" if sel[0]["complete"] else " (partial)")
        vf = [r["volume_fraction"] for r in sel]
        line, = a7.plot(vf, [r["plate_pressure_over_E"] for r in sel], marker=".", label=label)
        a9.plot(vf, [r["von_mises_p99_over_E"] for r in sel], color=line.get_color(), label=f"{label}: p99")
        a9.plot(vf, [r["von_mises_max_over_E"] for r in sel], color=line.get_color(), ls="--", label=f"{label}: max")
    a7.set_yscale("log")
    a7.set_xlabel("volume fraction (true particle volume)")
    a7.set_ylabel("plate pressure / E")
    a7.set_title("Fig. 7: plate pressure", fontsize=9)
    a9.set_xlabel("volume fraction (true particle volume)")
    a9.set_ylabel("von Mises stress / E")
    a9.set_title("Fig. 9: von Mises, volume-weighted 99th percentile and cell maximum", fontsize=9)
    for ax in (a7, a9):
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/results"))
    a = ap.parse_args(argv)
    try:
        rows = [r for run in a.runs for r in run_rows(run)]
    except CurveInputError as e:
        print(f"fem-app: error: {e}", file=sys.stderr)
        return 2
    a.output.mkdir(parents=True, exist_ok=True)
    write_text_atomic(a.output / "curves.csv", curves_csv(rows))
    figure(rows, a.output / "curves.png")
    print(f"{len(rows)} rows from {len(a.runs)} run(s) -> {a.output / 'curves.csv'}, {a.output / 'curves.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
