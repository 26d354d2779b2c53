"""The jamming fraction of a compression run: onset of the steep rise of the plate pressure.

The paper (Yi, Wang and Sastry 2006, section 3.2) reads the "jamming fraction" off the
"sudden increase of the reactive force" on the plate. We make this a reproducible criterion on
the normalised plate pressure P(phi) = F_plate / (Lx Ly E) against the volume fraction phi:

1. Order the history by phi; smooth P with a running median of ``window`` points (shrinking at
   the ends). A median removes isolated spikes and the force oscillations of frictionless runs
   without shifting a monotone rise.
2. Pre-jamming level: over the first ``baseline_fraction`` of the phi range, the baseline
   b = median(P) and the noise s = 1.4826 MAD(P) (the standard deviation for Gaussian noise).
   The excess pressure is e(phi) = P_smooth(phi) - b.
3. Rising branch: the lowest trustworthy excess is L_0 = ``threshold`` * max(s, ``noise_floor``
   * max e); phi_0 = the persistent crossing of L_0 (the phi after which e stays above L_0 to
   the end of the run, interpolated log-linearly where e > 0). The persistent envelope
   e*(phi) = min over phi' >= phi of e(phi') is taken at the steps where L_0 <= e* <=
   min(L_0 10^``decades``, max e / 2) (widened to max e / 2 when that leaves fewer than
   ``min_fit_points`` steps).
4. Extrapolate to zero excess: near jamming the pressure of packed elastic bodies rises as a
   power of the overcompression, e = C (phi - phi_J)^beta (beta = 3/2 for Hertzian contacts;
   O'Hern et al., Phys. Rev. E 68, 011306, 2003), i.e. phi = phi_J + (e / C)^(1/beta).
   For each beta of a grid over [``beta_min``, ``beta_max``] this is linear in
   (phi_J, C^(-1/beta)); the beta with the least squared residual over the branch points gives
   phi_J, which is clipped to [first phi, phi_0].

The reported uncertainty is the quadrature sum of (a) the half range of phi_J over the
criterion variants threshold x {1/2, 1, 2} and window + {0, 2, 4} (threshold sensitivity),
(b) the standard error of phi_J in the fit (including its spread over the exponents beta
that fit about as well), and (c) the sampling resolution
Delta phi / sqrt(12) (Delta phi: median step of phi near the onset).

Cross-check: when the history has a ``coordination_number`` column, phi_Z is the persistent
crossing of the smoothed mean coordination number over ``coordination_threshold`` (default 4,
the isostatic coordination of frictional spheres, the lowest of any rigid packing of spheres);
the result states phi_Z and whether |phi_Z - phi_J| <= max(3 sigma, ``coordination_tolerance``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..config import require
from ..errors import InfeasibleError
from .history import Run


class JammingNotFound(InfeasibleError):
    """The pressure never rises clearly above its pre-jamming level."""


@dataclasses.dataclass(frozen=True)
class JammingCriterion:
    """Parameters of the jamming criterion (the keys of ``[study.jamming]``)."""

    window: int = 5
    baseline_fraction: float = 0.25
    threshold: float = 5.0
    noise_floor: float = 1e-4
    min_fit_points: int = 12
    decades: float = 2.0
    beta_min: float = 1.0
    beta_max: float = 3.0
    coordination_threshold: float = 4.0
    coordination_tolerance: float = 0.02

    def validate(self) -> None:
        s = "study.jamming"
        require(self.window >= 1 and self.window % 2 == 1, f"{s}.window", "must be an odd number >= 1")
        require(0 < self.baseline_fraction < 1, f"{s}.baseline_fraction", "must lie in (0, 1)")
        require(self.threshold > 0, f"{s}.threshold", "must be > 0")
        require(0 < self.noise_floor < 1, f"{s}.noise_floor", "must lie in (0, 1)")
        require(self.min_fit_points >= 3, f"{s}.min_fit_points", "must be >= 3")
        require(self.decades > 0, f"{s}.decades", "must be > 0")
        require(0 < self.beta_min <= self.beta_max, f"{s}.beta_min", "need 0 < beta_min <= beta_max")
        require(self.coordination_threshold > 0, f"{s}.coordination_threshold", "must be > 0")
        require(self.coordination_tolerance >= 0, f"{s}.coordination_tolerance", "must be >= 0")


@dataclasses.dataclass(frozen=True)
class JammingResult:
    """The jamming fraction phi_J with its uncertainty and the evidence behind it."""

    fraction: float
    uncertainty: float
    exponent: float
    first_crossing: float
    baseline: float
    noise: float
    fit_excess: np.ndarray       # the rising-branch points used in the fit: excess pressure e*
    fit_fractions: np.ndarray    # ... and their volume fractions
    variants: tuple[float, ...]
    coordination_fraction: float | None = None
    coordination_consistent: bool | None = None

    def describe(self) -> str:
        text = (f"jamming fraction {self.fraction:.4f} +- {self.uncertainty:.4f} "
                f"(pressure rise exponent {self.exponent:.2f}, first clear rise at {self.first_crossing:.4f})")
        if self.coordination_fraction is not None:
            verdict = "consistent" if self.coordination_consistent else "NOT consistent"
            text += f"; coordination-number onset {self.coordination_fraction:.4f} ({verdict})"
        return text


def running_median(y: np.ndarray, window: int) -> np.ndarray:
    """Centred running median over ``window`` points; the window shrinks symmetrically at the ends."""
    y = np.asarray(y, dtype=float)
    n = len(y)
    h = window // 2
    if h == 0 or n < 3:
        return y.copy()
    out = np.empty(n)
    padded = np.concatenate([np.full(h, np.nan), y, np.full(h, np.nan)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * h + 1)
    # symmetric shrink at the ends: point i uses min(i, n-1-i, h) neighbours each side
    for r in range(h):
        out[r] = np.median(y[: 2 * r + 1])
        out[n - 1 - r] = np.median(y[n - 1 - 2 * r:])
    if n > 2 * h:
        out[h: n - h] = np.median(windows[h: n - h], axis=1)
    return out


def persistent_crossing(x: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """The x after which y stays above ``level`` to the end (None if y ends at or below it).

    Between the last point at or below the level and the next one, x is interpolated
    log-linearly in y when both values are positive, linearly otherwise.
    """
    below = np.flatnonzero(y <= level)
    if len(below) == 0:
        return float(x[0])
    i = int(below[-1])
    if i == len(y) - 1:
        return None
    y0, y1 = y[i], y[i + 1]
    if y0 > 0:
        w = (math.log(level) - math.log(y0)) / (math.log(y1) - math.log(y0))
    else:
        w = (level - y0) / (y1 - y0)
    return float(x[i] + w * (x[i + 1] - x[i]))


def _fit_onset(levels: np.ndarray, crossings: np.ndarray, betas: np.ndarray) -> tuple[float, float, float]:
    """Least-squares phi_k = phi_J + c e_k^(1/beta) over the beta grid: (phi_J, beta, standard error).

    The standard error combines the error of phi_J at the best beta (residual variance
    SSE/(n-3)) with the half range of phi_J over the betas whose SSE stays within
    SSE_min (1 + 1/(n-3)) (a profile over the exponent, Delta chi^2 = 1).
    """
    n = len(levels)
    dof = max(n - 3, 1)
    scale = levels / levels[0]
    fits = []
    for beta in betas:
        A = np.column_stack([np.ones(n), scale ** (1.0 / beta)])
        coef, *_ = np.linalg.lstsq(A, crossings, rcond=None)
        if coef[1] < 0:
            continue
        res = crossings - A @ coef
        sse = float(res @ res)
        cov = np.linalg.pinv(A.T @ A) * sse / dof
        fits.append((sse, float(coef[0]), float(beta), float(math.sqrt(max(cov[0, 0], 0.0)))))
    if not fits:
        # crossings not increasing with level (a flat or noisy rise): no extrapolation
        return float(crossings[0]), math.nan, float(np.ptp(crossings))
    sse_min, phi, beta, se = min(fits)
    accepted = [f[1] for f in fits if f[0] <= sse_min * (1.0 + 1.0 / dof) + 1e-30]
    profile = 0.5 * (max(accepted) - min(accepted))
    return phi, beta, math.hypot(se, profile)


def _onset(vf: np.ndarray, p: np.ndarray, crit: JammingCriterion, window: int, threshold: float):
    smooth = running_median(p, window)
    span = vf[-1] - vf[0]
    base = vf <= vf[0] + crit.baseline_fraction * span
    if base.sum() < 3:
        base = np.zeros(len(vf), bool)
        base[: min(3, len(vf))] = True
    b = float(np.median(p[base]))
    s = float(1.4826 * np.median(np.abs(p[base] - b)))
    excess = smooth - b
    peak = float(excess.max())
    if not peak > 0:
        raise JammingNotFound("the plate pressure never rises above its pre-jamming level; compress further")
    low = threshold * max(s, crit.noise_floor * peak)
    top = min(low * 10.0 ** crit.decades, 0.5 * peak)
    if top <= 2.0 * low:
        raise JammingNotFound(
            f"the plate pressure rises only to {peak:.3g} E above its pre-jamming level {b:.3g} E "
            f"(noise {s:.3g} E), not clearly past jamming; compress further"
        )
    first = persistent_crossing(vf, excess, low)
    if first is None:
        raise JammingNotFound("the plate pressure falls back to its pre-jamming level at the end of the run; compress further")
    if first <= vf[0] + crit.baseline_fraction * span * 0.5:
        raise JammingNotFound(
            f"the pressure rises already at volume fraction {first:.4f}, inside the pre-jamming window; "
            "start the compression from a looser packing or lower baseline_fraction"
        )
    # the persistent envelope: the lowest excess from each step to the end of the run
    envelope = np.minimum.accumulate(excess[::-1])[::-1]
    sel = (envelope >= low) & (envelope <= top)
    if sel.sum() < crit.min_fit_points:
        sel = (envelope >= low) & (envelope <= 0.5 * peak)
    levels, crossings = envelope[sel], vf[sel]
    if len(levels) < 3:
        return first, math.nan, float(np.median(np.diff(vf))), b, s, levels, crossings, first
    betas = np.linspace(crit.beta_min, crit.beta_max, 41)
    phi, beta, se = _fit_onset(levels, crossings, betas)
    phi = float(min(max(phi, vf[0]), first))
    return phi, beta, se, b, s, levels, crossings, first


def jamming_fraction(vf, pressure, criterion: JammingCriterion | None = None, coordination=None) -> JammingResult:
    """Jamming fraction of a (volume fraction, normalised pressure) history, see the module doc.

    ``coordination`` (optional, same length) is the mean coordination number per step.
    Raises :class:`JammingNotFound` when the run does not clearly pass jamming.
    """
    crit = criterion or JammingCriterion()
    vf = np.asarray(vf, dtype=float)
    p = np.asarray(pressure, dtype=float)
    if len(vf) != len(p):
        raise ValueError("volume fraction and pressure differ in length")
    if len(vf) < 2 * crit.window + 3 or len(vf) < 8:
        raise JammingNotFound(
            f"only {len(vf)} steps in the history; the jamming criterion needs at least "
            f"{max(2 * crit.window + 3, 8)} (use more load steps)"
        )
    order = np.argsort(vf, kind="stable")
    vf, p = vf[order], p[order]
    phi, beta, se, b, s, levels, crossings, first = _onset(vf, p, crit, crit.window, crit.threshold)
    variants = []
    for w in (crit.window, crit.window + 2, crit.window + 4):
        for t in (crit.threshold / 2, crit.threshold, crit.threshold * 2):
            try:
                variants.append(_onset(vf, p, crit, w, t)[0])
            except JammingNotFound:
                pass
    sens = 0.5 * (max(variants) - min(variants)) if variants else 0.0
    near = np.abs(vf - phi) <= 3 * np.median(np.diff(vf)) + 1e-12
    steps = np.diff(vf[near]) if near.sum() >= 2 else np.diff(vf)
    resolution = float(np.median(steps)) / math.sqrt(12.0)
    sigma = math.sqrt(sens ** 2 + (se if math.isfinite(se) else 0.0) ** 2 + resolution ** 2)
    z_phi = z_ok = None
    if coordination is not None:
        z = np.asarray(coordination, dtype=float)[order]
        z_phi = persistent_crossing(vf, running_median(z, crit.window) - crit.coordination_threshold, 0.0)
        if z_phi is not None:
            z_ok = abs(z_phi - phi) <= max(3 * sigma, crit.coordination_tolerance)
    return JammingResult(
        fraction=phi, uncertainty=sigma, exponent=beta, first_crossing=float(first), baseline=b, noise=s,
        fit_excess=levels, fit_fractions=crossings, variants=tuple(variants),
        coordination_fraction=z_phi, coordination_consistent=z_ok,
    )


def run_jamming(run: Run, criterion: JammingCriterion | None = None) -> JammingResult:
    """:func:`jamming_fraction` of a run (normalised plate pressure; coordination number if recorded)."""
    h = run.history
    z = h["coordination_number"] if h.has("coordination_number") else None
    try:
        return jamming_fraction(h.volume_fraction, run.normalised_pressure(), criterion, coordination=z)
    except JammingNotFound as e:
        raise JammingNotFound(f"no jamming found in '{h.path}': {e}") from None
