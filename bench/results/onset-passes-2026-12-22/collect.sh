#!/bin/bash
# Copy the small outputs of the finished variants into runs/ (no meshes, checkpoints or fields).
#   bash collect.sh TAG-VARIANT ...
here=$(dirname "$0")
for run in "$@"; do
  src=/work/runs/onset-passes/$run
  dst=$here/runs/$run
  mkdir -p "$dst"
  cp "$src/bench_run.txt" "$dst/"
  for f in history.csv summary.json compress.log bench_segments.json; do cp "$src/np1/N50/$f" "$dst/"; done
done
