#!/usr/bin/env bash
# Paper-scale study (see demos/paper_study.toml): 60 DEM compactions of 500 particles (minutes each),
# then 2 FEM compressions to 0.70 (hours each).
# Resumable: stop it at any time and run it again; finished runs are skipped.
# Results: demos/out/paper_study/ (index.csv, settings.csv, curves.csv, report/report.html).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mpirun -n "${NP:-2}" "$here/../.venv/bin/fem-app" study sweep "$here/paper_study.toml"
"$here/../.venv/bin/fem-app" study report "$here/out/paper_study"
echo "open $here/out/paper_study/report/report.html"
