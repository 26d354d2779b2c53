"""Markdown tables of bench/README.md ("Near the onset: the pass cap against path selection") from
the CSVs of compare.py and totals.py in this directory.

    python3 bench/results/onset-passes-2026-12-22/tables.py > bench/results/onset-passes-2026-12-22/tables.md
"""

import csv
from pathlib import Path

HERE = Path(__file__).resolve().parent


def rows(name):
    with open(HERE / name) as f:
        return list(csv.DictReader(f))


def pct(r, key):
    return f"{100 * float(r[key]):+.2f}" if r.get(key) else "-"


def state(r, n):
    """anchors / Newton, * when the passes ended above the drag tolerance."""
    if not r.get(f"{n}_step"):
        return "-"
    return f"{r[n + '_anchors']}{'*' if r[n + '_open'] == '1' else ''} / {r[n + '_newton']}"


def segment_table(name, pairs, variants):
    out = ["| load | vf | " + " | ".join(f"{x} - {y} [%]" for x, y in pairs) + " | "
           + " | ".join(f"{n}: anchors / Newton" for n in variants) + " |",
           "|" + "---|" * (2 + len(pairs) + len(variants))]
    for r in rows(name):
        vf = next(v for k, v in r.items() if k.endswith("_vf") and v)
        out.append(f"| {float(r['load']):.5g} | {float(vf):.4f} | "
                   + " | ".join(pct(r, f"{x}-{y}_plate_rel") for x, y in pairs) + " | "
                   + " | ".join(state(r, n) for n in variants) + " |")
    return "\n".join(out)


def first_step_table(name, load, variants, labels):
    r = next(r for r in rows(name) if abs(float(r["load"]) - load) < 1e-9)
    out = ["| variant | plate force | bottom force | f_s,z | net drag left | anchors / Newton |", "|---|---|---|---|---|---|"]
    for n in variants:
        if not r.get(f"{n}_step"):
            out.append(f"| {n}: {labels[n]} | (first attempt failed, step cut) | | | | |")
            continue
        out.append(f"| {n}: {labels[n]} | {float(r[n + '_plate']):.6g} | {float(r[n + '_bottom']):.6g} | "
                   f"{float(r[n + '_fs_z']):.2e} | {float(r[n + '_net_drag']):.2e} | {state(r, n)} |")
    return "\n".join(out)


LABELS = {"A": "alpha, cap 8 (defaults)", "B": "alpha/4, cap 8", "C": "alpha, cap 32", "D": "alpha/4, cap 32 (its step 14: 0.175 reached in two half steps after a failed attempt)",
          "E": "alpha, cap 128", "F": "alpha/4, cap 128", "G": "alpha, shrink 1/4, cap 32",
          "H": "alpha/4, shrink 1/4, cap 32", "T1": "alpha, cap 128, passes 1e-3",
          "T2": "alpha/4, cap 128, passes 1e-3", "T3": "alpha, shrink 1/4, cap 128, passes 1e-3",
          "T4": "alpha/4, shrink 1/4, cap 128, passes 1e-3", "P": "alpha, cap 512", "Q": "alpha/4, cap 512"}


def main():
    print("## From step 12 (vf 0.5698): plate force differences at equal load\n")
    print(segment_table("onset12_segments.csv", [("B", "A"), ("D", "C"), ("F", "E"), ("H", "G"), ("C", "A"), ("E", "A")],
                        ["A", "C", "E"]))
    print("\n## From step 20 (vf 0.5821)\n")
    print(segment_table("step20_segments.csv", [("B", "A"), ("D", "C"), ("F", "E"), ("C", "A"), ("E", "A")],
                        ["A", "C", "E", "F"]))
    print("\n## First step from step 12 (load 0.175, vf 0.5714)\n")
    print(first_step_table("onset12_first.csv", 0.175, ["A", "B", "C", "D", "E", "F", "G", "H", "T1", "T2", "T3", "T4", "P", "Q"], LABELS))
    print("\n## First step from step 20 (load 0.275, vf 0.5836)\n")
    print(first_step_table("step20_tight.csv", 0.275, ["A", "C", "E", "F", "T1", "T2"], LABELS))


if __name__ == "__main__":
    main()
