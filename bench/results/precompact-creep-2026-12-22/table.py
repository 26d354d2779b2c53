"""Per-seed and mean +- sd (sample) of the default and half-rate jamming fractions from run_rate.py's JSON lines.

    python3 bench/results/precompact-creep-2026-12-22/table.py bench/results/precompact-creep-2026-12-22/rate_mu1.jsonl
"""
import json, statistics, sys
from collections import defaultdict

by_mu = defaultdict(list)
for path in sys.argv[1:]:
    for line in open(path):
        if line.strip():
            r = json.loads(line)
            by_mu[r["friction"]].append(r)
print("| mu | seed | phi_J default | phi_J half rate | change | cap ends (default / half) | deciding cap ends | rest ends | I at jamming (bound) | steps default / half | CPU s (both) |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for mu, rows in sorted(by_mu.items()):
    a, b = [], []
    for r in sorted(rows, key=lambda r: r["seed"]):
        rc = r["rate_check"]
        a.append(r["jamming_volume_fraction"])
        half = rc["jamming_volume_fraction"] if rc else float("nan")
        b.append(half)
        print(f"| {mu:g} | {r['seed']} | {a[-1]:.4f} | {half:.4f} | {half - a[-1]:+.4f} | "
              f"{r['relaxations_at_cap']} / {rc['relaxations_at_cap'] if rc else '-'} | "
              f"{r['cap_relaxations_deciding_jamming']} / {rc['cap_relaxations_deciding_jamming'] if rc else '-'} | "
              f"{r['relaxations_at_rest']} | {r['inertia_number_at_jamming']:.2g} | {r['steps']} / {rc['steps'] if rc else '-'} | "
              f"{r['cpu_time_s']:.0f} |")
    if len(a) > 1:
        ma, mb = statistics.mean(a), statistics.mean(b)
        print(f"| {mu:g} | mean +- sd | {ma:.4f} +- {statistics.stdev(a):.4f} | {mb:.4f} +- {statistics.stdev(b):.4f} | "
              f"{mb - ma:+.4f} | | | | | | |")
