"""The study figures as PNG files (matplotlib, Agg backend), in the style of the paper's Figs. 5, 7, 8, 9.

* Fig. 5: normalised plate pressure F/(Lx Ly E) vs volume fraction, spheres vs ellipsoids, f = 0;
* Fig. 7: the same for ellipsoids at every friction;
* Fig. 8: jamming fraction vs friction (mean over seeds, error bars: sample sd over seeds,
  or the single run's uncertainty), with the paper's values;
* Fig. 9: von Mises / E vs volume fraction per friction (ellipsoids), the statistic of
  ``study.von_mises_statistic`` (p99: volume-weighted 99th percentile over all particles,
  default; max: single-cell maximum).

Thin lines are single runs, thick lines the seed-averaged curves. :func:`plate_force_figure` is
the one-run figure of ``fem-app run`` (``plate_force.png``), :func:`protocol_figure` its DEM + FEM
figure (``protocol.png``) when the run has a precompact stage. Every function writes one file
atomically and returns its path.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..fileio import atomic_path  # noqa: E402
from .paper import JAMMING  # noqa: E402


def _save(fig, path: Path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _colors(n: int):
    cmap = plt.get_cmap("viridis")
    return [cmap(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


def _pressure_axes(ax):
    ax.set_yscale("log", nonpositive="mask")
    ax.set_xlabel("volume fraction")
    ax.set_ylabel("plate pressure / E")
    ax.grid(True, which="both", alpha=0.3)


def plate_force_figure(history, box, youngs_modulus: float, path: Path, title: str = "") -> Path:
    """One run: plate pressure F_plate / (Lx Ly) / E (log scale) vs volume fraction, with the
    coordination number (right axis) when the history has it.

    ``history``: a :class:`fem_app.study.history.History`; ``box``: the container sides (Lx, Ly, Lz).
    """
    vf = history["volume_fraction"]
    p = history["plate_force"] / (box[0] * box[1]) / youngs_modulus
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    pos = p > 0
    ax.semilogy(vf[pos], p[pos], "o-", ms=3, color="C0", label="plate pressure / E")
    ax.set_xlabel("volume fraction")
    ax.set_ylabel("plate pressure / E", color="C0")
    ax.grid(True, which="both", alpha=0.3)
    if history.has("mechanical_coordination_number"):
        ax2 = ax.twinx()
        ax2.plot(vf, history["mechanical_coordination_number"], "s--", ms=2, color="C3")
        ax2.set_ylabel("mechanical coordination number", color="C3")
    ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def protocol_figure(dem: dict[str, np.ndarray], dem_summary: dict, run, path: Path, title: str = "",
                    fem_onset: float | None = None) -> Path:
    """The whole protocol of one run: the rigid-particle compaction, then the FEM past jamming.

    Upper panel: the DEM's plate and bottom pressures in units of its contact stiffness,
    p d / k_n (``dem``: the columns of ``precompact/history.csv``; ``dem_summary``: its
    summary.json, whose ``pressure_scale`` is k_n / d), with the DEM jamming fraction and its
    uncertainty (criterion variants) as a band. Lower panel: the FEM's plate and bottom pressures
    over E (``run``: a :class:`fem_app.study.history.Run`), the same band, and the FEM's own
    onset of load transmission ``fem_onset`` (bottom-force criterion) when given. Both on the
    volume fraction in true particle volume.
    """
    scale = float(dem_summary["pressure_scale"])
    phi_j = dem_summary.get("jamming_volume_fraction")
    unc = dem_summary.get("jamming_uncertainty") or 0.0
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    for ax in (top, bottom):
        if phi_j is not None:
            ax.axvspan(phi_j - unc, phi_j + unc, color="0.85", lw=0)
            ax.axvline(phi_j, color="0.4", lw=0.8, ls="--", label=f"DEM jamming {phi_j:.3f} +- {unc:.3f}")
        ax.set_yscale("log", nonpositive="mask")
        ax.grid(True, which="both", alpha=0.3)
    vf = dem["volume_fraction"]
    top.plot(vf, dem["plate_pressure"] / scale, "-", lw=1, color="C0", label="plate")
    top.plot(vf, dem["bottom_pressure"] / scale, "-", lw=1, color="C1", label="bottom")
    top.set_ylabel("DEM pressure  p d / k_n")
    top.set_title(title or "rigid-particle compaction (DEM), then FEM")
    top.legend(fontsize=8, loc="upper left")
    h = run.history
    bottom.plot(h.volume_fraction, run.normalised_pressure(), "o-", ms=3, lw=1, color="C0", label="plate")
    bottom.plot(h.volume_fraction, run.normalised_bottom_pressure(), "s-", ms=2, lw=1, color="C1", label="bottom")
    if fem_onset is not None:
        bottom.axvline(fem_onset, color="C3", lw=0.8, ls=":", label=f"FEM onset {fem_onset:.3f}")
    bottom.set_ylabel("FEM pressure / E")
    bottom.set_xlabel("volume fraction (true particle volume)")
    bottom.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return _save(fig, path)


def pressure_figure(analysis, path: Path, groups: list[tuple[str, float]], title: str) -> Path | None:
    """Pressure vs volume fraction for the given (shape, friction) groups; None if there is nothing to plot."""
    curves = {(c.shape, c.friction): c for c in analysis.curves.curves}
    present = [g for g in groups if any((r["shape"], r["friction"]) == g for r in analysis.runs)]
    if not present:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for color, (shape, f) in zip(_colors(len(present)), present):
        label = f"{shape}s, f = {f:g}"
        for r in analysis.runs:
            if (r["shape"], r["friction"]) == (shape, f) and r["name"] in analysis.histories:  # DEM-only: none
                run = analysis.histories[r["name"]]
                o = np.argsort(run.history.volume_fraction)
                ax.plot(run.history.volume_fraction[o], run.normalised_pressure()[o], color=color, lw=0.7, alpha=0.5)
                if math.isfinite(r["jamming_fraction"]):
                    ax.axvline(r["jamming_fraction"], color=color, lw=0.6, ls=":")
        c = curves.get((shape, f))
        if c is not None:
            ax.plot(c.volume_fraction, c.normalised_pressure, color=color, lw=2.0, label=label)
        else:
            ax.plot([], [], color=color, lw=2.0, label=label)
    _pressure_axes(ax)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def jamming_figure(analysis, path: Path) -> Path | None:
    """Fig. 8: jamming fraction vs friction per shape, error bars over seeds, paper values as open circles."""
    rows = [s for s in analysis.settings if math.isfinite(s["jamming_mean"])]
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for color, shape in zip(("C0", "C1"), sorted({s["shape"] for s in rows})):
        sel = sorted((s for s in rows if s["shape"] == shape), key=lambda s: s["friction"])
        f = np.array([s["friction"] for s in sel])
        m = np.array([s["jamming_mean"] for s in sel])
        err = np.array([s["jamming_sd"] if math.isfinite(s["jamming_sd"]) else s["jamming_uncertainty_mean"]
                        for s in sel])
        ax.errorbar(f, m, yerr=err, fmt="o-", color=color, capsize=3, label=f"{shape}s (this study)")
        paper = sorted((fr, v) for (sh, fr), v in JAMMING.items() if sh == shape)
        if paper:
            ax.plot([p[0] for p in paper], [p[1] for p in paper], "o", mfc="none", color=color, ms=9,
                    label=f"{shape}s (paper)")
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlabel("friction coefficient f")
    ax.set_ylabel("jamming fraction")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Jamming fraction vs friction (Fig. 8)")
    fig.tight_layout()
    return _save(fig, path)


VON_MISES_LABELS = {
    "p99": ("99th-percentile von Mises stress / E", "99th-percentile (volume-weighted) von Mises stress"),
    "max": ("max von Mises stress / E", "Maximum (single-cell) von Mises stress"),
}


def von_mises_figure(analysis, path: Path, shape: str = "ellipsoid", statistic: str = "p99") -> Path | None:
    """Fig. 9: von Mises / E (``statistic``: p99 or max) vs volume fraction, one colour per friction."""
    frictions = sorted({r["friction"] for r in analysis.runs if r["shape"] == shape})
    if not frictions:
        return None
    curves = {(c.shape, c.friction): c for c in analysis.curves.curves}
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for color, f in zip(_colors(len(frictions)), frictions):
        for r in analysis.runs:
            if (r["shape"], r["friction"]) == (shape, f) and r["name"] in analysis.histories:  # DEM-only: none
                run = analysis.histories[r["name"]]
                o = np.argsort(run.history.volume_fraction)
                ax.plot(run.history.volume_fraction[o], run.von_mises_over_E(statistic)[o], color=color, lw=0.7,
                        alpha=0.5)
        c = curves.get((shape, f))
        if c is not None:
            ax.plot(c.volume_fraction, c.von_mises_over_E(statistic), color=color, lw=2.0, label=f"f = {f:g}")
        else:
            ax.plot([], [], color=color, lw=2.0, label=f"f = {f:g}")
    ax.set_yscale("log", nonpositive="mask")
    ax.set_xlabel("volume fraction")
    ylabel, title = VON_MISES_LABELS[statistic]
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{title}, {shape}s (Fig. 9)")
    fig.tight_layout()
    return _save(fig, path)


def study_figures(analysis, outdir: Path, von_mises_statistic: str = "p99") -> dict[str, Path]:
    """All figures that the data allow, keyed 'fig5', 'fig7', 'fig8', 'fig9'."""
    outdir = Path(outdir)
    frictions = sorted({r["friction"] for r in analysis.runs if r["shape"] == "ellipsoid"})
    made = {
        "fig5": pressure_figure(analysis, outdir / "fig5_pressure_shapes.png",
                                [("sphere", 0.0), ("ellipsoid", 0.0)], "Spheres vs ellipsoids, f = 0 (Fig. 5)"),
        "fig7": pressure_figure(analysis, outdir / "fig7_pressure_friction.png",
                                [("ellipsoid", f) for f in frictions], "Ellipsoids, several frictions (Fig. 7)"),
        "fig8": jamming_figure(analysis, outdir / "fig8_jamming_friction.png"),
        "fig9": von_mises_figure(analysis, outdir / "fig9_von_mises.png", statistic=von_mises_statistic),
    }
    return {k: v for k, v in made.items() if v is not None}
