#!/usr/bin/env bash
# The whole test suite: serial pytest, then the MPI tests under mpirun -n 2.
# Extra arguments go to both pytest runs (e.g. -x, -k pattern).
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$here/.venv/bin/python"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 MPLBACKEND=Agg
# serial runs as isolated MPI singletons (no orted daemon per process; see fem_app/__init__.py)
export OMPI_MCA_ess_singleton_isolated=1
cd "$here"
echo "== serial tests"
"$py" -m pytest -q "$@" tests
serial=$?
echo "== MPI tests (mpirun -n 2)"
mpirun -n 2 --oversubscribe "$py" -m pytest -q -p no:cacheprovider --with-mpi -m "mpi and not slow" "$@" tests
parallel=$?
# pytest exits 5 when no test was collected: not a failure of the MPI stage.
[ $parallel -eq 5 ] && parallel=0
if [ $serial -ne 0 ] || [ $parallel -ne 0 ]; then
  echo "tests FAILED (serial exit $serial, mpi exit $parallel)"; exit 1
fi
echo "tests passed"
