#!/bin/bash
# The 50-particle bed from the s20 snapshot (bench/results/onset-passes-2026-12-22/commands.md: volume
# fraction 0.5821, after step 20 of the defaults) resumed to the end of the compression with the
# proximal passes capped at 32 anchors, alpha (C) and alpha/4 (D), or the defaults' 8 (A), with the pass limit of commit
# 962647e (contact passes stop at contact_max_passes once the drag is within its tolerance).
# Usage: bench/results/pass-limit-2026-12-22/run.sh A|C|D|C8|E8|W32|W32q  (serial; outputs in /work/runs/pass-limit/V)
set -e
cd "$(dirname "$0")/../../.."
SNAP=/work/runs/onset-passes/snaps/s20
export OMP_NUM_THREADS=1
case "$1" in
  # whole runs from the packing (no snapshot), cap 32, alpha and alpha/4 (--resume continues a killed run)
  W32)  exec .venv/bin/python bench/bench_run.py --counts 50 --progress --resume --output /work/runs/pass-limit/W32 \
            --stabilisation-passes 32 --stabilisation-max-passes 32 ;;
  W32q) exec .venv/bin/python bench/bench_run.py --counts 50 --progress --resume --output /work/runs/pass-limit/W32q \
            --regularisation 2.5e-3 --stabilisation-passes 32 --stabilisation-max-passes 32 ;;
  C)  FLAGS="--stabilisation-passes 32 --stabilisation-max-passes 32" ;;
  D)  FLAGS="--regularisation 2.5e-3 --stabilisation-passes 32 --stabilisation-max-passes 32" ;;
  A)  FLAGS="" ;;
  C8) FLAGS="--max-steps 8 --stabilisation-passes 32 --stabilisation-max-passes 32" ;;
  E8) FLAGS="--max-steps 8 --stabilisation-passes 128 --stabilisation-max-passes 128" ;;
  *) echo "usage: $0 A|C|D|C8|E8|W32|W32q" >&2; exit 2 ;;
esac
exec .venv/bin/python bench/results/onset-passes-2026-12-22/segment.py "$SNAP" "/work/runs/pass-limit/$1" -- \
    --counts 50 --progress $FLAGS
