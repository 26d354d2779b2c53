"""The jamming fraction of a compression run: onset of load transmission through the bed to the bottom.

The paper (Yi, Wang and Sastry 2006, section 3.2) reads the "jamming fraction" off the
"sudden increase of the reactive force". Before jamming the plate pressure of a simulation is
not a property of the bed: here it is the drag of the floating-body stabilisation on the
particles the plate pushes, which grows steadily with compression (on the 500-particle bed to
3.7e-3 E before any force reaches the bottom), so a rise of the plate pressure marks no
transition. The primary criterion therefore uses the force the bed transmits to the bottom,
P_b(phi) = F_bottom / (Lx Ly E) (``measure = "bottom"``; ``"plate"`` fits the plate pressure
P(phi) = F_plate / (Lx Ly E) as before):

1. Order the history by phi; smooth P_b with a running median of ``window`` points (shrinking at
   the ends). A median removes isolated spikes and the force oscillations of frictionless runs
   without shifting a monotone rise.
2. Pre-jamming level: over the first ``baseline_fraction`` of the phi range before the rise
   (phi <= phi_start + ``baseline_fraction`` (phi_0 - phi_start), phi_0 of step 3, found as a fixed
   point from the whole range; at least 3 steps), the baseline b = median(P_b) and the noise
   s = 1.4826 MAD(P_b) (the standard deviation for Gaussian noise). The excess pressure is
   e(phi) = P_smooth(phi) - b.
3. Rising branch: the lowest trustworthy excess is L_0 = ``threshold`` * max(s, ``pressure_floor``),
   the floor an absolute pressure over E (default 1e-7 E; the FEM's bottom force closes the force
   balance to ~1e-3 of the plate force, ~2e-8 E near the onset of the 50-particle bed): a bottom
   that carries exactly nothing before the onset has s = 0, and a floor relative to the run's
   peak would move the fit window with how far the run goes. phi_0 = the persistent crossing of L_0 (the phi after which e stays
   above L_0 to the end of the run, interpolated log-linearly where e > 0). The persistent
   envelope e*(phi) = min over phi' >= phi of e(phi') is taken at the steps where
   L_0 <= e* <= L_top, L_top = L_0 10^``decades``, widened by one decade at a time while that
   leaves fewer than ``min_fit_points`` steps, and never above max e / 2. Whenever the run's
   excess reaches 2 L_top, the window, and so phi_J, do not depend on where the run ends; a run
   that stops earlier is flagged (``window_limited``).
4. Extrapolate to zero excess: near jamming the pressure of packed elastic bodies rises as a
   power of the overcompression, e = C (phi - phi_J)^beta (beta = 3/2 for Hertzian contacts;
   O'Hern et al., Phys. Rev. E 68, 011306, 2003), i.e. phi = phi_J + (e / C)^(1/beta).
   For each beta of a grid over [``beta_min``, ``beta_max``] this is linear in
   (phi_J, C^(-1/beta)); the beta with the least squared residual over the branch points gives
   phi_J, which is clipped to [phi_s, phi_0], phi_s the persistent crossing of the noise level s
   (for s = 0 the last step at which nothing reached the bottom): before phi_s the pressure is
   within its noise of the baseline, so the rise is not placed there. This can move phi_J up by
   at most the overcompression at which the rise reaches s.
5. Load transmission (``measure = "bottom"``): the ratio r = F_bottom / F_plate (running median)
   must rise above ``transmission_ratio`` (1/2) and stay above it to the end of the run; phi_r,
   its persistent crossing, is reported. A run whose bottom never carries most of the plate
   force is not past jamming: the stabilisation, not the bed, carries the load
   (:class:`JammingNotFound`).

The reported uncertainty is the quadrature sum of (a) the half range of phi_J over the
criterion variants threshold x {1/2, 1, 2} and window + {0, 2, 4} (threshold sensitivity),
(b) the standard error of phi_J in the fit (including its spread over the exponents beta
that fit about as well), and (c) the sampling resolution
Delta phi / sqrt(12) (Delta phi: median step of phi near the onset). The protocol (first
volume fraction of the history and median step) is part of the result.

Cross-check: when the history has a ``mechanical_coordination_number`` column (rattlers
removed, wall contacts counted; :mod:`fem_app.compress.coordination`) and a reference is known
(``coordination_reference``, or the friction- and shape-dependent value of
:mod:`fem_app.study.isostatic`), phi_Z is the persistent crossing of the smoothed Z_m over the
reference value, and phi_low, phi_high those over the ends of the reference band; the onset is
consistent when phi_low - tol <= phi_J <= phi_high + tol, tol = max(3 sigma,
``coordination_tolerance``) (phi_high = end of the run if Z_m never reaches the band's top).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from ..config import require
from ..errors import InfeasibleError
from .history import Run
from .isostatic import IsostaticReference, isostatic_reference


class JammingNotFound(InfeasibleError):
    """The pressure never rises clearly above its pre-jamming level."""


@dataclasses.dataclass(frozen=True)
class JammingCriterion:
    """Parameters of the jamming criterion (the keys of ``[study.jamming]``)."""

    window: int = 5
    baseline_fraction: float = 0.25
    threshold: float = 5.0
    pressure_floor: float = 1e-7   # in units of E: the lowest excess is threshold x max(noise, this)
    min_fit_points: int = 8
    decades: float = 2.0
    beta_min: float = 1.0
    beta_max: float = 3.0
    measure: Literal["bottom", "plate"] = "bottom"
    transmission_ratio: float = 0.5
    coordination_reference: float | None = None
    coordination_tolerance: float = 0.02

    def validate(self) -> None:
        s = "study.jamming"
        require(self.window >= 1 and self.window % 2 == 1, f"{s}.window", "must be an odd number >= 1")
        require(0 < self.baseline_fraction < 1, f"{s}.baseline_fraction", "must lie in (0, 1)")
        require(self.threshold > 0, f"{s}.threshold", "must be > 0")
        require(0 < self.pressure_floor < 1, f"{s}.pressure_floor", "must lie in (0, 1) (a pressure over E)")
        require(self.min_fit_points >= 3, f"{s}.min_fit_points", "must be >= 3")
        require(self.decades > 0, f"{s}.decades", "must be > 0")
        require(0 < self.beta_min <= self.beta_max, f"{s}.beta_min", "need 0 < beta_min <= beta_max")
        require(0 < self.transmission_ratio < 1, f"{s}.transmission_ratio", "must lie in (0, 1)")
        require(self.coordination_reference is None or self.coordination_reference > 0,
                f"{s}.coordination_reference", "must be > 0 (or left out: the isostatic table)")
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
    measure: str = "plate"
    start_fraction: float = math.nan    # protocol: first volume fraction of the history
    step: float = math.nan              # protocol: median volume-fraction step
    window_limited: bool = False        # the fit window reached half the run's peak: phi_J may move if the run goes on
    transmission_fraction: float | None = None   # phi_r: bottom / plate force stays above the ratio from here
    plate_onset: float | None = None    # the same fit on the plate pressure (drag-biased), for comparison
    coordination_fraction: float | None = None
    coordination_band: tuple[float, float] | None = None
    coordination_reference: IsostaticReference | None = None
    coordination_consistent: bool | None = None

    def describe(self) -> str:
        what = "onset of load transmission to the bottom" if self.measure == "bottom" else "plate-pressure rise"
        text = (f"jamming fraction {self.fraction:.4f} +- {self.uncertainty:.4f} ({what}; "
                f"pressure rise exponent {self.exponent:.2f}, first clear rise at {self.first_crossing:.4f}")
        if self.transmission_fraction is not None:
            text += f", bottom carries over half the plate force from {self.transmission_fraction:.4f}"
        text += f"; protocol: from volume fraction {self.start_fraction:.4f} in steps of {self.step:.2g})"
        if self.window_limited:
            text += "; the fit window is cut by the end of the run: compress further for an onset that does not move"
        if self.plate_onset is not None:
            text += f"; plate-pressure fit {self.plate_onset:.4f} (includes the stabilisation drag)"
        if self.coordination_reference is not None and self.coordination_fraction is None:
            text += (f"; mechanical coordination never stays above {self.coordination_reference.value:.2f} "
                     f"({self.coordination_reference.describe()})")
        if self.coordination_fraction is not None:
            verdict = "consistent" if self.coordination_consistent else "NOT consistent"
            lo, hi = self.coordination_band
            text += (f"; mechanical coordination reaches {self.coordination_reference.value:.2f} at "
                     f"{self.coordination_fraction:.4f} (band {lo:.4f}-{hi:.4f}, {verdict}; "
                     f"{self.coordination_reference.describe()})")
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


def first_persistent_load(vf, bottom) -> tuple[float, float]:
    """(phi_F, half width): the midpoint of the last step without bottom load and the next one,
    after which ``bottom`` stays > 0 to the end (no threshold), +- half their distance.

    nan if the bottom is unloaded at the end; (vf[0], 0) if it is loaded from the first step.
    """
    vf, bottom = np.asarray(vf, float), np.asarray(bottom, float)
    unloaded = np.flatnonzero(bottom <= 0.0)
    if len(unloaded) == 0:
        return float(vf[0]), 0.0
    i = int(unloaded[-1])
    if i == len(vf) - 1:
        return math.nan, math.nan
    return 0.5 * (vf[i] + vf[i + 1]), 0.5 * (vf[i + 1] - vf[i])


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


def _baseline(vf: np.ndarray, p: np.ndarray, end: float) -> tuple[np.ndarray, float, float]:
    """Baseline b = median and noise s = 1.4826 MAD of p over vf <= end (at least the first 3 steps)."""
    base = vf <= end
    if base.sum() < 3:
        base = np.zeros(len(vf), bool)
        base[: min(3, len(vf))] = True
    b = float(np.median(p[base]))
    return base, b, float(1.4826 * np.median(np.abs(p[base] - b)))


def _onset(vf: np.ndarray, p: np.ndarray, crit: JammingCriterion, window: int, threshold: float):
    smooth = running_median(p, window)
    # The pre-jamming window is the first baseline_fraction of the range before the rise, found as a
    # fixed point from the whole range: a window tied to the run's end would take in more of the rise
    # the further the run goes. Shrinking the window lowers b and s, so phi_0 and the window decrease.
    end = vf[0] + crit.baseline_fraction * (vf[-1] - vf[0])
    for _ in range(50):
        base, b, s = _baseline(vf, p, end)
        excess = smooth - b
        peak = float(excess.max())
        if not peak > 0:
            raise JammingNotFound("the pressure never rises above its pre-jamming level; compress further")
        low = threshold * max(s, crit.pressure_floor)
        if 0.5 * peak <= 2.0 * low:
            raise JammingNotFound(
                f"the pressure rises only to {peak:.3g} E above its pre-jamming level {b:.3g} E "
                f"(noise {s:.3g} E), not clearly past jamming; compress further"
            )
        first = persistent_crossing(vf, excess, low)
        if first is None:
            raise JammingNotFound(
                "the pressure falls back to its pre-jamming level at the end of the run; compress further")
        new_end = vf[0] + crit.baseline_fraction * (first - vf[0])
        if new_end >= end - 1e-12:
            break
        end = new_end
    if vf[base][-1] >= first:  # the baseline would include the rise
        raise JammingNotFound(
            f"the pressure rises already at volume fraction {first:.4f}, too close to the start of the run "
            f"({vf[0]:.4f}) to measure its pre-jamming level; start the compression from a looser packing"
        )
    # the persistent envelope: the lowest excess from each step to the end of the run
    envelope = np.minimum.accumulate(excess[::-1])[::-1]
    # the window grows in whole decades from L_0, so where it ends depends on the rise, not on the run's end
    top = low * 10.0 ** crit.decades
    while ((envelope >= low) & (envelope <= top)).sum() < crit.min_fit_points and top < 0.5 * peak:
        top *= 10.0
    limited = top >= 0.5 * peak
    top = min(top, 0.5 * peak)
    sel = (envelope >= low) & (envelope <= top)
    levels, crossings = envelope[sel], vf[sel]
    if len(levels) < 3:
        return first, math.nan, float(np.median(np.diff(vf))), b, s, levels, crossings, first, limited
    betas = np.linspace(crit.beta_min, crit.beta_max, 41)
    phi, beta, se = _fit_onset(levels, crossings, betas)
    # the pressure is within one noise level of its baseline up to phi_s (for s = 0: it carried exactly
    # nothing), so the rise cannot be placed before it, as an exponent capped at beta_max or a rise
    # steeper than a power law would extrapolate
    start = persistent_crossing(vf, excess, s)
    phi = float(min(max(phi, vf[0] if start is None else start), first))
    return phi, beta, se, b, s, levels, crossings, first, limited


def jamming_fraction(vf, pressure, criterion: JammingCriterion | None = None, coordination=None,
                     reference: IsostaticReference | None = None) -> JammingResult:
    """Onset of the rise of a (volume fraction, normalised pressure) history, steps 1-4 of the module doc.

    ``coordination`` (optional, same length): the mechanical coordination number per step,
    cross-checked against ``reference``. Raises :class:`JammingNotFound` when the run does not
    clearly pass jamming.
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
    phi, beta, se, b, s, levels, crossings, first, limited = _onset(vf, p, crit, crit.window, crit.threshold)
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
    result = JammingResult(
        fraction=phi, uncertainty=sigma, exponent=beta, first_crossing=float(first), baseline=b, noise=s,
        fit_excess=levels, fit_fractions=crossings, variants=tuple(variants),
        start_fraction=float(vf[0]), step=float(np.median(np.diff(vf))), window_limited=bool(limited),
    )
    if coordination is not None and reference is not None:
        result = _coordination_check(result, vf, np.asarray(coordination, dtype=float)[order], reference, crit)
    return result


def _coordination_check(result: JammingResult, vf, z, reference: IsostaticReference,
                        crit: JammingCriterion) -> JammingResult:
    """The cross-check of the module doc on the (phi-ordered) mechanical coordination numbers ``z``."""
    zs = running_median(z, crit.window)
    z_phi = persistent_crossing(vf, zs - reference.value, 0.0)
    if z_phi is None:
        return dataclasses.replace(result, coordination_reference=reference)
    lo = persistent_crossing(vf, zs - reference.low, 0.0)
    hi = persistent_crossing(vf, zs - reference.high, 0.0)
    lo = z_phi if lo is None else lo
    hi = float(vf[-1]) if hi is None else hi
    tol = max(3 * result.uncertainty, crit.coordination_tolerance)
    ok = lo - tol <= result.fraction <= hi + tol
    return dataclasses.replace(result, coordination_fraction=z_phi, coordination_band=(lo, hi),
                               coordination_reference=reference, coordination_consistent=bool(ok))


def transmission_jamming(vf, plate, bottom, criterion: JammingCriterion | None = None, coordination=None,
                         reference: IsostaticReference | None = None) -> JammingResult:
    """The primary criterion of the module doc: the onset fit on the bottom pressure plus the force ratio.

    ``plate``, ``bottom``: normalised plate and bottom pressures per step (same length as ``vf``).
    """
    crit = criterion or JammingCriterion()
    vf = np.asarray(vf, dtype=float)
    plate = np.asarray(plate, dtype=float)
    bottom = np.asarray(bottom, dtype=float)
    if not (len(vf) == len(plate) == len(bottom)):
        raise ValueError("volume fraction, plate and bottom pressure differ in length")
    try:
        res = jamming_fraction(vf, bottom, crit, coordination, reference)
    except JammingNotFound as e:
        raise JammingNotFound(f"bottom pressure: {e}") from None
    order = np.argsort(vf, kind="stable")
    x, pp, pb = vf[order], plate[order], bottom[order]
    ratio = np.divide(pb, pp, out=np.zeros(len(x)), where=pp > 0)
    r_phi = persistent_crossing(x, running_median(ratio, crit.window) - crit.transmission_ratio, 0.0)
    if r_phi is None:
        raise JammingNotFound(
            f"the bottom carries only {ratio[-1]:.2f} of the plate force at the end of the run (below "
            f"{crit.transmission_ratio:g}): the stabilisation, not the bed, carries the load; compress further"
        )
    try:
        plate_onset = jamming_fraction(vf, plate, crit).fraction
    except JammingNotFound:
        plate_onset = None
    return dataclasses.replace(res, measure="bottom", transmission_fraction=float(r_phi), plate_onset=plate_onset)


def run_reference(run: Run, shape: str | None, criterion: JammingCriterion) -> IsostaticReference | None:
    """The coordination reference of a run: the configured value, else the isostatic table (friction, shape)."""
    if criterion.coordination_reference is not None:
        z = criterion.coordination_reference
        return IsostaticReference(z, z, z, "study.jamming.coordination_reference")
    if shape is None or run.friction is None:
        return None
    return isostatic_reference(run.friction, shape)


def run_jamming(run: Run, criterion: JammingCriterion | None = None, shape: str | None = None) -> JammingResult:
    """The jamming fraction of a run (criterion.measure: bottom = primary, plate = plate-pressure fit).

    The coordination cross-check runs when the history has ``mechanical_coordination_number``
    and a reference is known (``shape`` and the run's friction, or ``coordination_reference``).
    """
    crit = criterion or JammingCriterion()
    h = run.history
    z = h["mechanical_coordination_number"] if h.has("mechanical_coordination_number") else None
    ref = run_reference(run, shape, crit) if z is not None else None
    try:
        if crit.measure == "plate":
            return jamming_fraction(h.volume_fraction, run.normalised_pressure(), crit, z, ref)
        return transmission_jamming(h.volume_fraction, run.normalised_pressure(), run.normalised_bottom_pressure(),
                                    crit, z, ref)
    except JammingNotFound as e:
        raise JammingNotFound(f"no jamming found in '{h.path}': {e}") from None
