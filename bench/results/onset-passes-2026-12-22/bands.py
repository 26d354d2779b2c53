"""Max and mean |difference| of the plate force per volume-fraction band, and Newton iterations per
band, from a compare.py table (rows where both runs of a pair have the load).

    python3 bench/results/onset-passes-2026-12-22/bands.py step20_long.csv B-A,F-E,E-A A,B,E,F 0.583,0.595,0.605,0.621
"""

import csv
import sys


def main():
    rows = list(csv.DictReader(open(sys.argv[1])))
    pairs, runs = sys.argv[2].split(","), sys.argv[3].split(",")
    edges = [float(x) for x in sys.argv[4].split(",")]
    vf = lambda r: float(next(v for k, v in r.items() if k.endswith("_vf") and v))  # noqa: E731
    print("| vf band | " + " | ".join(f"{p}: max, mean abs [%]" for p in pairs) + " | "
          + " | ".join(f"Newton {n}" for n in runs) + " |")
    print("|" + "---|" * (1 + len(pairs) + len(runs)))
    for lo, hi in zip(edges, edges[1:]):
        sel = [r for r in rows if lo <= vf(r) < hi]
        cells = []
        for p in pairs:
            v = [abs(float(r[f"{p}_plate_rel"])) for r in sel if r[f"{p}_plate_rel"]]
            cells.append(f"{100 * max(v):.2f}, {100 * sum(v) / len(v):.2f} ({len(v)} loads)")
        cells += [str(sum(int(r[f"{n}_newton"]) for r in sel if r[f"{n}_newton"])) for n in runs]
        print(f"| {lo:.3f}-{hi:.3f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
