"""Rate check of a jamming table: pair the runs of two `scripts/jamming_table.py` tables (the default
rate and the half rate, same packings) by (shape, friction, seed) and print, per setting, the mean
change of the jamming fraction with its standard error and the per-seed changes (markdown).

    .venv/bin/python scripts/jamming_rate_pairs.py DEFAULT/jamming.csv HALF/jamming.csv [--limit 0.005]

The quasi-static criterion of the precompact stage: halving the rate changes phi_J by less than
``--limit``. A setting passes when |mean| + 2 SE < limit (the change is bounded below the limit at
about 95 %), fails when |mean| - 2 SE > limit, and is undecided otherwise.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path


def load(path: Path) -> dict[tuple, dict]:
    return {(r["shape"], float(r["friction"]), int(r["seed"])): r for r in csv.DictReader(open(path))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("default", type=Path)
    ap.add_argument("half", type=Path)
    ap.add_argument("--limit", type=float, default=0.005)
    ap.add_argument("--column", default="jamming_volume_fraction")
    args = ap.parse_args()
    a, b = load(args.default), load(args.half)
    pairs = defaultdict(list)
    for key in sorted(a.keys() & b.keys()):
        pairs[key[:2]].append((key[2], float(b[key][args.column]) - float(a[key][args.column]),
                               float(a[key][args.column]), float(b[key][args.column])))
    print(f"| shape | friction | pairs | default (mean) | half rate (mean) | change: mean +- SE | per seed | "
          f"< {args.limit:g}? |")
    print("|---|---|---|---|---|---|---|---|")
    for (shape, mu), p in sorted(pairs.items()):
        d = [x[1] for x in p]
        n = len(d)
        mean = sum(d) / n
        se = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1) / n) if n > 1 else math.nan
        verdict = ("yes" if abs(mean) + 2 * se < args.limit else "no" if abs(mean) - 2 * se > args.limit
                   else "undecided")
        per = " ".join(f"{x[1]:+.4f}" for x in sorted(p))
        print(f"| {shape} | {mu:g} | {n} | {sum(x[2] for x in p) / n:.4f} | {sum(x[3] for x in p) / n:.4f} | "
              f"{mean:+.4f} +- {se:.4f} | {per} | {verdict} |")


if __name__ == "__main__":
    main()
