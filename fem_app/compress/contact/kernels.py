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

from .material_np import NEO_HOOKEAN, neo_hookean_piola, stress_and_tangent

INACTIVE, STICK, SLIP = 0, 1, 2


@numba.njit(cache=True)
def contact_kernel(xa, gphi, phi, N, w0, yb, lam, n, dua, dub, mu, lmbda, gamma, fric, law, want_jac,
                   res, jac, out_p, out_g, out_state):
    """Residual (R) and Jacobian (K) blocks of every contact point (module docstring).

    Shapes: xa, gphi, dua (nq,4,3); phi (nq,4); N, n (nq,3); w0, mu, lmbda, gamma (nq,);
    yb, dub (nq,3,3); lam (nq,3). Outputs res (nq,21), jac (nq,21,21) (only if want_jac),
    out_p, out_g (nq,), out_state (nq,) in {INACTIVE, STICK, SLIP}. Points with p = 0 get
    zero res/jac (they are exactly zero there) without computing A.
    """
    nq = xa.shape[0]
    P = np.empty((3, 3))
    A = np.empty((3, 3, 3, 3))
    F = np.empty((3, 3))
    Jm = np.zeros((3, 21))
    B = np.zeros((3, 21))
    eye = np.eye(3)
    x = np.empty(3)
    y = np.empty(3)
    du = np.empty(3)
    T = np.empty(3)
    G = np.empty((3, 3))
    for q in range(nq):
        # allocation-free up to the activity test: most candidate points are inactive
        for i in range(3):
            for jj in range(3):
                s = 0.0
                for a in range(4):
                    s += xa[q, a, i] * gphi[q, a, jj]
                F[i, jj] = s
        for i in range(3):
            xi = 0.0
            di = 0.0
            for a in range(4):
                xi += phi[q, a] * xa[q, a, i]
                di += phi[q, a] * dua[q, a, i]
            yi = 0.0
            for j in range(3):
                yi += lam[q, j] * yb[q, j, i]
                di -= lam[q, j] * dub[q, j, i]
            x[i] = xi
            y[i] = yi
            du[i] = di
        nq_ = n[q]
        g = 0.0
        for i in range(3):
            g += (y[i] - x[i]) * nq_[i]
        out_g[q] = g
        if law == NEO_HOOKEAN:
            neo_hookean_piola(F, mu[q], lmbda[q], P, G)  # G: scratch for F^-1
        else:
            stress_and_tangent(F, mu[q], lmbda[q], law, P, A, False)
        Tn = 0.0
        for i in range(3):
            Ti = 0.0
            for jj in range(3):
                Ti += P[i, jj] * N[q, jj]
            T[i] = Ti
            Tn += Ti * nq_[i]
        ptrial = -Tn - gamma[q] * g
        if not ptrial > 0.0:  # inactive (or NaN from an inverted cell: no contact force)
            res[q, :] = 0.0
            if want_jac:
                jac[q, :, :] = 0.0
            out_p[q] = 0.0
            out_state[q] = INACTIVE
            continue
        if want_jac:
            stress_and_tangent(F, mu[q], lmbda[q], law, P, A, True)
        p = ptrial
        Jm[:, :] = 0.0
        for i in range(3):
            for a in range(4):
                Jm[i, 3 * a + i] = phi[q, a]
            for j in range(3):
                Jm[i, 12 + 3 * j + i] = -lam[q, j]
        if want_jac:
            # B[:, 3a + k] = DT[e_k phi_a] = A[i, J, k, L] N_J grad phi_a,L
            B[:, :] = 0.0
            for a in range(4):
                for i in range(3):
                    for k in range(3):
                        s = 0.0
                        for jj in range(3):
                            for ll in range(3):
                                s += A[i, jj, k, ll] * N[q, jj] * gphi[q, a, ll]
                        B[i, 3 * a + k] = s
        Pt = eye - np.outer(nq_, nq_)
        Lam = p * nq_
        if want_jac:
            dp = gamma[q] * (nq_ @ Jm) - nq_ @ B
            dLam = np.outer(nq_, dp)
        state = STICK
        if fric > 0.0:
            qv = Pt @ (gamma[q] * du - T)
            qn = np.sqrt(qv @ qv)
            fp = fric * p
            if want_jac:
                dq = Pt @ (gamma[q] * Jm - B)
            if qn <= fp:
                Lam += qv
                if want_jac:
                    dLam += dq
            else:
                state = SLIP
                qh = qv / qn
                Lam += fp * qh
                if want_jac:
                    dLam += (fp / qn) * ((eye - np.outer(qh, qh)) @ dq) + fric * np.outer(qh, dp)
        wq = 0.5 * w0[q]
        res[q, :] = wq * (Jm.T @ Lam)
        if want_jac:
            jac[q, :, :] = wq * (Jm.T @ dLam)
        out_p[q] = p
        out_state[q] = state
