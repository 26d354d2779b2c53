"""Per segment: steps, Newton iterations, failed attempts, steps ending above the drag tolerance, CPU.

    python3 bench/results/onset-passes-2026-12-22/totals.py START_STEP TOL RUN_DIR... > totals.csv

RUN_DIR: a collected run (runs/<TAG-V>/: history.csv, compress.log, bench_run.txt). "open": the
passes ended with net drag above TOL x max(plate, bottom, first-pass drag) (compare.py).
"""

import csv
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compare import cells, drags, history  # noqa: E402


def main():
    start, tol = int(sys.argv[1]), float(sys.argv[2])
    w = csv.writer(sys.stdout)
    w.writerow(["run", "steps", "last_load", "last_vf", "newton", "newton_per_step", "anchors_per_step",
                "failed_attempts", "open_steps", "cpu_s"])
    for d in map(Path, sys.argv[3:]):
        rows = [cells(r, drags(d), tol) for r in history(d, start).values()]
        text = (d / "bench_run.txt").read_text()
        cpu = re.search(r"cpu_s ([0-9.]+)", text)
        its = sum(r["newton"] for r in rows)
        w.writerow([d.name, len(rows), max(history(d, start)), f"{rows[-1]['vf']:.4f}", its, f"{its / len(rows):.1f}",
                    f"{sum(r['anchors'] for r in rows) / len(rows):.1f}", text.count("no convergence"),
                    sum(r["open"] for r in rows), cpu.group(1) if cpu else ""])


if __name__ == "__main__":
    main()
