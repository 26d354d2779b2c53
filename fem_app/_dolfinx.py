"""Every DOLFINx call whose signature differs between DOLFINx versions.

Written for DOLFINx 0.5.2 (Debian 12). A port to a newer DOLFINx should only
need to touch this module. Other modules import dolfinx for stable API
(``fem.Function``, ``fem.form``, UFL) but go through these helpers for anything
version specific: raw ``dolfinx.cpp`` calls (which need ``mesh._mesh`` in 0.5.x),
mesh creation from arrays, gmsh conversion, interpolation points, XDMF and
PETSc matrix creation from sparsity patterns.

Known 0.5.2 facts relied on here (see shared notes): ``gmshio.read_from_msh`` is
broken (we merge the file into gmsh and call ``model_to_mesh``);
``FiniteElement.interpolation_points`` is a method; ``VectorFunctionSpace``
takes ``(mesh, ("Lagrange", 1))``.
"""

from __future__ import annotations

import dolfinx
import dolfinx.cpp
import dolfinx.mesh
import numpy as np

DOLFINX_VERSION = dolfinx.__version__


def cpp_mesh(msh):
    """The C++ mesh object that ``dolfinx.cpp`` functions expect (``msh._mesh`` in 0.5.x)."""
    return getattr(msh, "_mesh", msh)


def interpolation_points(V):
    """Reference interpolation points of a function space's element."""
    ip = V.element.interpolation_points
    return ip() if callable(ip) else ip
