"""Plate-force differences at equal load and Newton iterations per volume-fraction band between
50-particle segments resumed from the same snapshot (bench/results/pass-limit-2026-12-22/run.sh).

    python3 bench/results/pass-limit-2026-12-22/compare.py EDGES NAME=HISTORY.csv ... -- PAIR ...

EDGES: comma-separated volume-fraction band edges; PAIR: ``X-Y`` (plate force of X relative to Y,
(F_X - F_Y) / F_Y, at the loads both runs have). Rows up to the snapshot's step are left out
(``--from-step``, default 20). Prints a markdown table per band: for every pair the largest and mean
|difference| (and the number of loads compared), for every run the Newton iterations, the passes
(``contact_passes``) and how many steps ended with the net drag above tolerance ("open":
``stabilisation_passes`` at the cap).
"""

import csv
import sys


def read(path, from_step):
    rows = [r for r in csv.DictReader(open(path)) if int(r["step"]) > from_step]
    return {round(float(r["load"]), 9): r for r in rows}


def main():
    args = sys.argv[1:]
    from_step = 20
    if args[0] == "--from-step":
        from_step, args = int(args[1]), args[2:]
    edges = [float(x) for x in args[0].split(",")]
    sep = args.index("--")
    runs = dict(a.split("=", 1) for a in args[1:sep])
    pairs = [p.split("-") for p in args[sep + 1:]]
    hist = {n: read(p, from_step) for n, p in runs.items()}
    print("| vf band | " + " | ".join(f"{x} - {y}: max, mean abs [%]" for x, y in pairs) + " | "
          + " | ".join(f"{n}: Newton, passes" for n in runs) + " |")
    print("|" + "---|" * (1 + len(pairs) + len(runs)))
    for lo, hi in zip(edges, edges[1:]):
        cells = []
        for x, y in pairs:
            d = [abs(float(hist[x][t]["plate_force"]) / float(hist[y][t]["plate_force"]) - 1.0)
                 for t in hist[x] if t in hist[y] and lo <= float(hist[y][t]["volume_fraction"]) < hi]
            cells.append(f"{100 * max(d):.2f}, {100 * sum(d) / len(d):.2f} ({len(d)})" if d else "-")
        for n in runs:
            sel = [r for r in hist[n].values() if lo <= float(r["volume_fraction"]) < hi]
            its = sum(int(r["newton_iterations"]) for r in sel)
            passes = sum(int(r["contact_passes"]) for r in sel)
            cells.append(f"{its}, {passes} ({len(sel)} steps)")
        print(f"| {lo:.3f}-{hi:.3f} | " + " | ".join(cells) + " |")
    for n, h in hist.items():
        last = h[max(h)]
        print(f"{n}: last step {last['step']}, load {float(last['load']):.4f}, vf {float(last['volume_fraction']):.4f}, "
              f"plate {float(last['plate_force']):.5f}, bottom {float(last['bottom_force']):.5f}, "
              f"stab/strain {float(last['stabilisation_ratio']):.2e}; Newton {sum(int(r['newton_iterations']) for r in h.values())}")


if __name__ == "__main__":
    main()
