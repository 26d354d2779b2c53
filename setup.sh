#!/usr/bin/env bash
# Set up fem_app from scratch on Debian 12 (idempotent, no prompts), then
# optionally run something:
#   bash setup.sh            set up only
#   bash setup.sh demo       set up, then run the main demo (demos/main_demo.sh)
#   bash setup.sh test       set up, then run the whole test suite (serial + mpirun -n 2)
# Steps: (1) Debian packages via apt-get (root, or sudo), only those missing;
# (2) a virtual environment .venv made from Debian's /usr/bin/python3 with
# --system-site-packages; (3) this project installed editable into it with
# --no-deps, so pip never replaces Debian's numpy, scipy, petsc4py or mpi4py.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"

packages=(
  python3 python3-venv python3-pip python3-setuptools python3-wheel
  python3-dolfinx python3-petsc4py python3-mpi4py python3-gmsh python3-meshio
  python3-numpy python3-scipy python3-numba python3-matplotlib python3-h5py
  python3-pytest python3-pytest-mpi openmpi-bin build-essential
  python3-paraview
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  if [ "$(id -u)" -eq 0 ]; then sudo=""; elif command -v sudo >/dev/null; then sudo="sudo"; else
    echo "setup: error: need root (or sudo) to apt-get install: ${missing[*]}" >&2; exit 2; fi
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -q
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv from /usr/bin/python3 (--system-site-packages)"
  /usr/bin/python3 -m venv --system-site-packages "$venv"
fi
if ! "$venv/bin/python" -c "import fem_app, sys; sys.exit(0 if fem_app.__file__.startswith('$here/') else 1)" 2>/dev/null \
   || [ ! -x "$venv/bin/fem-app" ]; then
  echo "setup: installing fem_app (editable, --no-deps) into $venv"
  "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e "$here"
fi
"$venv/bin/python" - <<'PY'
import numpy, scipy, dolfinx, gmsh, mpi4py, petsc4py, numba, matplotlib
for m in (numpy, scipy):
    assert m.__file__.startswith("/usr/lib/python3/dist-packages"), f"{m.__name__} is not Debian's: {m.__file__}"
PY

# OpenMPI refuses to run as root unless told; tests and demos use mpirun.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export PATH="$venv/bin:$PATH"

# Compile the numba kernels of the pack and precompact stages once, into their on-disk caches
# (fem_app/*/__pycache__): minutes on a fresh machine, which a user's first run would otherwise
# spend silent; a second set-up finds the caches and takes a few seconds.
warm="$(mktemp -d)"
printf '[pack]\ncount = 8\nshape = "sphere"\nvolume_fraction = 0.2\nbox = [0.3, 0.3, 0.6]\nseed = 1\n[precompact]\nframes_every = 0\n[run]\nstop_after = "precompact"\nplot = false\n' > "$warm/warm.toml"
echo "setup: compiling the numba kernels (once per installation)"
t0=$SECONDS
OMP_NUM_THREADS=1 "$venv/bin/fem-app" run "$warm/warm.toml" -o "$warm/out" -q >/dev/null
rm -rf "$warm"
echo "setup: kernels ready ($((SECONDS - t0)) s)"

case "${1:-}" in
  "") echo "setup: done. Activate with: source .venv/bin/activate" ;;
  demo) shift; exec bash "$here/demos/main_demo.sh" "$@" ;;
  test) shift; exec bash "$here/scripts/run_tests.sh" "$@" ;;
  *) echo "setup: error: unknown action '$1' (use: demo, test, or nothing)" >&2; exit 2 ;;
esac
