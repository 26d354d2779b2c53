"""fem_app: compression of packed particle beds with DOLFINx.

The package mirrors the pipeline: :mod:`fem_app.pack` (random packings of
triaxial ellipsoids), :mod:`fem_app.mesh` (multi-body tetrahedral meshes),
:mod:`fem_app.compress` (hyperelastic compression with contact) and
:mod:`fem_app.study` (jamming, sweeps, design checks). Stages exchange data
only through documented files and small dataclasses.
"""

__version__ = "0.1.0"
