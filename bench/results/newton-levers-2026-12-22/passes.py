"""First-pass and later-pass Newton iterations per step, from a compress.log.

    python3 passes.py COMPRESS_LOG [FIRST_STEP LAST_STEP]

Reads the "step N Newton residuals r r r | r r | ..." lines (one group per contact pass; the
last line of a step when it was re-solved) and prints per step: iterations of the first pass,
of the later passes, the number of passes, and the first pass's end residual / its start.
"""

import re
import sys


def main():
    lo, hi = (int(sys.argv[2]), int(sys.argv[3])) if len(sys.argv) > 3 else (0, 10**9)
    steps = {}
    for line in open(sys.argv[1]):
        m = re.search(r"step (\d+) Newton residuals (.*)$", line)
        if m and lo <= int(m.group(1)) <= hi:
            steps[int(m.group(1))] = [[float(x) for x in g.split()] for g in m.group(2).split("|")]
    tf = tl = 0
    for s, groups in sorted(steps.items()):
        first, later = len(groups[0]) - 1, sum(len(g) - 1 for g in groups[1:])
        tf, tl = tf + first, tl + later
        print(f"step {s}: first pass {first}, later passes {later} ({len(groups) - 1} passes), first pass "
              f"end/start {groups[0][-1] / groups[0][0]:.1e}, second pass start/R0 "
              f"{(groups[1][0] / groups[0][0]) if len(groups) > 1 else float('nan'):.1e}")
    print(f"total: first passes {tf}, later passes {tl}, steps {len(steps)}")


if __name__ == "__main__":
    main()
