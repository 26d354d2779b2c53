"""``scripts/handover_table.py``: the FEM's first persistent bottom load is bracketed by the last
unloaded step and the next (a transient load before it does not count), the row of a committed
whole-protocol run carries its DEM summary's numbers, and a directory that is not a run is one error
line with exit 2."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import handover_table  # noqa: E402


def test_first_persistent_load_brackets_the_last_unloaded_step():
    vf = np.array([0.50, 0.51, 0.52, 0.53, 0.54])
    # a transient load at 0.51, lost again at 0.52, then persistent from 0.53
    assert handover_table.first_persistent_load(vf, np.array([0, 1e-3, 0, 2e-3, 5e-3])) == pytest.approx((0.525, 0.005))
    assert handover_table.first_persistent_load(vf, np.array([1, 1, 2, 3, 4.0])) == (0.50, 0.0)
    assert all(math.isnan(v) for v in handover_table.first_persistent_load(vf, np.array([0, 1, 2, 3, 0.0])))


def test_row_of_a_committed_run_carries_its_dem_summary(capsys):
    run = ROOT / "docs" / "results" / "curves_200" / "ellipsoid-f0.5-s1"
    assert handover_table.main([str(run)]) == 0
    cells = [c.strip() for c in capsys.readouterr().out.strip().splitlines()[-1].strip("|").split("|")]
    dem = json.loads((run / "precompact_summary.json").read_text())
    assert cells[1] == "200" and cells[2] == "0.5"
    assert cells[3] == f"{dem['jamming_volume_fraction']:.4f} +- {dem['jamming_uncertainty']:.4f}"
    first = float(cells[6].split("+-")[0])
    # the FEM starts from the hand-over, below the DEM's jamming fraction, and finds its own onset after it
    assert dem["handover_volume_fraction"] < first < dem["jamming_volume_fraction"] + 0.02


def test_not_a_run_directory_is_one_error_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert handover_table.main([str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fem-app: error:") and "precompact" in err[0]
