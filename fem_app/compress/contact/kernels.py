"""Unbiased Nitsche (theta = 0) particle-particle contact with Coulomb friction: per-point kernels.

A contact quadrature point X on the surface of body b, in cell c (4 P1 nodes a = 0..3,
basis values phi_a(X), reference gradients grad phi_a), is paired by the search with a
point Y on a triangle of another body (3 nodes j, barycentrics lambda_j). With the
projection (triangle, lambda, n) frozen, the kernels evaluate (Mlika, Renard & Chouly,
CMAME 2017, unbiased variant; Chouly, Hild & Renard, Math. Comp. 2015, theta = 0):

    x = sum_a phi_a x_a,   y = sum_j lambda_j y_j,   g = (y - x) . n               (gap)
    F = sum_a x_a (x) grad phi_a,  T = P(F) N,  DT[w] = A(F) : (sum_a w_a (x) grad phi_a) N
    [w] = sum_a phi_a w_a - sum_j lambda_j w_j                                      (jump)
    p = [ -T.n - gamma g ]_+ ,  gamma = gamma0 E / h                                 (pressure)
    s = (I - n n) [Delta u],  q = gamma s - (I - n n) T                              (slip, trial)
    tau = q if |q| <= f p (stick) else f p q/|q| (slip),   Lambda = p n + tau

    residual  r(v)   = 1/2 Lambda . [v] w0                                           (R)
    Jacobian  K(w,v) = 1/2 (dp[w] n + dtau[w]) . [v] w0                               (K)
    dp[w]   = H (gamma n.[w] - n.DT[w])          (H = 1 when -T.n - gamma g > 0)
    dq[w]   = (I - n n)(gamma [w] - DT[w])
    dtau[w] = dq (stick), (f p/|q|)(I - qh qh) dq + f qh dp (slip), 0 (p = 0)

w0 is the reference quadrature weight (dGamma_0). The 1/2 is the unbiased weight: the
search runs from both bodies, so each pair of surfaces is integrated twice. The 21
local dofs are the 4 cell nodes (x3) followed by the 3 opposite nodes (x3). K is the
exact derivative of r for the frozen projection.
"""

from __future__ import annotations

import numba
import numpy as np

from .material_np import stress_and_tangent

INACTIVE, STICK, SLIP = 0, 1, 2


@numba.njit(cache=True)
def contact_kernel(xa, gphi, phi, N, w0, yb, lam, n, dua, dub, mu, lmbda, gamma, fric, law, want_jac,
                   res, jac, out_p, out_g, out_state):
    """Residual (R) and Jacobian (K) blocks of every contact point (module docstring).

    Shapes: xa, gphi, dua (nq,4,3); phi (nq,4); N, n (nq,3); w0, mu, lmbda, gamma (nq,);
    yb, dub (nq,3,3); lam (nq,3). Outputs res (nq,21), jac (nq,21,21), out_p, out_g (nq,),
    out_state (nq,) in {INACTIVE, STICK, SLIP}.
    """
    nq = xa.shape[0]
    P = np.empty((3, 3))
    A = np.empty((3, 3, 3, 3))
    F = np.empty((3, 3))
    Jm = np.zeros((3, 21))
    B = np.zeros((3, 21))
    for q in range(nq):
        # deformation gradient, traction and its derivative
        for i in range(3):
            for jj in range(3):
                s = 0.0
                for a in range(4):
                    s += xa[q, a, i] * gphi[q, a, jj]
                F[i, jj] = s
        stress_and_tangent(F, mu[q], lmbda[q], law, P, A)
        T = P @ N[q]
        # AN[i, k, L] = A[i, J, k, L] N_J
        B[:, :] = 0.0
        for a in range(4):
            for i in range(3):
                for k in range(3):
                    s = 0.0
                    for jj in range(3):
                        for ll in range(3):
                            s += A[i, jj, k, ll] * N[q, jj] * gphi[q, a, ll]
                    B[i, 3 * a + k] = s
        Jm[:, :] = 0.0
        for i in range(3):
            for a in range(4):
                Jm[i, 3 * a + i] = phi[q, a]
            for j in range(3):
                Jm[i, 12 + 3 * j + i] = -lam[q, j]
        # gap and pressure
        x = np.zeros(3)
        y = np.zeros(3)
        du = np.zeros(3)
        for a in range(4):
            x += phi[q, a] * xa[q, a]
            du += phi[q, a] * dua[q, a]
        for j in range(3):
            y += lam[q, j] * yb[q, j]
            du -= lam[q, j] * dub[q, j]
        nq_ = n[q]
        g = (y - x) @ nq_
        Tn = T @ nq_
        ptrial = -Tn - gamma[q] * g
        p = ptrial if ptrial > 0.0 else 0.0
        H = 1.0 if ptrial > 0.0 else 0.0
        Pt = np.eye(3) - np.outer(nq_, nq_)
        dp = H * (gamma[q] * (nq_ @ Jm) - nq_ @ B)
        Lam = p * nq_
        dLam = np.outer(nq_, dp)
        state = STICK if p > 0.0 else INACTIVE
        if fric > 0.0 and p > 0.0:
            qv = Pt @ (gamma[q] * du - T)
            dq = Pt @ (gamma[q] * Jm - B)
            qn = np.sqrt(qv @ qv)
            fp = fric * p
            if qn <= fp:
                Lam += qv
                dLam += dq
            else:
                state = SLIP
                qh = qv / qn
                Lam += fp * qh
                dLam += (fp / qn) * ((np.eye(3) - np.outer(qh, qh)) @ dq) + fric * np.outer(qh, dp)
        wq = 0.5 * w0[q]
        res[q, :] = wq * (Jm.T @ Lam)
        if want_jac:
            jac[q, :, :] = wq * (Jm.T @ dLam)
        out_p[q] = p
        out_g[q] = g
        out_state[q] = state
