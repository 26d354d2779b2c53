"""Semi-axes of a particle from AFM measurements of its upper cap (section 2.4).

An ellipsoid with semi-axes a, b, c along x, y, z is scanned over its top cap
of height h (from z = c - h to z = c). Measured: the projected ellipse of the
scanned cap (semi-axes a*, b*), the cap height h and the radii of curvature R1,
R2 at the top (0, 0, c) in the x-z and y-z planes. Eq. (17):

    R1 = a^2 / c,   R2 = b^2 / c.

The cap's rim is the section z = c - h of x^2/a^2 + y^2/b^2 + z^2/c^2 = 1:

    a*^2 = a^2 (1 - (c - h)^2 / c^2) = a^2 (2 h c - h^2) / c^2 = R1 (2 h - h^2 / c),   likewise b*^2 = R2 (2 h - h^2/c),

so the projected area is S = pi a* b* = pi sqrt(R1 R2) (2 h - h^2 / c). (The printed
eq. (18) reads (2hc - c^2), a misprint for (2hc - h^2)/c.) Solving for c with
s = a* b* / sqrt(R1 R2):

    c = h^2 / (2 h - s),   a = sqrt(R1 c),   b = sqrt(R2 c).

A real cap needs h <= c, i.e. h <= s < 2 h; measurements outside that range are
inconsistent with an ellipsoid and are rejected.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..errors import InputFileError
from ..fileio import write_text_atomic

AFM_COLUMNS = ("a_star", "b_star", "h", "R1", "R2")
OUT_COLUMNS = ("id", "a", "b", "c", "a_over_c", "a_over_b")


def reconstruct_axes(a_star, b_star, h, R1, R2) -> np.ndarray:
    """Semi-axes (..., 3) = (a, b, c) from AFM cap measurements (eqs. 17-18, corrected).

    Raises ValueError for measurements that no ellipsoid cap produces.
    """
    a_star, b_star, h, R1, R2 = np.broadcast_arrays(*(np.asarray(v, float) for v in (a_star, b_star, h, R1, R2)))
    s = a_star * b_star / np.sqrt(R1 * R2)
    c = h**2 / (2 * h - s)
    return np.stack([np.sqrt(R1 * c), np.sqrt(R2 * c), c], axis=-1)


def cap_measurements(a, b, c, h) -> np.ndarray:
    """Forward model: (a*, b*, h, R1, R2) (..., 5) of the top cap of height h of ellipsoid (a, b, c)."""
    a, b, c, h = np.broadcast_arrays(*(np.asarray(v, float) for v in (a, b, c, h)))
    shrink = np.sqrt(1 - (c - h) ** 2 / c**2)
    return np.stack([a * shrink, b * shrink, h, a**2 / c, b**2 / c], axis=-1)


def read_afm_csv(path: str | Path) -> np.ndarray:
    """Measurements (N, 5) in the order a_star, b_star, h, R1, R2 from a CSV with those columns.

    Lines starting with ``#`` are comments; extra columns are ignored. Every
    problem is an InputFileError naming file and line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"AFM file '{path}' not found; check the path") from None
    except (UnicodeDecodeError, IsADirectoryError) as e:
        raise InputFileError(f"AFM file '{path}' is not a text file ({e.__class__.__name__})") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputFileError(f"AFM file '{path}' is empty; expected a header '{','.join(AFM_COLUMNS)}' and rows")
    header_line, header = lines[0][0], [h.strip() for h in next(csv.reader([lines[0][1]]))]
    missing = [c for c in AFM_COLUMNS if c not in header]
    if missing:
        raise InputFileError(
            f"malformed AFM file '{path}', line {header_line}: missing column(s) {', '.join(missing)}; "
            f"the header must name {','.join(AFM_COLUMNS)}")
    cols = [header.index(c) for c in AFM_COLUMNS]
    rows = []
    for lineno, ln in lines[1:]:
        fields = next(csv.reader([ln]))
        if len(fields) != len(header):
            raise InputFileError(f"malformed AFM file '{path}', line {lineno}: expected {len(header)} columns, found {len(fields)}")
        try:
            values = [float(fields[k]) for k in cols]
        except ValueError:
            raise InputFileError(f"malformed AFM file '{path}', line {lineno}: non-numeric value") from None
        if not all(np.isfinite(values)) or min(values) <= 0:
            raise InputFileError(f"invalid AFM measurement in '{path}', line {lineno}: all of {','.join(AFM_COLUMNS)} must be positive numbers")
        a_star, b_star, h, R1, R2 = values
        s = a_star * b_star / np.sqrt(R1 * R2)
        if not h <= s * (1 + 1e-12) or not s < 2 * h:
            raise InputFileError(
                f"invalid AFM measurement in '{path}', line {lineno}: no ellipsoid cap fits it (need h <= "
                f"a*b*/sqrt(R1 R2) < 2h, got h = {h:g}, a*b*/sqrt(R1 R2) = {s:g}); check units and columns")
        rows.append(values)
    if not rows:
        raise InputFileError(f"AFM file '{path}' has a header but no measurements")
    return np.array(rows)


def axes_table(axes: np.ndarray) -> np.ndarray:
    """Rows (N, 5) of a, b, c, a/c, a/b as in Table 1."""
    a, b, c = axes.T
    return np.column_stack([a, b, c, a / c, a / b])


def summary_rows(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and spread (sample standard deviation, ddof = 1) of each column of :func:`axes_table`.

    Table 1's 'variation' row of a, b, c is the sample standard deviation of the
    five particles; its a/c, a/b entries match the population (ddof = 0) value.
    We use ddof = 1 throughout and say so.
    """
    spread = table.std(axis=0, ddof=1) if len(table) > 1 else np.zeros(table.shape[1])
    return table.mean(axis=0), spread


def format_table(table: np.ndarray) -> str:
    """The printed table: one row per particle, then mean and spread rows."""
    mean, sd = summary_rows(table)
    out = io.StringIO()
    out.write(f"{'particle':>8} {'a':>10} {'b':>10} {'c':>10} {'a/c':>7} {'a/b':>7}\n")
    for i, r in enumerate(table, start=1):
        out.write(f"{i:>8d} {r[0]:>10.4g} {r[1]:>10.4g} {r[2]:>10.4g} {r[3]:>7.3f} {r[4]:>7.3f}\n")
    for name, r in (("mean", mean), ("sd", sd)):
        out.write(f"{name:>8} {r[0]:>10.4g} {r[1]:>10.4g} {r[2]:>10.4g} {r[3]:>7.3f} {r[4]:>7.3f}\n")
    return out.getvalue()


def write_axes_csv(table: np.ndarray, path: str | Path) -> None:
    """Write ``id,a,b,c,a_over_c,a_over_b`` atomically (full precision)."""
    out = io.StringIO()
    out.write(",".join(OUT_COLUMNS) + "\n")
    for i, r in enumerate(table, start=1):
        out.write(",".join([str(i)] + [repr(float(v)) for v in r]) + "\n")
    write_text_atomic(path, out.getvalue())
