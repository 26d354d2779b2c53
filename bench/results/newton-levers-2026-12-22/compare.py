"""Per-step comparison of lever segments with the reference run (bench/README.md, 2026-12-22).

    python3 compare.py REF_HISTORY.csv SEGMENT_DIR [SEGMENT_DIR ...] > table.csv

Each SEGMENT_DIR is a ``lever_segment.py`` output (``np1/N50/history.csv``, ``compress.log``, and
``run.log`` with the ``cpu_s`` line). The steps the segment took after its checkpoint are compared
with the reference steps over the same load interval: Newton iterations, contact and
stabilisation passes per step (means), failed attempts (``no convergence`` in the log), and the
largest relative difference of the plate and bottom forces, the reference linearly interpolated to
the segment's loads (``unmatched_steps``: segment steps at a load the reference has no step at),
and the largest plate-force difference in units of the reference's stabilisation (drag) force
|f_s| at that load (below 1: the difference is within the drag the proximal passes left).
"""

import csv
import re
import sys
from pathlib import Path


def rows(path):
    return list(csv.DictReader(open(path)))


def main():
    ref = {round(float(r["load"]), 9): r for r in rows(sys.argv[1])}  # by load
    w = csv.writer(sys.stdout)
    w.writerow(["segment", "first_step", "steps", "unmatched_steps", "newton_per_step", "ref_newton_per_step",
                "contact_passes_per_step", "ref_contact_passes_per_step", "stab_passes_per_step",
                "ref_stab_passes_per_step", "failed_attempts", "max_rel_diff_plate_force",
                "max_rel_diff_bottom_force", "max_plate_diff_over_ref_drag", "last_load", "cpu_s"])
    for d in sys.argv[2:]:
        d = Path(d)
        run = d / "np1" / "N50"
        log = (run / "compress.log").read_text()
        start = int(re.findall(r"resumed at step (\d+)", log)[-1])
        seg = [r for r in rows(run / "history.csv") if int(r["step"]) > start]
        tail = log[log.rfind("resumed at step"):]
        failed = len(re.findall(r"no convergence", tail))
        r0 = [r for r in rows(sys.argv[1])]
        lo, hi = float(seg[0]["load"]) - 1e-9, float(seg[-1]["load"]) + 1e-9
        ref_seg = [r for r in r0 if lo <= float(r["load"]) <= hi]
        unmatched = sum(round(float(r["load"]), 9) not in ref for r in seg)
        mean = lambda rs, key: sum(float(r[key]) for r in rs) / max(len(rs), 1)  # noqa: E731
        loads = [float(r["load"]) for r in r0]

        def interp(key, x):
            for a, b in zip(r0, r0[1:]):
                if float(a["load"]) <= x <= float(b["load"]):
                    f = (x - float(a["load"])) / (float(b["load"]) - float(a["load"]))
                    return (1 - f) * float(a[key]) + f * float(b[key])
            raise ValueError(f"load {x} outside the reference ({loads[0]}..{loads[-1]})")

        drag = max(abs(float(r["plate_force"]) - interp("plate_force", float(r["load"])))
                   / abs(interp("stabilisation_force_z", float(r["load"]))) for r in seg)
        rel = lambda key: max(abs(float(r[key]) / interp(key, float(r["load"])) - 1) for r in seg)  # noqa: E731
        cpu = re.findall(r"cpu_s ([\d.]+)", (d / "run.log").read_text()) if (d / "run.log").exists() else []
        w.writerow([d.name, start + 1, len(seg), unmatched, f"{mean(seg, 'newton_iterations'):.2f}",
                    f"{mean(ref_seg, 'newton_iterations'):.2f}", f"{mean(seg, 'contact_passes'):.2f}",
                    f"{mean(ref_seg, 'contact_passes'):.2f}", f"{mean(seg, 'stabilisation_passes'):.2f}",
                    f"{mean(ref_seg, 'stabilisation_passes'):.2f}", failed, f"{rel('plate_force'):.2e}",
                    f"{rel('bottom_force'):.2e}", f"{drag:.2f}", f"{float(seg[-1]['load']):.4f}", cpu[-1] if cpu else ""])

if __name__ == "__main__":
    main()
