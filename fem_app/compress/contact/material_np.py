"""First Piola stress P(F) and its derivative dP/dF in numba, for P1 cells (F constant per cell).

Same energies as :mod:`fem_app.compress.materials` (the UFL model), with
F^-T = G, J = det F and Lame parameters (mu, lambda):

* Compressible Neo-Hookean, psi = mu/2 (tr C - 3) - mu ln J + lambda/2 (ln J)^2:
      P_iJ      = mu F_iJ + (lambda ln J - mu) G_iJ                              (NH-P)
      dP_iJ/dF_kL = mu d_ik d_JL + lambda G_kL G_iJ - (lambda ln J - mu) G_iL G_kJ (NH-A)
  (using d ln J / dF = G and dG_iJ/dF_kL = -G_iL G_kJ).
* Saint Venant-Kirchhoff, psi = lambda/2 (tr E)^2 + mu tr(E^2), E = (F^T F - I)/2:
      S = lambda tr(E) I + 2 mu E,  P = F S                                       (SVK-P)
      dP_iJ/dF_kL = d_ik S_LJ + lambda F_iJ F_kL + mu (F_iL F_kJ + (F F^T)_ik d_JL)  (SVK-A)

``A[i, J, k, L] = dP_iJ / dF_kL`` (the first elasticity tensor, 81 values).
"""

from __future__ import annotations

import numba
import numpy as np

NEO_HOOKEAN = 0
SVK = 1
LAW_CODES = {"neo_hookean": NEO_HOOKEAN, "svk": SVK}


@numba.njit(cache=True)
def _inv3_into(F, inv):
    """inv = F^-1 (3x3, in place); returns J = det F (inv is left untouched when J == 0)."""
    a, b, c = F[0, 0], F[0, 1], F[0, 2]
    d, e, f = F[1, 0], F[1, 1], F[1, 2]
    g, h, i = F[2, 0], F[2, 1], F[2, 2]
    J = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if J == 0.0:
        return J
    inv[0, 0] = (e * i - f * h) / J
    inv[0, 1] = (c * h - b * i) / J
    inv[0, 2] = (b * f - c * e) / J
    inv[1, 0] = (f * g - d * i) / J
    inv[1, 1] = (a * i - c * g) / J
    inv[1, 2] = (c * d - a * f) / J
    inv[2, 0] = (d * h - e * g) / J
    inv[2, 1] = (b * g - a * h) / J
    inv[2, 2] = (a * e - b * d) / J
    return J


@numba.njit(cache=True)
def neo_hookean_piola(F, mu, lmbda, P, Finv):
    """P (3,3) of the Neo-Hookean law (NH-P) without allocating; Finv receives F^-1.

    Returns det F; P is NaN for det F <= 0 (as in :func:`stress_and_tangent`).
    """
    J = _inv3_into(F, Finv)
    if not J > 0.0:
        P[:, :] = np.nan
        return J
    k = lmbda * np.log(J) - mu
    for r in range(3):
        for s in range(3):
            P[r, s] = mu * F[r, s] + k * Finv[s, r]
    return J


@numba.njit(cache=True)
def stress_and_tangent(F, mu, lmbda, law, P, A, want_A=True):
    """Fill P (3,3) and, if ``want_A``, A (3,3,3,3) for F (equations NH-P/NH-A or SVK-P/SVK-A).

    Returns det F. For Neo-Hookean with det F <= 0 the energy is undefined: P and A are set
    to NaN so the caller's Newton step is rejected.
    """
    if law == NEO_HOOKEAN:
        Finv = np.empty((3, 3))
        J = _inv3_into(F, Finv)
        if J <= 0.0:
            P[:, :] = np.nan
            A[:, :, :, :] = np.nan
            return J
        lnJ = np.log(J)
        c = lmbda * lnJ - mu
        for i in range(3):
            for jj in range(3):
                P[i, jj] = mu * F[i, jj] + c * Finv[jj, i]
        if not want_A:
            return J
        for i in range(3):
            for jj in range(3):
                for k in range(3):
                    for ll in range(3):
                        v = lmbda * Finv[ll, k] * Finv[jj, i] - c * Finv[ll, i] * Finv[jj, k]
                        if i == k and jj == ll:
                            v += mu
                        A[i, jj, k, ll] = v
        return J
    # Saint Venant-Kirchhoff
    C = F.T @ F
    E = 0.5 * (C - np.eye(3))
    trE = E[0, 0] + E[1, 1] + E[2, 2]
    S = 2.0 * mu * E
    for i in range(3):
        S[i, i] += lmbda * trE
    P[:, :] = F @ S
    J = F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]) - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0]) + F[
        0, 2
    ] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0])
    if not want_A:
        return J
    B = F @ F.T
    for i in range(3):
        for jj in range(3):
            for k in range(3):
                for ll in range(3):
                    v = lmbda * F[i, jj] * F[k, ll] + mu * F[i, ll] * F[k, jj]
                    if i == k:
                        v += S[ll, jj]
                    if jj == ll:
                        v += mu * B[i, k]
                    A[i, jj, k, ll] = v
    return J


def first_piola(F, mu: float, lmbda: float, law: str = "neo_hookean"):
    """(P, A) for one deformation gradient, as numpy arrays (convenience wrapper, tests)."""
    P = np.empty((3, 3))
    A = np.empty((3, 3, 3, 3))
    stress_and_tangent(np.ascontiguousarray(F, dtype=float), float(mu), float(lmbda), LAW_CODES[law], P, A)
    return P, A


def energy(F, mu: float, lmbda: float, law: str = "neo_hookean") -> float:
    """Strain-energy density psi(F) (module docstring), for finite-difference checks."""
    F = np.asarray(F, float)
    if law == "neo_hookean":
        J = np.linalg.det(F)
        return mu / 2 * (np.trace(F.T @ F) - 3) - mu * np.log(J) + lmbda / 2 * np.log(J) ** 2
    E = 0.5 * (F.T @ F - np.eye(3))
    return lmbda / 2 * np.trace(E) ** 2 + mu * np.sum(E * E)
