"""docs/results/jamming.csv is what its committed config produces: one setting re-run from
docs/results/jamming_sphere.toml (frictionless spheres, seed 1, the fastest of the 60 runs) must give
its row's jamming fraction within the row's reported uncertainty."""

from __future__ import annotations

import csv
import json
import tomllib
from pathlib import Path

import pytest

from fem_app.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def _toml(data: dict) -> str:
    lines = []
    for table, keys in data.items():
        lines.append(f"[{table}]")
        for k, v in keys.items():
            lines.append(f"{k} = {json.dumps(v)}")
    return "\n".join(lines) + "\n"


def test_a_committed_jamming_row_is_reproduced_by_its_config(tmp_path, capsys):
    data = tomllib.loads((ROOT / "docs" / "results" / "jamming_sphere.toml").read_text())
    data["study"].update(frictions=[0.0], seeds=[1], output=str(tmp_path / "out"))
    cfg = tmp_path / "one.toml"
    cfg.write_text(_toml(data))
    assert main(["study", "sweep", str(cfg)]) == 0
    got = json.loads((tmp_path / "out" / "runs" / "sphere-f0-s1" / "precompact" / "summary.json").read_text())
    rows = [r for r in csv.DictReader(open(ROOT / "docs" / "results" / "jamming.csv"))
            if r["shape"] == "sphere" and float(r["friction"]) == 0.0 and r["seed"] == "1"]
    assert len(rows) == 1
    row = rows[0]
    assert got["count"] == int(row["count"]) == 500
    assert got["jamming_volume_fraction"] == pytest.approx(float(row["jamming_volume_fraction"]),
                                                           abs=float(row["jamming_uncertainty"]))
