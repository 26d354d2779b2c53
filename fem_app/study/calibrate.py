"""Inverse estimation of the friction coefficient (and optionally an effective particle
modulus) from measured pressure-density points, using the stored study curves.

Model: a measured point (p_i, phi_i) is predicted by phi(p_i / E; f), the inverse pressure
curve of :mod:`fem_app.study.curves` (linear in f between stored frictions). The fit minimises

    chi^2(f, E) = sum_i ((phi_i - phi(p_i / E; f)) / sigma_i)^2

over f in the stored friction range (and log E in [E0 / modulus_factor, E0 modulus_factor]
when the modulus is fitted), on a grid fine enough that the piecewise-linear dependence on f
is resolved (``grid`` points per friction interval). sigma_i is the measurement's standard
deviation (column ``volume_fraction_sd``) when every point has one; otherwise sigma_i = 1 and
the residual variance s^2 = chi^2_min / (n - k) sets the scale (k = number of fitted
parameters; with n = k there is no uncertainty estimate). The uncertainty interval of each
parameter is the profile-likelihood region chi^2 <= chi^2_min + s^2 (Delta chi^2 = 1);
an interval reaching the end of the grid is reported as such.

Data file (CSV): columns ``pressure`` and ``volume_fraction`` (a fraction, or a percentage
if > 1), optional ``volume_fraction_sd``. A pressure cell is "<number> <unit>" (e.g.
``100 kg/cm^2``) or a bare number when a default unit is given (``--pressure-unit``).
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from ..errors import InfeasibleError, InputFileError
from .curves import CurveSet
from .units import UnitError, parse_pressure


@dataclasses.dataclass(frozen=True)
class Observation:
    pressure: float             # Pa
    volume_fraction: float
    sd: float | None = None
    text: str = ""


def read_observations(path: str | Path, default_unit: str | None = None) -> list[Observation]:
    """Read measured (pressure, volume fraction) points; malformed files raise InputFileError."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(line for line in f if not line.lstrip().startswith("#"))
            rows = list(reader)
            header = [h.strip() for h in (reader.fieldnames or [])]
    except FileNotFoundError:
        raise InputFileError(f"data file '{path}' not found") from None
    for col in ("pressure", "volume_fraction"):
        if col not in header:
            raise InputFileError(f"data file '{path}' needs columns 'pressure' and 'volume_fraction' (missing '{col}')")
    obs = []
    for i, r in enumerate(rows):
        r = {k.strip(): (v or "").strip() for k, v in r.items() if k is not None}
        try:
            p = parse_pressure(r["pressure"], default_unit)
        except UnitError as e:
            raise InputFileError(f"data file '{path}' row {i + 2}: {e}") from None
        try:
            vf = float(r["volume_fraction"])
            sd = float(r["volume_fraction_sd"]) if r.get("volume_fraction_sd") else None
        except ValueError:
            raise InputFileError(f"data file '{path}' row {i + 2}: volume fraction is not a number") from None
        if vf > 1:
            vf, sd = vf / 100.0, (None if sd is None else sd / 100.0)
        if not 0 < vf < 1:
            raise InputFileError(f"data file '{path}' row {i + 2}: volume fraction {r['volume_fraction']} is outside (0, 1)")
        if sd is not None and not sd > 0:
            raise InputFileError(f"data file '{path}' row {i + 2}: volume_fraction_sd must be > 0")
        obs.append(Observation(p, vf, sd, r["pressure"]))
    if not obs:
        raise InputFileError(f"data file '{path}' has no data rows")
    return obs


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    friction: float
    friction_interval: tuple[float, float] | None
    modulus: float
    modulus_interval: tuple[float, float] | None
    fitted_modulus: bool
    used: tuple[Observation, ...]
    observed: np.ndarray
    predicted: np.ndarray
    residuals: np.ndarray
    chi2: float
    scale: float | None
    notes: tuple[str, ...]

    def lines(self) -> list[str]:
        out = []
        fi = self.friction_interval
        out.append(f"best friction f = {self.friction:.4g}" +
                   (f", interval [{fi[0]:.4g}, {fi[1]:.4g}] (Delta chi^2 = 1)" if fi else ", no uncertainty estimate"))
        mi = self.modulus_interval
        out.append(f"{'fitted' if self.fitted_modulus else 'fixed'} particle modulus E = {self.modulus / 1e9:.4g} GPa" +
                   (f", interval [{mi[0] / 1e9:.4g}, {mi[1] / 1e9:.4g}] GPa" if mi else ""))
        rms = math.sqrt(float(np.mean(self.residuals ** 2)))
        out.append(f"rms residual {rms:.4f} in volume fraction (chi^2 = {self.chi2:.4g})")
        for o, pred, res in zip(self.used, self.predicted, self.residuals):
            out.append(f"  {o.text or f'{o.pressure:g} Pa'}: measured {o.volume_fraction:.4f}, "
                       f"predicted {pred:.4f}, residual {res:+.4f}")
        out.extend(self.notes)
        return out


def _prediction_table(curves: CurveSet, shape: str, pressures: np.ndarray, modulus: float) -> np.ndarray:
    """phi(p_i / E) on every stored curve of ``shape``: rows = curves (by friction), nan if outside."""
    rows = []
    for c in curves.for_shape(shape):
        row = []
        for p in pressures:
            try:
                row.append(c.volume_fraction_at(p / modulus))
            except InfeasibleError:
                row.append(math.nan)
        rows.append(row)
    return np.array(rows)


def _friction_grid(fs: np.ndarray, grid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fine friction grid with, per point, the lower curve index and the weight of the upper one."""
    if len(fs) == 1:
        return fs.copy(), np.zeros(1, int), np.zeros(1)
    f_all, idx, w_all = [], [], []
    for i in range(len(fs) - 1):
        w = np.linspace(0.0, 1.0, grid + 1)[: -1 if i < len(fs) - 2 else None]
        f_all.append(fs[i] + w * (fs[i + 1] - fs[i]))
        idx.append(np.full(len(w), i))
        w_all.append(w)
    return np.concatenate(f_all), np.concatenate(idx), np.concatenate(w_all)


def _chi2_over_friction(table: np.ndarray, idx, w, observed, sigma) -> tuple[np.ndarray, np.ndarray]:
    if table.shape[0] == 1:
        pred = table[[0]]
    else:
        lo, hi, ww = table[idx], table[np.minimum(idx + 1, len(table) - 1)], w[:, None]
        pred = np.where(ww == 0, lo, np.where(ww == 1, hi, lo * (1 - ww) + hi * ww))
    chi2 = np.sum(((observed - pred) / sigma) ** 2, axis=1)
    chi2 = np.where(np.isnan(chi2), np.inf, chi2)
    return chi2, pred


def _interval(values: np.ndarray, chi2: np.ndarray, limit: float) -> tuple[float, float]:
    ok = chi2 <= limit
    return float(values[ok].min()), float(values[ok].max())


def calibrate(curves: CurveSet, observations: list[Observation], modulus: float, shape: str = "ellipsoid",
              fit_modulus: bool = False, modulus_factor: float = 5.0, grid: int = 400,
              modulus_grid: int = 161, drop_out_of_range: bool = False) -> CalibrationResult:
    """Fit f (and E if ``fit_modulus``) to the observations; see the module docstring.

    ``drop_out_of_range``: leave out (with a note) points whose normalised pressure at the
    nominal modulus lies beyond any stored curve of the shape (a point only some frictions can
    predict would confine the fit to those frictions), instead of failing.
    """
    fs = np.array(curves.frictions(shape))
    dropped = []
    if drop_out_of_range:
        table = _prediction_table(curves, shape, np.array([o.pressure for o in observations]), modulus)
        ok = np.isfinite(table).all(axis=0)
        dropped = [o for o, k in zip(observations, ok) if not k]
        observations = [o for o, k in zip(observations, ok) if k]
        if not observations:
            raise InfeasibleError(f"every measured pressure lies beyond the {shape} curves; extend the sweep")
    pressures = np.array([o.pressure for o in observations])
    observed = np.array([o.volume_fraction for o in observations])
    have_sd = all(o.sd is not None for o in observations)
    sigma = np.array([o.sd for o in observations]) if have_sd else np.ones(len(observations))
    f_grid, idx, w = _friction_grid(fs, grid)
    def scan(moduli):
        chi2 = np.empty((len(moduli), len(f_grid)))
        preds = []
        for j, E in enumerate(moduli):
            table = _prediction_table(curves, shape, pressures, E)
            chi2[j], pred = _chi2_over_friction(table, idx, w, observed, sigma)
            preds.append(pred)
        return chi2, preds

    moduli = np.geomspace(modulus / modulus_factor, modulus * modulus_factor, modulus_grid) if fit_modulus \
        else np.array([modulus])
    chi2, preds = scan(moduli)
    if not np.isfinite(chi2).any():
        lo_hi = [c.pressure_range() for c in curves.for_shape(shape)]
        top = max(h for _, h in lo_hi)
        raise InfeasibleError(
            f"the measured pressures (normalised {pressures.min() / modulus:.3g} to {pressures.max() / modulus:.3g}) "
            f"are beyond the {shape} curves (up to {top:.3g}); extend the sweep to higher volume fractions"
        )
    if fit_modulus:
        # refine the modulus grid over the region near the minimum (profile within a generous Delta chi^2)
        prof = chi2.min(axis=1)
        near = np.flatnonzero(prof <= prof.min() + max(prof.min(), 1.0) * 4.0)
        lo_j, hi_j = max(near[0] - 1, 0), min(near[-1] + 1, len(moduli) - 1)
        if hi_j > lo_j:
            fine = np.geomspace(moduli[lo_j], moduli[hi_j], modulus_grid)
            chi2_f, preds_f = scan(fine)
            keep = (moduli < fine[0]) | (moduli > fine[-1])
            moduli = np.concatenate([moduli[keep], fine])
            chi2 = np.concatenate([chi2[keep], chi2_f])
            preds = [p for p, k in zip(preds, keep) if k] + preds_f
            o = np.argsort(moduli)
            moduli, chi2, preds = moduli[o], chi2[o], [preds[k] for k in o]
    j, i = np.unravel_index(int(np.argmin(chi2)), chi2.shape)
    best = float(chi2[j, i])
    k = 2 if fit_modulus else 1
    n = len(observations)
    notes = [f"left out {o.text or f'{o.pressure:g} Pa'}: beyond the study curve of at least one friction" for o in dropped]
    if have_sd:
        scale = 1.0
    elif n > k:
        scale = best / (n - k)
    else:
        scale = None
        notes.append(f"as many fitted parameters as data points ({n}): no uncertainty estimate "
                     "(add points or a volume_fraction_sd column)")
    f_int = m_int = None
    if scale is not None:
        limit = best + max(scale, 1e-300)
        f_int = _interval(f_grid, chi2.min(axis=0), limit)
        if fit_modulus:
            m_int = _interval(moduli, chi2.min(axis=1), limit)
            if m_int[0] <= moduli[0] or m_int[1] >= moduli[-1]:
                notes.append("the modulus interval reaches the end of the searched range (x/÷ modulus_factor)")
        if f_int[0] <= fs[0] < fs[-1] and chi2.min(axis=0)[0] <= limit:
            notes.append(f"the friction interval reaches the lowest stored friction {fs[0]:g}")
        if f_int[1] >= fs[-1] > fs[0]:
            notes.append(f"the friction interval reaches the highest stored friction {fs[-1]:g}")
    feasible = np.isfinite(chi2[j])
    if not feasible.all():
        notes.append(f"only frictions {f_grid[feasible].min():.4g} to {f_grid[feasible].max():.4g} have curves reaching "
                     "every measured pressure: the fit is confined to them (extend the sweep)")
    if fit_modulus and (j == 0 or j == len(moduli) - 1):
        notes.append("the best modulus lies at the end of the searched range; widen modulus_factor")
    predicted = preds[j][i]
    return CalibrationResult(
        friction=float(f_grid[i]), friction_interval=f_int, modulus=float(moduli[j]), modulus_interval=m_int,
        fitted_modulus=fit_modulus, used=tuple(observations), observed=observed, predicted=predicted, residuals=observed - predicted,
        chi2=best, scale=scale, notes=tuple(notes),
    )
