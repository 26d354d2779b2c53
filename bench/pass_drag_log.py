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
* contact passes after the A-th (the share the contact pass test decides);
* with ``--pass-rtol T ...``: the Newton iterations a looser contact pass tolerance T would have
  skipped. The solver ends a step's passes after pass k >= max(A, 2) when that pass started with a
  residual s_k <= contact_pass_rtol x R0 (R0: the step's first residual), or after
  ``contact_max_passes``. From the logged residuals of every pass ("Newton residuals ... | ... |"),
  the passes after the first k >= max(A, 2) with s_k <= T R0 would not have run; their iterations
  are counted. Exact for each step from the same start state; over a run the later steps start
  from slightly other states, so the sum is an estimate, and what the looser tolerance does to
  the answer is not in the log.

    .venv/bin/python bench/pass_drag_log.py RUN/compress.log ... [--pass-rtol 0.02 0.05]
"""

from __future__ import annotations

import argparse
import re

import numpy as np

DRAG = re.compile(r"step (\d+): stabilisation passes: net drag ([-0-9.e+ ]+);")
STEP = re.compile(r"step +(\d+) +load .* vf ([0-9.]+) .*Newton (\d+) .*passes (\d+)")
RESIDUALS = re.compile(r"step (\d+) Newton residuals (.*)$")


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


def read_passes(path: str) -> dict[int, list[np.ndarray]]:
    """Residual norms of every pass of every step (the converged attempt: the last logged)."""
    passes = {}
    for line in open(path, encoding="utf-8"):
        m = RESIDUALS.search(line)
        if m:
            passes[int(m.group(1))] = [np.array([float(v) for v in p.split()]) for p in m.group(2).split("|") if p.strip()]
    return passes


def skipped_iterations(passes: list[np.ndarray], anchors: int, rtol: float) -> int:
    """Newton iterations of the passes after the first k >= max(anchors, 2) that started at <= rtol x R0."""
    r0 = passes[0][0]
    for k in range(max(anchors, 2), len(passes) + 1):  # k: 1-based pass number
        if passes[k - 1][0] <= rtol * r0:
            return sum(len(p) - 1 for p in passes[k:])
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--cap", type=int, default=8, help="stabilisation_passes of the runs")
    ap.add_argument("--pass-rtol", type=float, nargs="*", default=[],
                    help="looser contact pass tolerances whose skipped Newton iterations to count")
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
        if a.pass_rtol:
            passes = read_passes(path)
            for rtol in a.pass_rtol:
                saved = sum(skipped_iterations(passes[step], anchors, rtol) for step, _, _, anchors, _ in rows
                            if step in passes)
                print(f"  contact_pass_rtol {rtol:g}: {saved} Newton iterations skipped ({100 * saved / newton:.0f} %)")


if __name__ == "__main__":
    main()
