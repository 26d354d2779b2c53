"""Results directories: no silent overwrite, no resume with other physics, truthful status after a signal.

One sphere (a few hundred dofs) compressed in a few load steps; each CLI call takes seconds.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fem_app.cli.main import main
from fem_app.formats.history import read_rows
from fem_app.errors import ConfigError
from support.lattice import lattice_packing
from fem_app.mesh.pipeline import mesh_packing

R = 0.05
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def sphere_mesh(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "sphere.msh"
    mesh_packing(lattice_packing(1, axes=(R, R, R), seed=1), path)
    return path


def _compress(mesh, out, *flags):
    return main(["compress", str(mesh), "-o", str(out), "--plate-travel", "0.004", "-q", *flags])


def test_completed_run_is_not_overwritten_without_overwrite(sphere_mesh, tmp_path, capsys):
    out = tmp_path / "res"
    assert _compress(sphere_mesh, out, "--steps", "2") == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    capsys.readouterr()
    assert _compress(sphere_mesh, out, "--steps", "2", "--youngs-modulus", "50") == 2
    err = capsys.readouterr().err
    assert "holds a completed run" in err and "--overwrite" in err and len(err.splitlines()) == 1
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # untouched
    # --overwrite replaces it, with nothing of the old run left (its log included); an unknown
    # PETSc option is reported in summary.json
    assert _compress(sphere_mesh, out, "--steps", "2", "--youngs-modulus", "50", "--overwrite",
                     "--petsc-options", "ksp_no_such_knob 3") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["youngs_modulus"] == 50.0 and summary["status"] == "completed"
    assert summary["petsc_options_unused"] == ["ksp_no_such_knob"]
    log = (out / "compress.log").read_text()
    assert log.count("compress: 1 rank(s)") == 1 and "ksp_no_such_knob" in log


def test_resume_refuses_changed_physics_and_accepts_step_control(sphere_mesh, tmp_path, capsys):
    from fem_app.compress.config import CompressConfig
    from fem_app.compress.runner import run_compression
    from fem_app.mesh.io import load_mesh

    out = tmp_path / "res"
    m = load_mesh(sphere_mesh)
    cfg = CompressConfig(plate_travel=0.004, steps=4, max_step=0.25)
    run_compression(m.mesh, m.cell_tags, m.facet_tags, m.box, cfg, out, max_steps=1, progress=False)
    assert json.loads((out / "summary.json").read_text())["status"] == "paused"
    rows = read_rows(out / "history.csv")
    for flags, key in ((["--youngs-modulus", "50"], "compress.youngs_modulus (1000.0 -> 50.0)"),
                       (["--friction", "0.5"], "compress.friction (0.0 -> 0.5)"),
                       (["--plate-travel", "0.008"], "compress.plate_travel")):
        assert main(["compress", str(sphere_mesh), "-o", str(out), "-q", "--resume", "--steps", "4",
                     "--max-step", "0.25", "--plate-travel", "0.004", *flags]) == 2
        err = capsys.readouterr().err
        assert key in err and len(err.splitlines()) == 1, err
        assert read_rows(out / "history.csv") == rows  # nothing appended
    # step control and output cadence may change: the run completes
    assert main(["compress", str(sphere_mesh), "-o", str(out), "-q", "--resume", "--plate-travel", "0.004",
                 "--max-step", "0.25", "--steps", "8", "--min-step", "1e-5", "--checkpoint-every", "2"]) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert read_rows(out / "history.csv")[-1]["plate_displacement"] == pytest.approx(0.004)
    assert _compress(sphere_mesh, out, "--resume", "--overwrite") == 2  # exclusive
    assert "exclude each other" in capsys.readouterr().err


def test_sigterm_leaves_a_truthful_summary_and_the_run_resumes(sphere_mesh, tmp_path):
    out = tmp_path / "res"
    args = [sys.executable, "-m", "fem_app.cli.main", "compress", str(sphere_mesh), "-o", str(out),
            "--plate-travel", "0.008", "--steps", "10", "--max-step", "0.1", "-q"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    history = out / "history.csv"
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        if history.exists() and len(history.read_text().splitlines()) >= 3:
            proc.send_signal(signal.SIGTERM)
            break
        time.sleep(0.02)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "fem-app: interrupted" and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "--resume" in summary["message"]
    res = subprocess.run(args + ["--resume"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


def test_run_checks_stages_against_each_other_before_packing():
    from fem_app.pipeline import check_stages, parse_config

    base = {"pack": {"count": 2, "shape": "sphere", "axes": [0.05, 0.05, 0.05], "box": [0.2, 0.2, 0.3]}}
    # particle volume 2 * 4/3 pi 0.05^3 = 1.05e-3: the bed fills the 0.2 x 0.2 base up to 0.026
    check_stages(parse_config({**base, "compress": {"plate_travel": 0.27}}))
    with pytest.raises(ConfigError, match=r"compress\.plate_travel.*below 0\.27"):
        check_stages(parse_config({**base, "compress": {"plate_travel": 0.28}}))
    with pytest.raises(ConfigError, match=r"compress\.final_volume_fraction.*0\.0873"):
        check_stages(parse_config({**base, "compress": {"final_volume_fraction": 0.05}}))
    travel = {"compress": {"plate_travel": 0.1}}
    with pytest.raises(ConfigError, match=r"pack\.hard_core"):
        check_stages(parse_config({"pack": {**base["pack"], "hard_core": 0.5}, **travel}))
    with pytest.raises(ConfigError, match=r"pack\.shell_penetrable"):
        check_stages(parse_config({"pack": {**base["pack"], "shell_thickness": 0.01}, **travel}))
    check_stages(parse_config({"pack": {**base["pack"], "shell_thickness": 0.01, "shell_penetrable": False}, **travel}))


def test_run_resume_refuses_another_packing_or_mesh(tmp_path):
    from fem_app.config import to_mapping
    from fem_app.fileio import json_text
    from fem_app.pipeline import TABLES, check_resume_config, parse_config

    base = {"pack": {"count": 2, "seed": 1}, "compress": {"plate_travel": 0.1, "steps": 10}}
    cfg = parse_config(base)
    (tmp_path / "config.json").write_text(json_text({t: to_mapping(getattr(cfg, t)) for t in TABLES
                                                      if getattr(cfg, t) is not None}))
    check_resume_config(tmp_path, parse_config({**base, "compress": {"plate_travel": 0.1, "steps": 40}}))
    with pytest.raises(ConfigError, match=r"pack\.seed \(1 -> 2\)"):
        check_resume_config(tmp_path, parse_config({**base, "pack": {"count": 2, "seed": 2}}))
    with pytest.raises(ConfigError, match=r"mesh\.element_size"):
        check_resume_config(tmp_path, parse_config({**base, "mesh": {"element_size": 0.3}}))
    with pytest.raises(ConfigError, match=r"compress\.regularisation"):
        check_resume_config(tmp_path, parse_config({**base, "compress": {"plate_travel": 0.1, "regularisation": 1.0}}))


def test_overwrite_removes_the_stage_subdirectories_of_a_run(tmp_path):
    """--overwrite must not leave a completed precompact/ behind: a new run would skip its DEM stage."""
    from fem_app.compress.checkpoint import RUN_FILES, prepare_results_dir
    from fem_app.pipeline import PIPELINE_FILES

    out = tmp_path / "run"
    (out / "precompact").mkdir(parents=True)
    (out / "precompact" / "summary.json").write_text('{"status": "completed"}')
    (out / "summary.json").write_text('{"status": "completed"}')
    (out / "notes.txt").write_text("the user's own file")
    prepare_results_dir(out, resume=False, overwrite=True, files=RUN_FILES + PIPELINE_FILES)
    assert not (out / "precompact").exists() and not (out / "summary.json").exists()
    assert (out / "notes.txt").read_text() == "the user's own file"


def test_lu_options_of_kept_factorisations_are_not_reported_unread(sphere_mesh, tmp_path):
    # with factor_reuse the LU options reach PETSc through the kept LU's own KSP (the SNES's PC is
    # a python PC): they are read and must not be reported as unused, while a misspelt one still is
    out = tmp_path / "res"
    assert _compress(sphere_mesh, out, "--steps", "2", "--linear-solver", "mumps", "--factor-reuse",
                     "--petsc-options", "pc_factor_mat_solver_type petsc", "pc_factor_mat_ordering_type amd",
                     "pc_factor_no_such_knob 1") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["lu_factorisations"] >= 1
    assert summary["petsc_options_unused"] == ["pc_factor_no_such_knob"]
