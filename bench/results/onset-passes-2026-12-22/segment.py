"""Resume a copy of a checkpoint of ``bench/bench_run.py`` with the stabilisation settings changed.

    .venv/bin/python bench/results/onset-passes-2026-12-22/segment.py SNAPSHOT_DIR OUT_DIR -- \
        --counts 50 --max-steps 8 [--regularisation A] [--stabilisation-passes P] \
        [--stabilisation-max-passes M] [--stabilisation-tol T] [--stabilisation-shrink S] [other bench_run flags]

SNAPSHOT_DIR is a copy of ``<output>/np1/N50`` taken right after one of its checkpoints; it is
copied to ``OUT_DIR/np1/N50`` and ``bench_run.py --resume --output OUT_DIR`` continues from
there, so every variant starts from the same converged state. A resume refuses changed keys
outside ``checkpoint.RESUME_MAY_CHANGE``; this driver lets the keys of the drag (alpha =
``regularisation`` and the proximal passes of docs/stabilisation.md) and the solver tolerances
of ``newton-levers-2026-12-22/lever_segment.py`` differ (every other key is still checked).
"""

import resource
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # bench/

import bench_run  # noqa: E402

from fem_app.compress import checkpoint  # noqa: E402

MAY_DIFFER = frozenset({"regularisation", "stabilisation_passes", "stabilisation_max_passes", "stabilisation_tol",
                        "stabilisation_shrink", "contact_pass_rtol", "snes_rtol", "contact_first_pass_factor",
                        "contact_first_pass_iterations"})


def main():
    args = sys.argv[1:]
    snap, out, rest = args[0], Path(args[1]), args[3:]
    assert args[2] == "--", "usage: segment.py SNAPSHOT_DIR OUT_DIR -- BENCH_RUN_FLAGS"
    dst = out / "np1" / "N50"
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(snap, dst)
    original = checkpoint.config_differences

    def differences(old, new, table="compress", may_change=checkpoint.RESUME_MAY_CHANGE):
        return original(old, new, table, may_change | MAY_DIFFER)

    checkpoint.config_differences = differences
    sys.argv = ["bench_run.py", "--resume", "--output", str(out)] + rest
    try:
        bench_run.main()
    finally:
        use = resource.getrusage(resource.RUSAGE_SELF)
        print(f"cpu_s {use.ru_utime + use.ru_stime:.1f} (user + system of this process)", flush=True)


if __name__ == "__main__":
    main()
