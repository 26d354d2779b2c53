"""``fem-app study sweep`` with ``[study] stages = "precompact"``: jamming fractions from the DEM.

Every run packs and precompacts a tiny bed (12 particles, loose relaxation tolerance, seconds per
run); its jamming fraction in runs.csv must be the ``jamming_volume_fraction`` of its own
``precompact/summary.json``, settings.csv must hold the mean and sample standard deviation over
seeds, done runs must be skipped, and only the runs of ``fem_frictions`` / ``fem_seeds`` go on
to the FEM.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fem_app.cli.main import main
from fem_app.study.config import StudyConfig
from fem_app.study.sweep import plan, setting_config
from test_study_synthetic import synthetic_history, write_run

TABLES = """[pack]
count = 12
volume_fraction = 0.3
box = [0.3, 0.3, 0.6]

[precompact]
frames_every = 0
past_jamming = 0.002
strain_increment = 0.004
max_strain_increment = 0.04
relax_tolerance = 0.05

[mesh]
element_size = 1.0

[compress]
plate_travel = 0.012
steps = 3
side_wall_friction = 0.0

[run]
plot = false
progress = false
"""

NO_PRECOMPACT = TABLES.split("[precompact]")[0] + "[mesh]" + TABLES.split("[mesh]")[1]

STUDY = """
[study]
stages = "precompact"
frictions = [0.0, 0.5]
shapes = ["ellipsoid", "sphere"]
seeds = [1, 2]
"""


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "precompact" / "summary.json").read_text())


@pytest.fixture(scope="module")
def dem_sweep(tmp_path_factory):
    """A precompact-only sweep over 2 shapes x 2 frictions x 2 seeds (8 DEM runs, no FEM)."""
    root = tmp_path_factory.mktemp("demsweep")
    cfg = root / "sweep.toml"
    cfg.write_text(TABLES + STUDY)
    out = root / "s"
    code = main(["study", "sweep", str(cfg), "-o", str(out)])
    return cfg, out, code


def test_precompact_sweep_rows_are_the_dem_summaries(dem_sweep):
    _cfg, out, code = dem_sweep
    assert code == 0
    index = _csv(out / "index.csv")
    assert len(index) == 8 and {r["stages"] for r in index} == {"precompact"}
    assert all(r["status"] == "completed" for r in index)
    rows = _csv(out / "runs.csv")
    assert len(rows) == 8
    for r in rows:
        run_dir = out / "runs" / r["name"]
        s = _summary(run_dir)
        assert s["friction"]["particle"] == float(r["friction"]) and s["seed"] == int(r["seed"])
        assert s["friction"]["side_wall"] == 0.0  # from [compress], as in fem-app run
        assert r["jamming_measure"] == "precompact"
        assert float(r["jamming_fraction"]) == pytest.approx(s["jamming_volume_fraction"], rel=1e-5)
        assert float(r["jamming_uncertainty"]) == pytest.approx(s["jamming_uncertainty"], rel=1e-5)
        assert float(r["dem_final_volume_fraction"]) == pytest.approx(s["final_volume_fraction"], rel=1e-5)
        # the DEM compacts the loose bed: jammed above its start, below random close packing
        assert 0.3 < s["jamming_volume_fraction"] < 0.66
        assert (run_dir / "packing.csv").is_file() and (run_dir / "precompact" / "packing.csv").is_file()
        assert not (run_dir / "mesh.msh").exists() and not (run_dir / "history.csv").exists()  # no mesh, no FEM
        assert json.loads((run_dir / "run.json").read_text())["stop_after"] == "precompact"
    # the same seed gives the same loose packing for both frictions (only the DEM friction differs)
    a = (out / "runs" / "sphere-f0-s1" / "packing.csv").read_text()
    assert a == (out / "runs" / "sphere-f0.5-s1" / "packing.csv").read_text()
    assert (out / "fig8_jamming_friction.png").stat().st_size > 0


def test_precompact_sweep_settings_are_mean_and_sample_sd_over_seeds(dem_sweep):
    _cfg, out, _code = dem_sweep
    settings = _csv(out / "settings.csv")
    assert len(settings) == 4
    for srow in settings:
        f = float(srow["friction"])
        jams = [_summary(out / "runs" / f"{srow['shape']}-f{f:g}-s{seed}")["jamming_volume_fraction"]
                for seed in (1, 2)]
        assert int(srow["runs"]) == 2 and int(srow["jammed_runs"]) == 2 and int(srow["fem_runs"]) == 0
        assert float(srow["jamming_mean"]) == pytest.approx(np.mean(jams), rel=1e-5)
        assert float(srow["jamming_sd"]) == pytest.approx(abs(jams[0] - jams[1]) / math.sqrt(2), rel=1e-4, abs=1e-9)
        if f == 0.0:  # the paper's frictionless values beside them (Fig. 8: 0.58 ellipsoids, 0.55 spheres)
            assert float(srow["paper_jamming"]) == {"ellipsoid": 0.58, "sphere": 0.55}[srow["shape"]]
    # friction lowers the DEM jamming fraction (the paper's Fig. 8 trend), seed-averaged, both shapes
    mean = {(s["shape"], float(s["friction"])): float(s["jamming_mean"]) for s in settings}
    assert mean[("sphere", 0.5)] < mean[("sphere", 0.0)]
    assert mean[("ellipsoid", 0.5)] < mean[("ellipsoid", 0.0)]


def test_precompact_sweep_resume_skips_done_runs(dem_sweep, capsys, tmp_path):
    cfg, out, _code = dem_sweep
    # work on a copy, so that the other tests keep the module's results
    import shutil

    copy = tmp_path / "s"
    shutil.copytree(out, copy)
    stamps = {p: p.stat().st_mtime_ns for p in copy.glob("runs/*/precompact/summary.json")}
    capsys.readouterr()
    assert main(["study", "sweep", str(cfg), "-o", str(copy)]) == 0
    said = capsys.readouterr().out
    assert said.count("skipped") == 8
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # an interrupted run (packing written, DEM not finished) is the only one run again
    (copy / "runs" / "sphere-f0.5-s2" / "precompact" / "summary.json").unlink()
    assert main(["study", "sweep", str(cfg), "-o", str(copy), "--dry-run"]) == 0
    assert "sphere-f0.5-s2: partial (pack + precompact only)" in capsys.readouterr().out
    assert main(["study", "sweep", str(cfg), "-o", str(copy)]) == 0
    said = capsys.readouterr().out
    assert said.count("skipped") == 7 and "sphere-f0.5-s2: resuming" in said
    again = _summary(copy / "runs" / "sphere-f0.5-s2")
    assert again["jamming_volume_fraction"] == pytest.approx(_summary(out / "runs" / "sphere-f0.5-s2")
                                                             ["jamming_volume_fraction"], abs=1e-12)  # deterministic


CALLS: list[tuple[str, str, bool]] = []


def fem_standin_runner(config, directory, resume):
    """The pipeline's pack + precompact, then, where the sweep asks for the FEM, a SYNTHETIC
    compression history in place of the FEM (the test is of the sweep's book-keeping)."""
    from fem_app.pipeline import run

    stop = config.get("run", {}).get("stop_after", "compress")
    CALLS.append((directory.name, stop, resume))
    run({**config, "run": {**config.get("run", {}), "stop_after": "precompact"}}, directory, resume=resume)
    if stop == "compress":
        write_run(directory, synthetic_history(seed=config["pack"]["seed"]), friction=config["compress"]["friction"])


def test_only_the_asked_runs_get_the_fem(tmp_path, monkeypatch):
    study = STUDY.replace('shapes = ["ellipsoid", "sphere"]', 'shapes = ["sphere"]') + \
        'fem_frictions = [0.5]\nfem_seeds = [1]\nrunner = "test_study_sweep_precompact:fem_standin_runner"\n'
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(TABLES + study)
    out = tmp_path / "s"
    CALLS.clear()
    assert main(["study", "sweep", str(cfg), "-o", str(out)]) == 0
    assert sorted(c[:2] for c in CALLS) == [("sphere-f0-s1", "precompact"), ("sphere-f0-s2", "precompact"),
                                            ("sphere-f0.5-s1", "compress"), ("sphere-f0.5-s2", "precompact")]
    rows = {r["name"]: r for r in _csv(out / "runs.csv")}
    fem = rows["sphere-f0.5-s1"]
    assert fem["stages"] == "all"
    # its jamming fraction is still the DEM's; its von Mises columns come from the (stand-in) FEM history
    assert float(fem["jamming_fraction"]) == pytest.approx(
        _summary(out / "runs" / "sphere-f0.5-s1")["jamming_volume_fraction"], rel=1e-5)
    assert math.isfinite(float(fem["von_mises_p99_over_E_at_0.6"]))
    assert all(math.isnan(float(rows[n]["von_mises_p99_over_E_at_0.6"])) for n in rows if n != "sphere-f0.5-s1")
    curves = _csv(out / "curves.csv")
    assert {(c["shape"], float(c["friction"])) for c in curves} == {("sphere", 0.5)}
    settings = {float(s["friction"]): s for s in _csv(out / "settings.csv")}
    assert int(settings[0.5]["fem_runs"]) == 1 and int(settings[0.0]["fem_runs"]) == 0
    # asking later for the FEM of a DEM-only run continues its directory: pack and precompact are not redone
    stamp = (out / "runs" / "sphere-f0-s2" / "precompact" / "summary.json").stat().st_mtime_ns
    cfg.write_text(TABLES + study.replace("fem_frictions = [0.5]", "fem_frictions = [0.0, 0.5]")
                   .replace("fem_seeds = [1]", "fem_seeds = [1, 2]"))
    CALLS.clear()
    assert main(["study", "sweep", str(cfg), "-o", str(out)]) == 0
    assert sorted(CALLS) == [("sphere-f0-s1", "compress", True), ("sphere-f0-s2", "compress", True),
                             ("sphere-f0.5-s2", "compress", True)]
    assert (out / "runs" / "sphere-f0-s2" / "precompact" / "summary.json").stat().st_mtime_ns == stamp
    assert {r["stages"] for r in _csv(out / "index.csv")} == {"all"}


def test_plan_and_run_tables():
    cfg = StudyConfig(frictions=(0.0, 0.3, 1.0), shapes=("sphere",), seeds=(1, 2, 3), stages="precompact",
                      fem_frictions=(0.3,), fem_seeds=(2,))
    fem = [s.name for s in plan(cfg) if s.fem]
    assert fem == ["sphere-f0.3-s2"]
    base = {"pack": {"count": 5}, "precompact": {}, "compress": {"plate_travel": 0.1}, "study": {}}
    dem_only = setting_config(base, plan(cfg)[0])
    assert dem_only["run"] == {"stop_after": "precompact"} and dem_only["compress"]["friction"] == 0.0
    assert "run" not in setting_config(base, plan(cfg)[4])  # sphere-f0.3-s2: the whole pipeline
    everything = StudyConfig(frictions=(0.0, 0.3), shapes=("sphere",), seeds=(1,))
    assert all(s.fem for s in plan(everything))
    # fem_shapes: the FEM for the ellipsoids only, the DEM for both shapes
    shapes = StudyConfig(frictions=(0.0, 0.3), shapes=("ellipsoid", "sphere"), seeds=(1, 2), stages="precompact",
                         fem_frictions=(0.3,), fem_seeds=(1,), fem_shapes=("ellipsoid",))
    assert [s.name for s in plan(shapes) if s.fem] == ["ellipsoid-f0.3-s1"] and len(plan(shapes)) == 8


@pytest.mark.parametrize("study, tables, says", [
    ('stages = "precompact"\n', NO_PRECOMPACT, "study.stages = 'precompact' needs a [precompact] table"),
    ('stages = "dem"\n', TABLES, "study.stages"),
    ('stages = "precompact"\nfem_frictions = [0.3]\n', TABLES, "invalid 'study.fem_frictions': [0.3] not in"),
    ('fem_frictions = [0.5]\n', TABLES, "with stages = 'all' every run gets the FEM"),
    ('stages = "precompact"\nfem_seeds = [1]\n', TABLES, "give fem_frictions too"),
    ('stages = "precompact"\nfem_frictions = [0.5]\nfem_seeds = [7]\n', TABLES, "[7] not in study.seeds"),
    ('stages = "precompact"\nfem_frictions = [0.5]\nfem_shapes = ["ellipsoid"]\n', TABLES,
     "invalid 'study.fem_shapes': ['ellipsoid'] not in study.shapes"),
    ('stages = "precompact"\nfem_shapes = ["sphere"]\n', TABLES, "give fem_frictions too"),
    ('stages = "precompact"\n', TABLES.replace("frames_every = 0", "frames_every = 0\nfriction = 0.2"),
     "remove precompact.friction"),
    ('stages = "precompact"\n', TABLES.replace("plot = false", "plot = false\nstop_after = \"precompact\""),
     "'run.stop_after' is set in a sweep"),
])
def test_bad_sweep_settings_are_one_line_errors(tmp_path, capsys, study, tables, says):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(tables + '\n[study]\nfrictions = [0.0, 0.5]\nshapes = ["sphere"]\nseeds = [1, 2]\n' + study)
    out = tmp_path / "s"
    assert main(["study", "sweep", str(cfg), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fem-app: error:") and says in err and len(err.splitlines()) == 1, err
    assert not (out / "index.csv").exists()


FEM_TABLES = """[pack]
count = 10
volume_fraction = 0.3
box = [0.3, 0.3, 0.6]

[precompact]
frames_every = 0
past_jamming = 0.002

[mesh]
element_size = 1.0
grading = "contacts"
grading_size = 0.1

[compress]
plate_travel = 0.012
steps = 3
side_wall_friction = 0.0
regularisation = 1e-3
linear_solver = "mumps"
max_step = 0.2  # the single-body value, not the bed default 0.0125: 3 nominal steps keep the test short

[run]
plot = false
progress = false

[study]
stages = "precompact"
frictions = [0.1]
shapes = ["sphere"]
seeds = [4]
"""


@pytest.mark.slow
def test_fem_asked_later_continues_the_dem_run_with_the_real_pipeline(tmp_path):
    """The real FEM (about a minute on the shared machine): a DEM-only run, then the same run with
    fem_frictions; the second sweep meshes and compresses the DEM's hand-over packing in place."""
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(FEM_TABLES)
    out = tmp_path / "s"
    assert main(["study", "sweep", str(cfg), "-o", str(out)]) == 0
    run_dir = out / "runs" / "sphere-f0.1-s4"
    assert not (run_dir / "mesh.msh").exists()
    dem = _summary(run_dir)
    cfg.write_text(FEM_TABLES + "fem_frictions = [0.1]\n")
    assert main(["study", "sweep", str(cfg), "-o", str(out)]) == 0
    stages = json.loads((run_dir / "run.json").read_text())["stages"]
    assert stages["pack"]["skipped"] and stages["precompact"]["skipped"]
    assert not stages["mesh"]["skipped"] and not stages["compress"]["skipped"]
    assert json.loads((run_dir / "summary.json").read_text())["status"] == "completed"
    row = _csv(out / "runs.csv")[0]
    assert row["stages"] == "all"
    assert float(row["jamming_fraction"]) == pytest.approx(dem["jamming_volume_fraction"], rel=1e-5)
    assert [c["friction"] for c in _csv(out / "curves.csv")][:1] == ["0.1"]
