"""Checks of the pass-through PETSc options (``compress.petsc_options``).

* :func:`check_petsc_options` (before any work): under MPI (more than one rank) the
  options must not select a solver PETSc only has in serial: its own LU/Cholesky
  factorisation (``pc_factor_mat_solver_type petsc``) and its ILU/ICC on the global
  matrix. Those fail inside PETSc with an error per rank; here they are refused in one
  line with the parallel alternative.
* :func:`unused_options` (after a run): the options PETSc never read, i.e. misspelt,
  unknown or not used by the chosen solver (``PetscOptionsLeftGet``, reached through
  ctypes since petsc4py 3.18 does not wrap it). The runner reports them in the log, on
  the terminal and in summary.json.
"""

from __future__ import annotations

import ctypes
import glob
import os

from ..errors import ConfigError

# PETSc's own factorisations (no parallel implementation for MPIAIJ matrices).
SERIAL_FACTOR_PCS = ("lu", "cholesky", "ilu", "icc")
PARALLEL_FACTOR_PACKAGES = ("mumps", "superlu_dist", "mkl_cpardiso", "pastix", "strumpack")


def user_options(cfg) -> dict[str, str]:
    """The ``petsc_options`` entries as {name: value}."""
    out = {}
    for entry in cfg.petsc_options:
        key, *val = entry.split()
        out[key] = val[0] if val else ""
    return out


def check_petsc_options(cfg, ranks: int) -> None:
    """ConfigError for serial-only solver options when running on more than one rank."""
    if ranks <= 1:
        return
    from .config import resolve_auto
    from .solver import default_petsc_options

    # only the preconditioner matters here: "auto" keys resolve to gamg or particles for the
    # linear solver, neither a factorisation, so either set of auto values gives the same answer
    opts = default_petsc_options(resolve_auto(cfg, bed=False))
    pc, package = opts.get("pc_type"), opts.get("pc_factor_mat_solver_type")
    user = user_options(cfg)
    if pc in SERIAL_FACTOR_PCS and (package in (None, "", "petsc") or pc in ("ilu", "icc")) and \
            ("pc_type" in user or "pc_factor_mat_solver_type" in user):
        given = ", ".join(f"'{k} {v}'" for k, v in user.items() if k in ("pc_type", "pc_factor_mat_solver_type"))
        raise ConfigError(
            f"compress.petsc_options {given} select{'s' if len(given.split(',')) == 1 else ''} PETSc's serial "
            f"{pc.upper()} factorisation, which does not run on {ranks} MPI ranks; under mpirun use "
            "linear_solver = \"mumps\" without pc_factor_mat_solver_type (or with mumps/superlu_dist), or "
            "bjacobi with sub_pc_type ilu, or run serially")


def _libpetsc():
    from petsc4py import get_config

    conf = get_config()
    for pattern in ("lib/libpetsc*.so", "lib/libpetsc*.so.*", "lib/libpetsc*.dylib"):
        for path in sorted(glob.glob(os.path.join(conf["PETSC_DIR"], conf.get("PETSC_ARCH", ""), pattern))):
            return ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
    return None


def unused_options(prefix: str, names) -> list[str] | None:
    """Which of the options ``prefix + name`` PETSc never read (None if this cannot be found out)."""
    try:
        from petsc4py import PETSc

        lib = _libpetsc()
        if lib is None:
            return None
        int_t = ctypes.c_int64 if PETSc.IntType().itemsize == 8 else ctypes.c_int32
        n = int_t(0)
        keys = ctypes.POINTER(ctypes.c_char_p)()
        vals = ctypes.POINTER(ctypes.c_char_p)()
        if lib.PetscOptionsLeftGet(None, ctypes.byref(n), ctypes.byref(keys), ctypes.byref(vals)):
            return None
        left = {keys[i].decode() for i in range(n.value)}
        lib.PetscOptionsLeftRestore(None, ctypes.byref(n), ctypes.byref(keys), ctypes.byref(vals))
    except (OSError, AttributeError, ValueError):
        return None
    return [name for name in names if prefix + name in left]
