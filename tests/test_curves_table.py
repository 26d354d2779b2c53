"""``scripts/curves_table.py`` (docs/results/curves.csv): pressures are force over the box's
cross-section over E, a running run is marked partial, and a directory that is not a run is one
error line with exit 2 and no output written."""

import csv
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import curves_table  # noqa: E402

HEADER = ("step,plate_displacement,plate_height,volume_fraction,plate_force,bottom_force,max_von_mises,"
          "von_mises_p99,von_mises_mean,newton_iterations,active_contacts,stabilisation_ratio\n")


def _run(path: Path, name: str) -> Path:
    path.mkdir()
    cfg = {"pack": {"count": 3, "box": [2.0, 0.5, 3.0], "seed": 7},
           "compress": {"youngs_modulus": 100.0, "friction": 0.2}}
    (path / "config.json").write_text(json.dumps(cfg))
    (path / name).write_text(HEADER + "0,0,1.0,0.55,0,0,0,0,0,0,0,0\n1,0.01,0.99,0.56,3.0,2.5,2.0,1.0,0.5,4,6,0.1\n")
    return path


def test_pressure_is_force_over_cross_section_over_modulus(tmp_path):
    rows = curves_table.run_rows(_run(tmp_path / "r", "history.csv"))
    assert [r["step"] for r in rows] == [0, 1]
    r = rows[1]
    assert r["plate_pressure_over_E"] == pytest.approx(3.0 / (2.0 * 0.5 * 100.0))
    assert r["bottom_pressure_over_E"] == pytest.approx(2.5 / (2.0 * 0.5 * 100.0))
    # von Mises bed statistics over E: the 99th percentile, the cell maximum and the mean
    assert (r["von_mises_p99_over_E"], r["von_mises_max_over_E"], r["von_mises_mean_over_E"]) == pytest.approx(
        (0.01, 0.02, 0.005))
    assert (r["count"], r["friction"], r["seed"], r["complete"]) == (3, 0.2, 7, 1)


def test_a_running_run_is_marked_partial_and_written(tmp_path):
    run = _run(tmp_path / "r", "history_partial.csv")
    out = tmp_path / "out"
    assert curves_table.main([str(run), "-o", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "curves.csv")))
    assert len(rows) == 2 and {r["complete"] for r in rows} == {"0"}
    assert (out / "curves.png").stat().st_size > 0


def test_not_a_run_directory_is_one_error_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "out"
    assert curves_table.main([str(tmp_path / "empty"), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fem-app: error:") and "config.json" in err[0]
    assert not out.exists()
