"""Does a run's jamming fraction move with where the run ends? The bottom-force criterion
(`fem_app.study.jamming.transmission_jamming`, as `fem-app study jamming`) on histories cut at
several volume fractions, beside the bracket [last step with no bottom force, first step with one].

    .venv/bin/python bench/jamming_extent.py RUN_DIR [RUN_DIR ...] [--cuts 0.59 0.60 0.62 0.65]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fem_app.study.history import read_run
from fem_app.study.jamming import JammingNotFound, transmission_jamming


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--cuts", type=float, nargs="+", default=[0.59, 0.60, 0.62, 0.65])
    args = ap.parse_args()
    print("| run | bracket (no bottom force, first bottom force) | " + " | ".join(f"cut {c:g}" for c in args.cuts)
          + " | whole run |")
    print("|---" * (len(args.cuts) + 3) + "|")
    for d in args.runs:
        run = read_run(d)
        vf = run.history.volume_fraction
        plate, bottom = run.normalised_pressure(), run.normalised_bottom_pressure()
        loaded = np.flatnonzero(bottom > 0)
        bracket = f"{vf[vf < vf[loaded[0]]].max():.4f}, {vf[loaded[0]]:.4f}" if len(loaded) else "-"
        cells = []
        for cut in [*args.cuts, vf.max()]:
            m = vf <= cut + 1e-12
            try:
                r = transmission_jamming(vf[m], plate[m], bottom[m])
                cells.append(f"{r.fraction:.4f} +- {r.uncertainty:.4f}" + (" (window cut)" if r.window_limited else ""))
            except JammingNotFound:
                cells.append("not found")
        print(f"| {d.name} | {bracket} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
