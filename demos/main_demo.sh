#!/usr/bin/env bash
# Main demo: the paper's protocol in miniature (demos/main_demo.toml): 50 Table-2 ellipsoids packed
# at volume fraction 0.25 -> DEM compaction to jamming (precompact) -> mesh -> FEM compression with
# friction 0.1 to a nominal 0.70 -> plots. About 9 minutes on an idle 2-core machine.
# Outputs in demos/out/main_demo/: packing.csv/.vtu, precompact/ (the DEM's packing, history,
# summary, precompact.pvd), mesh.msh/.json/.xdmf, history.csv, fields.xdmf (+ .h5; open in
# ParaView), summary.json, compress.log, plate_force.png (plate pressure / E vs volume fraction) and
# protocol.png (the DEM's and the FEM's pressures over the whole protocol, with both jamming
# fractions). Re-running with --resume continues a stopped run.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="$here/out/main_demo"
mkdir -p "$out"
export OMP_NUM_THREADS=1
"$here/../.venv/bin/fem-app" run "$here/main_demo.toml" -o "$out" "$@"
echo "demo outputs in $out (plots: $out/protocol.png, $out/plate_force.png)"
