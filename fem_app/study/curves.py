"""Study curves: normalised plate pressure and von Mises / E against volume fraction,
one curve per (shape, friction), and their interpolation.

A curve is the seed average of the runs of one setting on a common volume-fraction grid
(the range every run covers): P(phi) = mean_seeds F_plate / (Lx Ly E) and, for the von Mises
statistics ``p99`` (volume-weighted 99th percentile over the bed, the default) and ``max``
(single-cell maximum), S(phi) = mean_seeds S_run / E, each run linearly interpolated in phi
(see :mod:`fem_app.study.history`; volumes: deformed cell volumes of all particles).

Lookups:

* ``volume_fraction_at(P)``: the inverse of the pressure curve. Pre-jamming pressures
  oscillate, so the inverse uses the monotone envelope P*(phi) = max_{phi' <= phi} P(phi')
  (the highest pressure the bed has had to resist up to phi), interpolated log-linearly.
* ``von_mises_at(phi, statistic)``: S of that statistic interpolated linearly in phi.
* Between stored frictions f_i < f < f_{i+1} both lookups interpolate linearly in f,
  e.g. phi(P; f) = (1 - w) phi(P; f_i) + w phi(P; f_{i+1}), w = (f - f_i) / (f_{i+1} - f_i).

Outside a curve's range a lookup raises :class:`~fem_app.errors.InfeasibleError`: the
study cannot answer it without extrapolating (extend the sweep instead).

File ``curves.csv``: columns ``shape, friction, volume_fraction, normalised_pressure,
von_mises_p99_over_E, von_mises_max_over_E, runs``, one row per grid point, curves one after
another (``nan`` where the runs' histories lack the percentile).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path

import numpy as np

from ..errors import InfeasibleError, InputFileError
from ..fileio import write_text_atomic

CURVE_COLUMNS = ("shape", "friction", "volume_fraction", "normalised_pressure", "von_mises_p99_over_E",
                 "von_mises_max_over_E", "runs")
VON_MISES_CHOICES = ("p99", "max")


@dataclasses.dataclass(frozen=True)
class Curve:
    """One (shape, friction) curve on an increasing volume-fraction grid."""

    shape: str
    friction: float
    volume_fraction: np.ndarray
    normalised_pressure: np.ndarray
    von_mises_p99_over_E: np.ndarray
    von_mises_max_over_E: np.ndarray
    runs: int = 1

    @property
    def label(self) -> str:
        return f"{self.shape}, f = {self.friction:g}"

    def envelope(self) -> np.ndarray:
        """Monotone pressure envelope P*(phi) = max over phi' <= phi of P(phi')."""
        return np.maximum.accumulate(self.normalised_pressure)

    def pressure_range(self) -> tuple[float, float]:
        env = self.envelope()
        pos = env[env > 0]
        return (float(pos[0]) if len(pos) else math.inf, float(env[-1]))

    def volume_fraction_at(self, pressure: float) -> float:
        """The volume fraction at which the envelope reaches the normalised ``pressure``."""
        env = self.envelope()
        lo, hi = self.pressure_range()
        if not (lo <= pressure <= hi):
            raise InfeasibleError(
                f"normalised pressure {pressure:.3g} is outside the {self.label} curve "
                f"({lo:.3g} to {hi:.3g} over volume fractions {self.volume_fraction[0]:.3f}-"
                f"{self.volume_fraction[-1]:.3f}); extend the sweep (higher final volume fraction)"
            )
        i = int(np.searchsorted(env, pressure, side="left"))
        if i == 0 or env[i] == pressure:
            return float(self.volume_fraction[i])
        p0, p1 = env[i - 1], env[i]
        if p0 > 0:
            w = math.log(pressure / p0) / math.log(p1 / p0)
        else:
            w = (pressure - p0) / (p1 - p0)
        return float(self.volume_fraction[i - 1] + w * (self.volume_fraction[i] - self.volume_fraction[i - 1]))

    def _check_vf(self, vf: float) -> None:
        if not (self.volume_fraction[0] - 1e-12 <= vf <= self.volume_fraction[-1] + 1e-12):
            raise InfeasibleError(
                f"volume fraction {vf:.4f} is outside the {self.label} curve "
                f"({self.volume_fraction[0]:.4f}-{self.volume_fraction[-1]:.4f}); extend the sweep"
            )

    def von_mises_over_E(self, statistic: str = "p99") -> np.ndarray:
        """The curve S / E of a von Mises statistic ('p99' or 'max')."""
        if statistic not in VON_MISES_CHOICES:
            raise ValueError(f"von Mises statistic '{statistic}': use one of {', '.join(VON_MISES_CHOICES)}")
        s = self.von_mises_p99_over_E if statistic == "p99" else self.von_mises_max_over_E
        if not np.isfinite(s).all():
            raise InfeasibleError(
                f"the {self.label} curve has no von Mises {statistic} (histories from an older compress stage); "
                "rerun the compressions or ask for the maximum (--von-mises max)"
            )
        return s

    def von_mises_at(self, vf: float, statistic: str = "p99") -> float:
        """S / E of the statistic at volume fraction ``vf`` (linear interpolation)."""
        self._check_vf(vf)
        return float(np.interp(vf, self.volume_fraction, self.von_mises_over_E(statistic)))


def average_curve(shape: str, friction: float, runs: list[tuple[np.ndarray, ...]],
                  step: float = 0.0) -> Curve:
    """Seed average of runs given as (volume fraction, normalised pressure, p99 von Mises / E, max von Mises / E).

    The grid spans the volume fractions every run covers. With ``step`` = 0 (the default) it is
    the union of the runs' own volume fractions in that range, so a single run's curve is its
    history without resampling (past jamming the pressure rises by orders of magnitude within a
    few load steps, which a fixed grid would smooth over); with ``step`` > 0 it is evenly spaced
    (both ends included).
    """
    if not runs:
        raise ValueError("no runs to average")
    ordered = []
    for vf, p, s, m in runs:
        o = np.argsort(vf, kind="stable")
        ordered.append((np.asarray(vf)[o], np.asarray(p)[o], np.asarray(s)[o], np.asarray(m)[o]))
    lo = max(r[0][0] for r in ordered)
    hi = min(r[0][-1] for r in ordered)
    if not hi > lo:
        raise InfeasibleError(f"the runs of {shape}, f = {friction:g} share no volume-fraction range; rerun them")
    if step > 0:
        grid = lo + step * np.arange(int(math.floor((hi - lo) / step + 1e-9)) + 1)
        if grid[-1] < hi - 1e-12:
            grid = np.append(grid, hi)
    else:
        points = np.concatenate([r[0] for r in ordered])
        grid = np.unique(points[(points >= lo) & (points <= hi)])
        grid = grid[np.concatenate(([True], np.diff(grid) > 1e-12 * max(1.0, hi)))]  # repeated fractions once
    P = np.mean([np.interp(grid, r[0], r[1]) for r in ordered], axis=0)
    S = np.mean([np.interp(grid, r[0], r[2]) for r in ordered], axis=0)
    M = np.mean([np.interp(grid, r[0], r[3]) for r in ordered], axis=0)
    return Curve(shape, float(friction), grid, P, S, M, runs=len(ordered))


@dataclasses.dataclass(frozen=True)
class CurveSet:
    """All curves of a study, looked up by shape and (interpolated) friction."""

    curves: tuple[Curve, ...]

    def shapes(self) -> list[str]:
        return sorted({c.shape for c in self.curves})

    def for_shape(self, shape: str) -> list[Curve]:
        found = sorted((c for c in self.curves if c.shape == shape), key=lambda c: c.friction)
        if not found:
            raise InfeasibleError(f"no study curves for shape '{shape}'; available: {', '.join(self.shapes()) or 'none'}")
        return found

    def frictions(self, shape: str) -> list[float]:
        return [c.friction for c in self.for_shape(shape)]

    def bracket(self, friction: float, shape: str) -> list[tuple[Curve, float]]:
        """The curves around ``friction`` with their linear-interpolation weights."""
        curves = self.for_shape(shape)
        fs = np.array([c.friction for c in curves])
        for c in curves:
            if math.isclose(c.friction, friction, rel_tol=1e-9, abs_tol=1e-12):
                return [(c, 1.0)]
        if not (fs[0] <= friction <= fs[-1]):
            raise InfeasibleError(
                f"friction {friction:g} is outside the study's range {fs[0]:g}-{fs[-1]:g} for {shape}s; "
                "add it to the sweep's frictions"
            )
        i = int(np.searchsorted(fs, friction))
        w = (friction - fs[i - 1]) / (fs[i] - fs[i - 1])
        return [(curves[i - 1], 1.0 - w), (curves[i], w)]

    def volume_fraction_at(self, pressure: float, friction: float, shape: str) -> float:
        return sum(w * c.volume_fraction_at(pressure) for c, w in self.bracket(friction, shape))

    def von_mises_at(self, vf: float, friction: float, shape: str, statistic: str = "p99") -> float:
        return sum(w * c.von_mises_at(vf, statistic) for c, w in self.bracket(friction, shape))


def curves_csv(curves: CurveSet) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CURVE_COLUMNS)
    for c in curves.curves:
        for vf, p, s, m in zip(c.volume_fraction, c.normalised_pressure, c.von_mises_p99_over_E,
                               c.von_mises_max_over_E):
            w.writerow([c.shape, repr(c.friction), repr(float(vf)), repr(float(p)), repr(float(s)), repr(float(m)),
                        c.runs])
    return buf.getvalue()


def write_curves(curves: CurveSet, path: str | Path) -> None:
    write_text_atomic(path, curves_csv(curves))


def read_curves(path: str | Path) -> CurveSet:
    """Read ``curves.csv`` (or the one in a study results directory)."""
    path = Path(path)
    if path.is_dir():
        path = path / "curves.csv"
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
            header = rows[0].keys() if rows else []
    except FileNotFoundError:
        raise InputFileError(f"curves file '{path}' not found; run 'fem-app study sweep' (or give --curves)") from None
    missing = [c for c in CURVE_COLUMNS if c not in header]
    if not rows or missing:
        raise InputFileError(f"curves file '{path}' must have columns {', '.join(CURVE_COLUMNS)} and at least one row")
    groups: dict[tuple[str, float], list] = {}
    for i, r in enumerate(rows):
        try:
            key = (r["shape"], float(r["friction"]))
            vals = (float(r["volume_fraction"]), float(r["normalised_pressure"]), float(r["von_mises_p99_over_E"]),
                    float(r["von_mises_max_over_E"]), int(r["runs"]))
        except (TypeError, ValueError):
            raise InputFileError(f"curves file '{path}' row {i + 2} has a non-numeric value") from None
        groups.setdefault(key, []).append(vals)
    curves = []
    for (shape, friction), vals in groups.items():
        a = np.array(vals)
        if len(a) < 2 or np.any(np.diff(a[:, 0]) <= 0):
            raise InputFileError(
                f"curves file '{path}': the {shape}, f = {friction:g} curve needs >= 2 rows with increasing volume_fraction"
            )
        curves.append(Curve(shape, friction, a[:, 0], a[:, 1], a[:, 2], a[:, 3], int(a[0, 4])))
    return CurveSet(tuple(curves))
