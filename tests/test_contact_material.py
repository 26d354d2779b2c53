"""numba Neo-Hookean / SVK stress and tangent: finite differences and the UFL model evaluated by DOLFINx."""

import numpy as np
import pytest
import ufl
from mpi4py import MPI

from fem_app.compress.contact.material_np import energy, first_piola
from fem_app.compress.materials import LAWS

LAWS_NP = ["neo_hookean", "svk"]


def _random_F(rng, scale=0.3):
    return np.eye(3) + scale * rng.standard_normal((3, 3))


@pytest.mark.parametrize("law", LAWS_NP)
def test_P_and_tangent_match_finite_differences(law):
    rng = np.random.default_rng(7)
    mu, lm = 384.6, 576.9
    for _ in range(5):
        F = _random_F(rng)
        while np.linalg.det(F) < 0.3:
            F = _random_F(rng)
        P, A = first_piola(F, mu, lm, law)
        eps = 1e-6
        P_fd = np.zeros((3, 3))
        A_fd = np.zeros((3, 3, 3, 3))
        for k in range(3):
            for L in range(3):
                dF = np.zeros((3, 3))
                dF[k, L] = eps
                P_fd[k, L] = (energy(F + dF, mu, lm, law) - energy(F - dF, mu, lm, law)) / (2 * eps)
                A_fd[:, :, k, L] = (first_piola(F + dF, mu, lm, law)[0] - first_piola(F - dF, mu, lm, law)[0]) / (
                    2 * eps
                )
        assert np.allclose(P, P_fd, rtol=1e-6, atol=1e-6 * mu)
        assert np.allclose(A, A_fd, rtol=1e-6, atol=1e-6 * mu)
        # major symmetry of a hyperelastic tangent
        assert np.allclose(A, A.transpose(2, 3, 0, 1), atol=1e-9 * mu)


def test_neo_hookean_rejects_inverted_elements():
    F = np.diag([1.0, 1.0, -0.5])
    P, A = first_piola(F, 1.0, 1.0, "neo_hookean")
    assert np.all(np.isnan(P)) and np.all(np.isnan(A))


@pytest.mark.parametrize("law", LAWS_NP)
def test_matches_ufl_model_on_a_mesh(law):
    """P and dP/dF of the UFL energy (fem_app.compress.materials) at cell midpoints equal the numba values."""
    from dolfinx import fem, mesh

    msh = mesh.create_unit_cube(MPI.COMM_SELF, 2, 2, 2)
    V = fem.VectorFunctionSpace(msh, ("Lagrange", 1))
    u = fem.Function(V)
    x = V.tabulate_dof_coordinates()
    rng = np.random.default_rng(2)
    u.x.array[:] = (0.15 * np.sin(3 * x[:, [1, 2, 0]]) + 0.02 * rng.standard_normal(x.shape)).ravel()
    mu, lm = 300.0, 450.0
    F = ufl.variable(ufl.Identity(3) + ufl.grad(u))
    P = ufl.diff(LAWS[law](F, mu, lm), F)
    A = ufl.diff(P, F)
    mid = np.array([[0.25, 0.25, 0.25]])
    cells = np.arange(msh.topology.index_map(3).size_local, dtype=np.int32)
    P_ufl = fem.Expression(P, mid).eval(cells).reshape(-1, 3, 3)
    A_ufl = fem.Expression(A, mid).eval(cells).reshape(-1, 3, 3, 3, 3)
    F_ufl = fem.Expression(F, mid).eval(cells).reshape(-1, 3, 3)
    for c in range(len(cells)):
        Pn, An = first_piola(F_ufl[c], mu, lm, law)
        assert np.allclose(Pn, P_ufl[c], rtol=1e-10, atol=1e-10 * mu)
        assert np.allclose(An, A_ufl[c], rtol=1e-10, atol=1e-10 * mu)
