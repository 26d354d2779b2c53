"""Stabilisation bias against load-path noise: compare runs of one bed pairwise with a reference.

Each run is ``LABEL=DIR`` (a compress result directory: ``history.csv``, ``summary.json``); the
first is the reference, and every ``--pair A:B`` is compared as B against A (default: every
other run against the reference). Two views of the plate pressure p = F_plate / (Lx Ly):

* equal volume fraction (the criterion of the stabilisation: "changes the plate pressure vs
  volume fraction curve by < 1 % past jamming"): B's pressure, linearly interpolated in B's
  rows, against A's at A's rows, (p_B - p_A) / p_A, in bands of volume fraction measured from
  ``phi_0`` = the latest row onset of all runs (first row from which the bottom force stays
  above half the plate force, ``bench_stabilisation_alpha.onset``), so every pair is read over
  the same bands;
* onset aligned: the same at equal phi - phi_J, phi_J each run's jamming fraction by the
  bottom-force criterion (``fem_app.study.jamming.run_jamming``, as ``fem-app study jamming``)
  fitted on the rows up to the smallest final volume fraction of all runs, bands of phi - phi_J. This removes the shift of the onset between two runs, which alone
  makes any relative difference diverge at the onset (P ~ (phi - phi_J)^beta); it is a second
  view, not the criterion.

Per run: jamming fraction (bottom criterion), steps, Newton iterations (all, and past phi_0),
|plate - bottom| / plate and the cumulative stabilisation / strain energy ratio (and the ratio
of the work done after phi_0) per band, and at the end von Mises / E (p99, mean, max) and the
mechanical coordination number, also interpolated at the smallest final volume fraction of
all runs. Writes ``--table`` (CSV, one row per view and band, the pairs side by side with the
ratio of the first pair's mean abs difference to the second's; ``*_long.csv`` one row per view,
pair and band), ``--runs-table`` (CSV per run; ``*_bands.csv`` per run and band) and
``--figure`` (PNG)::

    .venv/bin/python bench/compare_histories.py default=DIR_A alpha4=DIR_B halfstep=DIR_C \\
        --pair default:alpha4 --pair default:halfstep --table comparison.csv --figure plate_pressure.png
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_stabilisation_alpha import history, onset  # noqa: E402

from fem_app.study.history import read_run  # noqa: E402
from fem_app.study.jamming import JammingNotFound, run_jamming  # noqa: E402

BANDS = (0.0, 0.005, 0.01, 0.02, 0.035, 0.05, 0.065, 0.08, 0.2)  # volume fraction past phi_0 / phi_J


def load(spec: str, box=None, youngs_modulus=None) -> dict:
    """One run ``LABEL=DIR``: its history columns, area, modulus and row onset (``box``,
    ``youngs_modulus``: for a running run that has no summary.json yet)."""
    label, _, path = spec.partition("=")
    if not path:
        raise SystemExit(f"compare_histories: error: run '{spec}' is not LABEL=DIR")
    run = read_run(Path(path), box=box, youngs_modulus=youngs_modulus)
    h = history(Path(path))
    return dict(label=label, path=path, run=run, h=h, area=run.area, E=run.youngs_modulus, row_onset=onset(h))


def jamming(r, vf_max: float | None = None):
    """Bottom-force jamming fraction of run ``r`` on its rows with volume fraction <= ``vf_max``
    (all rows: None). The fit depends on how far the history reaches (measured on the
    2026-12-16 histories: 0.560-0.566 cut at 0.59-0.62, 0.567-0.570 on the whole run), so runs
    are compared on histories cut at the same volume fraction."""
    run = r["run"]
    if vf_max is not None:
        keep = r["h"]["volume_fraction"] <= vf_max + 1e-12
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "history.csv"
            with path.open("w", newline="") as f:
                w = csv.writer(f)
                w.writerow(list(r["h"]))
                w.writerows(np.column_stack([r["h"][k] for k in r["h"]])[keep].tolist())
            run = read_run(path, box=run.box, youngs_modulus=run.youngs_modulus)
            return _fit(r["label"], run)
    return _fit(r["label"], run)


def _fit(label, run):
    try:
        return run_jamming(run)
    except JammingNotFound as e:
        print(f"{label}: no jamming fraction ({e})")
        return None


def pressure(r) -> np.ndarray:
    return r["h"]["plate_force"] / r["area"]


def relative(a, b, x_a, x_b, lo) -> tuple[np.ndarray, np.ndarray]:
    """(x, (p_b(x) - p_a(x)) / p_a(x)) at a's rows with x >= lo inside b's range (b interpolated)."""
    pa, pb = pressure(a), pressure(b)
    order = np.argsort(x_b, kind="stable")
    xb, pb = x_b[order], pb[order]
    keep = (x_a >= lo) & (x_a >= xb.min()) & (x_a <= xb.max()) & (pa > 0)
    return x_a[keep], (np.interp(x_a[keep], xb, pb) - pa[keep]) / pa[keep]


def bands(x0: float, x_max: float):
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        if x0 + lo < x_max:
            yield x0 + lo, min(x0 + hi, x_max)


def pair_rows(view, a, b, x, rel, x0, x_max):
    rows = []
    for lo, hi in bands(x0, x_max):
        m = (x >= lo) & ((x < hi) | ((hi == x_max) & (x <= hi + 1e-12)))
        if m.any():
            rows.append(dict(view=view, pair=f"{b['label']} - {a['label']}", lo=round(lo, 4), hi=round(hi, 4),
                             rows=int(m.sum()), max_abs_pct=float(np.abs(rel[m]).max() * 100),
                             mean_abs_pct=float(np.abs(rel[m]).mean() * 100), mean_pct=float(rel[m].mean() * 100)))
    return rows


def run_band_rows(r, phi0, x_max):
    """Per run and band of volume fraction past phi0: plate-bottom gap, energy ratios, Newton."""
    h = r["h"]
    vf, plate, bottom = h["volume_fraction"], h["plate_force"], h["bottom_force"]
    work, energy = h["stabilisation_work"], h["strain_energy"]
    i0 = int(np.argmax(vf >= phi0))
    out = []
    for lo, hi in bands(phi0, x_max):
        m = (vf >= lo) & ((vf < hi) | ((hi == x_max) & (vf <= hi + 1e-12))) & (plate > 0)
        if not m.any():
            continue
        gap = np.abs(plate[m] - bottom[m]) / plate[m]
        bal = np.abs(plate[m] - bottom[m] + h["stabilisation_force_z"][m]) / plate[m]
        ratio = work[m] / np.maximum(energy[m], 1e-300)
        after = (work[m] - work[i0]) / np.maximum(energy[m], 1e-300)
        out.append(dict(run=r["label"], lo=round(lo, 4), hi=round(hi, 4), rows=int(m.sum()),
                        plate_bottom_max_pct=float(gap.max() * 100), balance_residual_max=float(bal.max()),
                        energy_ratio_max=float(ratio.max()), energy_ratio_band_end=float(ratio[-1]),
                        energy_ratio_after_onset_band_end=float(after[-1]),
                        newton=int(h["newton_iterations"][m].sum())))
    return out


def end_values(r, vf_common):
    h = r["h"]
    vf = h["volume_fraction"]
    cols = dict(plate_pressure_over_E=pressure(r) / r["E"], von_mises_p99_over_E=h["von_mises_p99_over_E"],
                von_mises_mean_over_E=h["von_mises_mean_over_E"], von_mises_max_over_E=h["von_mises_max_over_E"],
                mechanical_coordination=h["mechanical_coordination_number"],
                energy_ratio=h["stabilisation_work"] / np.maximum(h["strain_energy"], 1e-300))
    jam, full = r["jam"], r["jam_full"]
    row = dict(run=r["label"], steps=len(vf) - 1, newton=int(h["newton_iterations"].sum()),
               newton_past_phi0=None, final_vf=float(vf[-1]), row_onset=float(vf[r["row_onset"]]),
               phi_J=None if jam is None else jam.fraction, phi_J_err=None if jam is None else jam.uncertainty,
               exponent=None if jam is None else jam.exponent,
               transmission=None if jam is None else jam.transmission_fraction,
               phi_J_whole_history=None if full is None else full.fraction,
               phi_J_whole_history_err=None if full is None else full.uncertainty,
               exponent_whole_history=None if full is None else full.exponent,
               smallest_step=float(h["step_size"][1:].min()))
    for k, v in cols.items():
        row[f"end_{k}"] = float(v[-1])
        row[f"at{vf_common:.4f}_{k}"] = float(np.interp(vf_common, vf, v))
    return row


def figure(runs, pairs_eq, pairs_al, phi0, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ad, aa) = plt.subplots(3, 1, figsize=(7.5, 10), height_ratios=(2, 1.2, 1.2))
    for k, r in enumerate(runs):
        vf = r["h"]["volume_fraction"]
        ax.semilogy(vf[1:], np.maximum(pressure(r)[1:] / r["E"], 1e-10), f"C{k}.-", ms=2, lw=1, label=r["label"])
    for k, (name, x, rel) in enumerate(pairs_eq):
        ad.plot(x, rel * 100, f"C{k + 3}.-", ms=3, lw=1, label=name)
    for k, (name, x, rel) in enumerate(pairs_al):
        aa.plot(x, rel * 100, f"C{k + 3}.-", ms=3, lw=1, label=name)
    for axis in (ax, ad):
        axis.axvline(phi0, color="0.6", lw=0.8)
        axis.set_xlim(0.55, None)
    for axis in (ad, aa):
        axis.axhspan(-1, 1, color="0.9")
        axis.axhline(0, color="0.5", lw=0.5)
        axis.set_ylim(-20, 20)
        axis.legend(fontsize=8)
    ax.set_ylim(1e-7, None)
    ax.set_ylabel("plate pressure / E")
    ax.set_xlabel("volume fraction (true particle volume)")
    ax.legend(fontsize=8)
    ad.set_ylabel("at equal volume fraction [%]")
    ad.set_xlabel("volume fraction (true particle volume); grey line: latest onset of the runs")
    aa.set_ylabel("at equal phi - phi_J [%]")
    aa.set_xlabel("phi - phi_J (each run's jamming fraction, bottom-force criterion)")
    aa.set_xlim(0, None)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def side_by_side(rows: list[dict]) -> list[dict]:
    """One row per view and band with every pair's max / mean abs difference, and the ratio of the
    first pair's mean abs difference to the second's (the bias-to-noise ratio when the pairs are
    alpha / 4 - alpha and half step - default)."""
    out: dict[tuple, dict] = {}
    pairs = list(dict.fromkeys(r["pair"] for r in rows))
    for r in rows:
        row = out.setdefault((r["view"], r["lo"], r["hi"]), dict(view=r["view"], lo=r["lo"], hi=r["hi"]))
        row[f"{r['pair']}: max abs %"] = round(r["max_abs_pct"], 3)
        row[f"{r['pair']}: mean abs %"] = round(r["mean_abs_pct"], 3)
        row[f"{r['pair']}: rows"] = r["rows"]
    for row in out.values():
        if len(pairs) >= 2 and all(f"{p}: mean abs %" in row for p in pairs[:2]):
            m0, m1 = row[f"{pairs[0]}: mean abs %"], row[f"{pairs[1]}: mean abs %"]
            row["mean abs ratio (first / second pair)"] = round(m0 / m1, 2) if m1 > 0 else None
    keys = list(dict.fromkeys(k for row in out.values() for k in row))
    return [{k: row.get(k) for k in keys} for row in out.values()]


def write_csv(path: Path, rows: list[dict]):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="LABEL=DIR, the first is the reference")
    ap.add_argument("--pair", action="append", default=[], help="A:B compares B against A (repeatable)")
    ap.add_argument("--table", type=Path, help="CSV of the pairwise differences per band")
    ap.add_argument("--runs-table", type=Path, help="CSV per run (whole run, and per band)")
    ap.add_argument("--figure", type=Path)
    ap.add_argument("--box", type=float, nargs=3, help="container sides (default: each run's summary.json)")
    ap.add_argument("--youngs-modulus", type=float, help="E (default: each run's summary.json)")
    args = ap.parse_args()
    box = tuple(args.box) if args.box else None
    runs = [load(s, box, args.youngs_modulus) for s in args.runs]
    by = {r["label"]: r for r in runs}
    pairs = [p.split(":") for p in args.pair] or [[runs[0]["label"], r["label"]] for r in runs[1:]]
    phi0 = max(float(r["h"]["volume_fraction"][r["row_onset"]]) for r in runs)
    vf_end = min(float(r["h"]["volume_fraction"][-1]) for r in runs)
    print(f"phi_0 (latest row onset: bottom > plate / 2 from there on) = {phi0:.4f}; common end {vf_end:.4f}")
    for r in runs:  # phi_J on the histories cut at the common end (the onset-aligned view), and on all rows
        r["jam"], r["jam_full"] = jamming(r, vf_end), jamming(r)
    rows, eq, al = [], [], []
    for la, lb in pairs:
        a, b = by[la], by[lb]
        x, rel = relative(a, b, a["h"]["volume_fraction"], b["h"]["volume_fraction"], phi0)
        eq.append((f"{lb} - {la}", x, rel))
        rows += pair_rows("equal volume fraction", a, b, x, rel, phi0, vf_end)
        if a["jam"] is not None and b["jam"] is not None:
            xa = a["h"]["volume_fraction"] - a["jam"].fraction
            xb = b["h"]["volume_fraction"] - b["jam"].fraction
            x0 = max(float(a["h"]["volume_fraction"][a["row_onset"]]) - a["jam"].fraction,
                     float(b["h"]["volume_fraction"][b["row_onset"]]) - b["jam"].fraction, 0.0)
            xe = min(vf_end - r["jam"].fraction for r in runs if r["jam"] is not None)  # same bands for every pair
            x, rel = relative(a, b, xa, xb, x0)
            al.append((f"{lb} - {la}", x, rel))
            rows += pair_rows("onset aligned (phi - phi_J)", a, b, x, rel, 0.0, xe)
    for r in rows:
        print(f"  {r['view']:28s} {r['pair']:22s} {r['lo']:.4f}-{r['hi']:.4f}: max {r['max_abs_pct']:6.2f} %, "
              f"mean abs {r['mean_abs_pct']:6.2f} %, mean {r['mean_pct']:+6.2f} % ({r['rows']} rows)")
    run_rows, band_rows = [], []
    for r in runs:
        e = end_values(r, vf_end)
        e["newton_past_phi0"] = int(r["h"]["newton_iterations"][r["h"]["volume_fraction"] >= phi0].sum())
        run_rows.append(e)
        band_rows += run_band_rows(r, phi0, vf_end)
        print(f"{r['label']}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                            for k, v in e.items() if k != "run"))
    for b in band_rows:
        print(f"  {b['run']:10s} {b['lo']:.4f}-{b['hi']:.4f}: |plate - bottom| / plate max {b['plate_bottom_max_pct']:.3f} %, "
              f"balance {b['balance_residual_max']:.1e}, stab / strain energy max {b['energy_ratio_max']:.2e}, "
              f"at the band's end {b['energy_ratio_band_end']:.2e} (work after phi_0 {b['energy_ratio_after_onset_band_end']:.2e}), Newton {b['newton']} ({b['rows']} rows)")
    wide = side_by_side(rows) if rows else []
    for w in wide:
        print("  " + ", ".join(f"{k} {v}" for k, v in w.items()))
    if args.table and rows:
        write_csv(args.table, wide)
        write_csv(args.table.with_name(args.table.stem + "_long.csv"), rows)
    if args.runs_table:
        write_csv(args.runs_table, run_rows)
        write_csv(args.runs_table.with_name(args.runs_table.stem + "_bands.csv"), band_rows)
    if args.figure:
        figure(runs, eq, al, phi0, args.figure)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
