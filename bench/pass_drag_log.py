"""Where the later passes of a compression go, read from its ``compress.log``.

Every load step logs the net drag D after each converged solver pass ("stabilisation passes: net
drag D_1 ... D_k", :class:`fem_app.compress.stepping.ProximalPasses`) and its Newton iterations and
proximal anchors ("Newton N ... passes A"). Pass j + 1 (j = 1 .. A - 1) ran on the anchor
re-centred after pass j; passes after the A-th are contact passes (the search moved projections).
Counted per run:

* steps at the anchor cap (A = 8, the default ``stabilisation_passes``);
* re-centred passes 3 .. A that cut D by less than 10 % (D_{j+1} > 0.9 D_j): anchors spent without
  moving the drag (pass 2 is left out: its D mixes the search's first changes), at about one Newton
  iteration each (``contact_pass_iterations`` = 1), so their share of the run's Newton iterations
  bounds what stopping the anchors on a plateau could save;
* contact passes after the A-th (the share the contact pass test decides).

    .venv/bin/python bench/pass_drag_log.py RUN/compress.log ...
"""

from __future__ import annotations

import argparse
import re

import numpy as np

DRAG = re.compile(r"step (\d+): stabilisation passes: net drag ([-0-9.e+ ]+);")
STEP = re.compile(r"step +(\d+) +load .* vf ([0-9.]+) .*Newton (\d+) .*passes (\d+)")


def read_log(path: str) -> list[tuple[int, float, int, int, np.ndarray]]:
    """(step, volume fraction, Newton iterations, anchors, drags per pass) of every logged step;
    of a step tried more than once (cut), the attempt that converged (the last logged)."""
    drags, steps = {}, {}
    for line in open(path, encoding="utf-8"):
        m = DRAG.search(line)
        if m:
            drags[int(m.group(1))] = np.array([float(v) for v in m.group(2).split()])
        m = STEP.search(line)
        if m:
            steps[int(m.group(1))] = (float(m.group(2)), int(m.group(3)), int(m.group(4)))
    return [(s, *steps[s], d) for s, d in sorted(drags.items()) if s in steps]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--cap", type=int, default=8, help="stabilisation_passes of the runs")
    a = ap.parse_args()
    print("log | steps | at the anchor cap | Newton | flat re-centred passes (share) | contact passes after the anchors (share)")
    for path in a.logs:
        rows = read_log(path)
        newton = sum(r[2] for r in rows)
        capped = sum(r[3] >= a.cap for r in rows)
        flat = sum(1 for _, _, _, anchors, d in rows
                   for j in range(2, min(anchors, len(d))) if d[j] > 0.9 * d[j - 1])
        after = sum(max(0, len(d) - anchors) for _, _, _, anchors, d in rows)
        print(f"{path} | {len(rows)} | {capped} | {newton} | {flat} ({100 * flat / newton:.0f} %) | "
              f"{after} ({100 * after / newton:.0f} %)")


if __name__ == "__main__":
    main()
