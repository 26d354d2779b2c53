#!/usr/bin/env bash
# Main demo: the pipeline stages that exist so far, on the paper's default case.
#  1. pack 500 Table-2 ellipsoids in the 1 x 1 x 2 box (volume fraction 0.25)
#  2. (once the mesh stage has landed) mesh them
# Outputs go to demos/out/; open demos/out/packing.vtu in ParaView (colour by particle_id).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="$here/out"
mkdir -p "$out"
fem=("$here/../.venv/bin/fem-app")
"${fem[@]}" pack -o "$out/packing.csv" --count 500 --seed 1
if "${fem[@]}" mesh --help >/dev/null 2>&1; then
  "${fem[@]}" mesh "$out/packing.csv" -o "$out/packing.msh"
fi
echo "demo outputs in $out"
