"""Per-load table of the variants resumed from one snapshot.

    python3 bench/results/onset-passes-2026-12-22/compare.py START_STEP TOL PAIRS NAME=DIR [NAME=DIR ...] > table.csv

NAME=DIR: a variant (A defaults, B alpha/4, C cap 32, D alpha/4 + cap 32, ...) and its results
directory (history.csv, compress.log of ``--progress``: the net drag D = sum_b |f_s,b| after every
pass). PAIRS: comma-separated X:Y, the differences (X - Y) / Y to tabulate, e.g. ``B:A,D:C``.

Rows: every load reached after step START_STEP by any variant, matched by load (a variant that
cut a step has rows the others lack: empty cells, and the differences are at equal load, i.e.
equal plate displacement). Per variant: step, volume fraction, plate and bottom force,
stabilisation_force_z (f_s,z, eq. S4 of docs/stabilisation.md), anchors (stabilisation_passes),
Newton iterations, the net drag after the last pass, ``imbalance`` = (plate - bottom + f_s,z) /
plate (eq. S6: 0 at equilibrium; what the loose pass tolerance leaves) and ``open`` = 1 when the passes ended above
the stopping tolerance TOL x max(plate, bottom, D of the first pass) (the cap ended them).
Per pair: relative plate and bottom differences, and the plate difference in units of Y's |f_s,z|.
"""

import csv
import re
import sys
from pathlib import Path

DRAG = re.compile(r"step (\d+): stabilisation passes: net drag ([0-9.e+\- ]+);")
FIELDS = ("step", "vf", "plate", "bottom", "fs_z", "imbalance", "anchors", "newton", "net_drag", "open")


def history(d: Path, start: int) -> dict[float, dict]:
    """The rows after step ``start``, by load (rounded: loads are sums of binary fractions)."""
    with open(d / "history.csv") as f:
        return {round(float(r["load"]), 9): r for r in csv.DictReader(f) if int(r["step"]) > start}


def drags(d: Path) -> dict[int, list[float]]:
    """Net drag after every pass, per step (the converged attempt's line comes last)."""
    out = {}
    for line in (d / "compress.log").read_text().splitlines():
        m = DRAG.search(line)
        if m:
            out[int(m.group(1))] = [float(x) for x in m.group(2).split()]
    return out


def cells(r: dict, drag: dict, tol: float) -> dict:
    s = int(r["step"])
    plate, bottom, fs_z = float(r["plate_force"]), float(r["bottom_force"]), float(r["stabilisation_force_z"])
    d = drag.get(s, [float("nan")])
    return dict(step=s, vf=float(r["volume_fraction"]), plate=plate, bottom=bottom, fs_z=fs_z,
                imbalance=(plate - bottom + fs_z) / plate, anchors=int(r["stabilisation_passes"]),
                newton=int(r["newton_iterations"]), net_drag=d[-1],
                open=int(d[-1] > tol * max(abs(plate), abs(bottom), d[0])))


def main():
    start, tol = int(sys.argv[1]), float(sys.argv[2])
    pairs = [tuple(p.split(":")) for p in sys.argv[3].split(",")]
    runs = dict(a.split("=", 1) for a in sys.argv[4:])
    hist = {n: history(Path(d), start) for n, d in runs.items()}
    drag = {n: drags(Path(d)) for n, d in runs.items()}
    loads = sorted(set.union(*[set(h) for h in hist.values()]))
    w = csv.writer(sys.stdout)
    w.writerow(["load"] + [f"{n}_{k}" for n in runs for k in FIELDS]
               + [f"{x}-{y}_{k}" for x, y in pairs for k in ("plate_rel", "bottom_rel", "plate_in_drag")])
    for load in loads:
        vals = {n: cells(hist[n][load], drag[n], tol) for n in runs if load in hist[n]}
        row = [load]
        for n in runs:
            row += [vals[n][k] for k in FIELDS] if n in vals else [""] * len(FIELDS)
        for x, y in pairs:
            if x in vals and y in vals:
                a, b = vals[x], vals[y]
                row += [(a["plate"] - b["plate"]) / b["plate"], (a["bottom"] - b["bottom"]) / b["bottom"],
                        (a["plate"] - b["plate"]) / abs(b["fs_z"])]
            else:
                row += [""] * 3
        w.writerow(row)


if __name__ == "__main__":
    main()
