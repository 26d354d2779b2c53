"""fem_app: compression of packed particle beds with DOLFINx.

The package mirrors the pipeline: :mod:`fem_app.pack` (random packings of
triaxial ellipsoids), :mod:`fem_app.mesh` (multi-body tetrahedral meshes),
:mod:`fem_app.compress` (hyperelastic compression with contact) and
:mod:`fem_app.study` (jamming, sweeps, design checks). Stages exchange data
only through documented files and small dataclasses.
"""

import os as _os

__version__ = "0.1.0"

# A serial run (no mpirun) is an MPI singleton: by default OpenMPI 4 starts an `orted` daemon
# for it at MPI_Init, a second process whose start-up can fail or stall on a loaded machine.
# Isolated singletons need no daemon; under mpirun the setting is ignored. Set before mpi4py
# is imported (the CLI imports this package first); an explicit user setting wins.
_os.environ.setdefault("OMPI_MCA_ess_singleton_isolated", "1")
