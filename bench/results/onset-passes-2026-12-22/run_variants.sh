#!/bin/bash
# Serial: the variants (A-D, E-H) from one snapshot, one process at a time.
#   bash run_variants.sh SNAPSHOT_DIR TAG [extra bench_run flags for all variants]
# Outputs: /work/runs/onset-passes/<TAG>-<variant>/; VARIANTS="E F" picks variants, STEPS=k the steps (default 8) (bench_run.txt = stdout+stderr).
set -u
snap=$1; tag=$2; shift 2
wt=/work/wt/onset-passes
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_ess_singleton_isolated=1 OMP_NUM_THREADS=1 MPLBACKEND=Agg
declare -A flags=(
  [A]=""
  [B]="--regularisation 2.5e-3"
  [C]="--stabilisation-passes 32 --stabilisation-max-passes 32"
  [D]="--regularisation 2.5e-3 --stabilisation-passes 32 --stabilisation-max-passes 32"
  [E]="--stabilisation-passes 128 --stabilisation-max-passes 128"
  [F]="--regularisation 2.5e-3 --stabilisation-passes 128 --stabilisation-max-passes 128"
  [G]="--stabilisation-shrink 0.25 --stabilisation-passes 32 --stabilisation-max-passes 32"
  [H]="--regularisation 2.5e-3 --stabilisation-shrink 0.25 --stabilisation-passes 32 --stabilisation-max-passes 32"
  [P]="--stabilisation-passes 512 --stabilisation-max-passes 512"
  [Q]="--regularisation 2.5e-3 --stabilisation-passes 512 --stabilisation-max-passes 512"
  # tight: passes solved to 1e-3 R0 (Newton of a later pass to 1e-4 R0), so that a pass resolves small drags
  [T1]="--contact-pass-rtol 1e-3 --stabilisation-passes 128 --stabilisation-max-passes 128"
  [T2]="--regularisation 2.5e-3 --contact-pass-rtol 1e-3 --stabilisation-passes 128 --stabilisation-max-passes 128"
  [T3]="--contact-pass-rtol 1e-3 --stabilisation-shrink 0.25 --stabilisation-passes 128 --stabilisation-max-passes 128"
  [T4]="--regularisation 2.5e-3 --contact-pass-rtol 1e-3 --stabilisation-shrink 0.25 --stabilisation-passes 128 --stabilisation-max-passes 128"
)
for v in ${VARIANTS:-A B C D}; do
  out=/work/runs/onset-passes/$tag-$v
  mkdir -p "$out"
  echo "$(date -u +%FT%T) start $tag-$v: ${flags[$v]} $*"
  cd "$wt" && nice -n 5 .venv/bin/python bench/results/onset-passes-2026-12-22/segment.py "$snap" "$out" -- \
      --counts 50 --max-steps ${STEPS:-8} --progress ${flags[$v]} "$@" > "$out/bench_run.txt" 2>&1
  echo "$(date -u +%FT%T) done $tag-$v rc $?"
done
