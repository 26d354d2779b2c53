"""Alpha-convergence of a compression: two runs of the same bed with alpha and alpha / 4.

Reads the ``history.csv`` of two runs (and, when given, their ``compress.log`` or progress
logs, for the drag left at the end of every step's proximal passes) and prints:

* the onset (first row from which the bottom force stays above half the plate force);
* the plate pressure of the alpha / 4 run against the alpha run at equal volume fraction
  (linear interpolation in the alpha run's rows), max and mean relative difference per
  volume-fraction band past the onset;
* the stabilisation / strain energy ratio (cumulative work, eq. S5 of docs/stabilisation.md)
  at given fractions, and the ratio of the work done after the onset,
  (W_n - W_onset) / E_n;
* the plate-bottom agreement past the onset, the force-balance residual
  |plate - bottom + f_s,z| / plate (eq. S6);
* steps, Newton iterations, stabilisation anchors per step; from the logs, the steps whose
  passes ended with the net drag above ``stabilisation_tol`` x max(plate, bottom, first drag).

With ``--figure PATH``: both curves and their relative difference (png)::

    .venv/bin/python bench/bench_stabilisation_alpha.py RUN_ALPHA RUN_ALPHA4 --area 0.357 \\
        --log-a alpha.log --log-b alpha4.log --figure plate_pressure_alpha.png
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

import numpy as np

BANDS = (0.0, 0.005, 0.01, 0.02, 0.04, 0.06, 0.08, 0.2)  # volume fraction past the onset


def history(run: Path) -> dict[str, np.ndarray]:
    path = run / "history.csv" if run.is_dir() else run
    rows = list(csv.DictReader(path.open()))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def onset(h) -> int:
    """First row from which the bottom force stays above half the plate force (plate > 0)."""
    ok = (h["bottom_force"] > 0.5 * h["plate_force"]) & (h["plate_force"] > 0)
    bad = np.nonzero(~ok)[0]
    return int(bad[-1] + 1) if len(bad) else 0


def drag_left(log: Path, tol: float) -> tuple[int, int]:
    """(steps with passes logged, of them ending with net drag > tol x max(plate, bottom, first drag))."""
    passes, above = 0, 0
    pending = None
    for line in log.read_text().splitlines():
        m = re.search(r"step (\d+): stabilisation passes: net drag ([0-9eE.+\- ]+)(;|$)", line)
        if m:
            pending = [float(x) for x in m.group(2).split()]
            continue
        m = re.search(r"step\s+\d+\s+load .* F_plate (\S+)\s+F_bottom (\S+)", line)
        if m and pending is not None:
            load = max(abs(float(m.group(1))), abs(float(m.group(2))), pending[0])
            passes += 1
            above += pending[-1] > tol * load
            pending = None
    return passes, above


def compare(a, b, area):
    """Relative difference of b's plate pressure against a's at a's volume fractions past both onsets."""
    ia, ib = onset(a), onset(b)
    vf_on = max(a["volume_fraction"][ia], b["volume_fraction"][ib])
    keep = np.arange(len(a["step"])) >= ia
    vf, p = a["volume_fraction"][keep], a["plate_force"][keep] / area
    vb, pb = b["volume_fraction"][ib:], b["plate_force"][ib:] / area
    inside = (vf >= vf_on) & (vf >= vb.min()) & (vf <= vb.max())
    rel = (np.interp(vf[inside], vb, pb) - p[inside]) / p[inside]
    return vf_on, vf[inside], rel


def report(name, h, area, log=None, tol=1e-3):
    i = onset(h)
    vf = h["volume_fraction"]
    plate, bottom, fs = h["plate_force"], h["bottom_force"], h["stabilisation_force_z"]
    work, energy = h["stabilisation_work"], h["strain_energy"]
    print(f"{name}: {len(vf) - 1} steps to volume fraction {vf[-1]:.4f}, Newton {int(h['newton_iterations'].sum())}, "
          f"anchors per step {h['stabilisation_passes'][1:].mean():.1f} (max {int(h['stabilisation_passes'].max())}), "
          f"smallest step {h['step_size'][1:].min():.4g}")
    print(f"  onset (bottom > plate / 2 from here on): volume fraction {vf[i]:.4f} (row {i}), plate pressure there "
          f"{plate[i] / area:.3e}")
    before = (np.arange(len(vf)) < i) & (vf > vf[0])
    if before.any():
        print(f"  before the onset: plate force max {plate[before].max():.3e}, |f_s,z| max {np.abs(fs[before]).max():.3e}")
    late = np.arange(len(vf)) >= i
    if late.any():
        gap = np.abs(plate[late] - bottom[late]) / plate[late]
        bal = np.abs(plate[late] - bottom[late] + fs[late]) / plate[late]
        print(f"  past the onset: |plate - bottom| / plate max {gap.max():.2e} (from vf {vf[late][np.argmax(gap < 0.01)]:.4f} "
              f"below 1 %: {np.all(gap[np.argmax(gap < 0.01):] < 0.01)}), balance residual max {bal.max():.1e}")
        after = (work[late] - work[i]) / np.maximum(energy[late], 1e-300)
        ratio = work[late] / np.maximum(energy[late], 1e-300)
        for target in (vf[i] + 0.005, vf[i] + 0.01, vf[i] + 0.02, vf[i] + 0.04, vf[-1]):
            j = np.argmin(np.abs(vf[late] - target))
            print(f"    vf {vf[late][j]:.4f}: stabilisation / strain energy {ratio[j]:.3g} (cumulative), "
                  f"{after[j]:.3g} (work after the onset)")
        below = np.nonzero(ratio > 0.01)[0]
        first = vf[late][below[-1] + 1] if len(below) and below[-1] + 1 < len(ratio) else (vf[late][0] if not len(below) else None)
        print(f"  cumulative ratio <= 1 % from vf {first if first is None else round(float(first), 4)} on; "
              f"after-onset ratio max {after.max():.3g}")
    if log is not None and Path(log).exists():
        n, above = drag_left(Path(log), tol)
        print(f"  steps with passes: {n}, ending with net drag above tolerance: {above}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_a", type=Path, help="run directory (or history.csv) with alpha")
    ap.add_argument("run_b", type=Path, help="the same with alpha / 4")
    ap.add_argument("--area", type=float, required=True, help="box cross-section Lx Ly")
    ap.add_argument("--youngs-modulus", type=float, default=1e3, help="E, for the pressure axis of the figure")
    ap.add_argument("--log-a", type=Path)
    ap.add_argument("--log-b", type=Path)
    ap.add_argument("--reference", type=Path, nargs=2, metavar=("OLD_A", "OLD_B"),
                    help="an earlier pair of runs to draw beside (dashed)")
    ap.add_argument("--figure", type=Path)
    args = ap.parse_args()
    a, b = history(args.run_a), history(args.run_b)
    report("alpha", a, args.area, args.log_a)
    report("alpha / 4", b, args.area, args.log_b)
    vf_on, vf, rel = compare(a, b, args.area)
    print(f"plate pressure, alpha / 4 against alpha at equal volume fraction (past {vf_on:.4f}, both onsets):")
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (vf >= vf_on + lo) & (vf < vf_on + hi)
        if m.any():
            print(f"  {vf_on + lo:.4f}-{min(vf_on + hi, vf.max()):.4f}: max |diff| {np.abs(rel[m]).max() * 100:.2f} %, "
                  f"mean {np.abs(rel[m]).mean() * 100:.2f} % ({m.sum()} rows)")
    if len(rel):
        print(f"  whole range to {vf.max():.4f}: max {np.abs(rel).max() * 100:.2f} %")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax, ad) = plt.subplots(2, 1, figsize=(7, 7), sharex=True, height_ratios=(2, 1))
        for h, label, style in ((a, "alpha", "C0-"), (b, "alpha / 4", "C1-")):
            ax.semilogy(h["volume_fraction"][1:], np.maximum(h["plate_force"][1:] / args.area / args.youngs_modulus, 1e-10), style, label=label)
        ad.plot(vf, rel * 100, "k.-", label="this code")
        if args.reference:
            ra, rb = history(args.reference[0]), history(args.reference[1])
            for h, label, style in ((ra, "alpha, earlier", "C0--"), (rb, "alpha / 4, earlier", "C1--")):
                ax.semilogy(h["volume_fraction"][1:], np.maximum(h["plate_force"][1:] / args.area / args.youngs_modulus, 1e-10), style,
                            label=label, alpha=0.6)
            von, rvf, rrel = compare(ra, rb, args.area)
            ad.plot(rvf, rrel * 100, ".--", color="0.5", label="earlier")
        ax.axvline(vf_on, color="0.6", lw=0.8)
        ad.axvline(vf_on, color="0.6", lw=0.8)
        ad.axhspan(-1, 1, color="0.9")
        ax.set_ylabel("plate pressure / E")
        ad.set_ylabel("alpha/4 vs alpha [%]")
        ad.set_xlabel("volume fraction (true particle volume)")
        ad.set_ylim(-20, 20)
        ax.legend()
        ad.legend()
        fig.tight_layout()
        fig.savefig(args.figure, dpi=120)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
