"""The pack stage: random, non-overlapping triaxial ellipsoids in a box.

Modules: :mod:`geometry` (rotations, shape matrices, extreme points),
:mod:`overlap` (Perram-Wertheim contact function, candidate pairs),
:mod:`relax` (overlap removal by rigid-body collisions), :mod:`population`
(sizes and shapes), :mod:`placement` (unbiased random centres and orientations),
:mod:`packing` (the Packing dataclass and its CSV/VTK files), :mod:`afm`
(semi-axes from AFM measurements), :mod:`generate` (the whole stage).
"""
