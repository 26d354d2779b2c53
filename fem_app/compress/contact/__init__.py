"""Contact of the compress stage: the particles against the rigid walls and against each other.

Rigid planes (container walls, bottom, moving plate), in UFL:

- :mod:`.walls`: one-sided Nitsche contact with Coulomb friction on a rigid plane (gap
  g = (x - x_w) . m, pressure p = [-T.n - gamma g]_+, the friction return map), its
  Jacobian by ``ufl.derivative``.

Particle pairs (unbiased Nitsche with Coulomb friction, P1), in numpy/numba and petsc4py:

- :mod:`.surface`: the contact facets of each body, quadrature, corner normals;
- :mod:`.search`: body pairs, candidate facets, closest point on a triangle (the
  projection y, lambda, n and the gap g = (y - x) . n);
- :mod:`.lists`: candidate lists kept across searches, and the bounds that say they still hold;
- :mod:`.material_np`: the Piola stress P(F) and tangent A(F) the kernels need;
- :mod:`.kernels`: per-point residual and Jacobian blocks (pressure, friction, jump);
- :mod:`.assembly`: the matrix pattern of the couplings and block insertion;
- :mod:`.exchange`: the surface facets a rank needs from other ranks (MPI);
- :mod:`.particle_contact`: :class:`ParticleContact`, which ties them together and plugs
  into the Newton solver of the compress stage (it is a solver Contribution itself).

The formulas are in each module's docstring and in docs/theory.md.
"""

from .particle_contact import ParticleContact, SearchReport

__all__ = ["ParticleContact", "SearchReport"]
