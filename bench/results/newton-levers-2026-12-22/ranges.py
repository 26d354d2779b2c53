"""Newton iterations, contact and stabilisation passes per load step by volume-fraction range.

    python3 ranges.py JAMMING_FRACTION HISTORY.csv [HISTORY.csv ...]

Ranges [phi_J, 0.6), [0.6, 0.63), [0.63, 0.66), [0.66, end] of the (true-volume) fraction of the
history; prints one line per history and range (steps, mean Newton iterations per step, mean
contact and stabilisation passes), and the final plate and bottom forces.
"""

import csv
import sys


def main():
    phi_j = float(sys.argv[1])
    edges = [phi_j, 0.6, 0.63, 0.66, 1.0]
    for path in sys.argv[2:]:
        rows = [r for r in csv.DictReader(open(path)) if int(r["step"]) > 0]
        print(path)
        for lo, hi in zip(edges, edges[1:]):
            sel = [r for r in rows if lo <= float(r["volume_fraction"]) < hi]
            if not sel:
                continue
            m = lambda k: sum(float(r[k]) for r in sel) / len(sel)  # noqa: E731
            print(f"  [{lo:.3f}, {hi:.2f}): {len(sel)} steps, Newton {m('newton_iterations'):.1f}, contact passes "
                  f"{m('contact_passes'):.1f}, stabilisation passes {m('stabilisation_passes'):.1f}")
        tot = sum(int(r["newton_iterations"]) for r in rows)
        print(f"  all: {len(rows)} steps, {tot} Newton iterations; final plate force {rows[-1]['plate_force']}, "
              f"bottom force {rows[-1]['bottom_force']}, volume fraction {rows[-1]['volume_fraction']}")


if __name__ == "__main__":
    main()
