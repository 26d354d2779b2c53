#!/usr/bin/env bash
# Main demo: the whole pipeline (pack -> mesh -> compress) on a 50-particle bed of Table-2
# ellipsoids with friction 0.1, from its initial packing past jamming (demos/main_demo.toml).
# Outputs in demos/out/main_demo/: packing.csv/.vtu, mesh.msh/.json/.xdmf, history.csv,
# fields.xdmf (+ .h5; open in ParaView), summary.json, compress.log and plate_force.png
# (plate pressure / E vs volume fraction). Re-running with --resume continues a stopped run.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="$here/out/main_demo"
mkdir -p "$out"
export OMP_NUM_THREADS=1
"$here/../.venv/bin/fem-app" run "$here/main_demo.toml" -o "$out" "$@"
echo "demo outputs in $out (plot: $out/plate_force.png)"
