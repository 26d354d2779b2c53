"""``fem-app compress``: a run from a mesh-stage mesh, flags over config keys, bad input."""

import json

import pytest

from fem_app.cli.main import main
from fem_app.formats.history import read_rows
from support.lattice import lattice_packing
from fem_app.mesh.pipeline import mesh_packing

R = 0.05  # a sphere of radius R, 0.0025 from every wall (lattice spacing 1.05)


@pytest.fixture(scope="module")
def sphere_mesh(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "sphere.msh"
    mesh_packing(lattice_packing(1, axes=(R, R, R), seed=1), path)
    return path


def test_cli_run_with_config_and_flags(sphere_mesh, tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text("[compress]\nplate_travel = 0.008\nsteps = 2\nyoungs_modulus = 500.0\n")
    out = tmp_path / "res"
    rc = main(["compress", str(sphere_mesh), "--config", str(cfg), "-o", str(out),
               "--youngs-modulus", "2000", "--friction", "0.2", "--steps", "3"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    c = summary["config"]
    assert c["youngs_modulus"] == 2000.0 and c["friction"] == 0.2 and c["steps"] == 3  # flags win
    assert c["plate_travel"] == 0.008  # from the file
    rows = read_rows(out / "history.csv")
    assert rows[-1]["plate_displacement"] == pytest.approx(0.008)
    assert rows[-1]["plate_force"] > 0 and rows[-1]["bottom_force"] > 0
    printed = capsys.readouterr().out
    assert "step" in printed and "F_plate" in printed and "completed" in printed


BAD = [
    (["--plate-travel", "0.01", "--friction", "-0.1"], "compress.friction"),
    (["--plate-travel", "0.01", "--youngs-modulus", "0"], "compress.youngs_modulus"),
    (["--plate-travel", "0.01", "--poisson-ratio", "0.5"], "compress.poisson_ratio"),
    (["--plate-travel", "0.01", "--poisson-ratio", "-1"], "compress.poisson_ratio"),
    (["--plate-travel", "0.2"], "inverting elements"),
    (["--final-volume-fraction", "0.01"], "below the initial volume fraction"),
    ([], "no plate motion"),
    (["--plate-travel", "0.01", "--factor-reuse"], "compress.factor_reuse"),
    (["--plate-travel", "0.01", "--contact-pass-iterations", "-1"], "compress.contact_pass_iterations"),
]


@pytest.mark.parametrize("flags, message", BAD)
def test_bad_input_one_line_exit_2_nothing_written(sphere_mesh, tmp_path, capsys, flags, message):
    out = tmp_path / "res"
    assert main(["compress", str(sphere_mesh), "-o", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fem-app: error:") and message in err and "\n" not in err
    assert not out.exists()


def test_unknown_config_key(sphere_mesh, tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text("[compress]\nplate_travel = 0.004\nyoung = 3.0\n")
    assert main(["compress", str(sphere_mesh), "--config", str(cfg), "-o", str(tmp_path / "res")]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'compress.young'" in err
    assert not (tmp_path / "res").exists()


def test_missing_and_malformed_mesh(tmp_path, capsys):
    assert main(["compress", str(tmp_path / "none.msh"), "-o", str(tmp_path / "a"), "--plate-travel", "0.1"]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.msh"
    bad.write_text("this is not a mesh\n")
    assert main(["compress", str(bad), "-o", str(tmp_path / "b"), "--plate-travel", "0.1"]) == 2
    assert "fem-app: error:" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_resume_without_checkpoint(sphere_mesh, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["compress", str(sphere_mesh), "-o", str(out), "--plate-travel", "0.004", "--resume"]) == 2
    assert "no checkpoint.npz" in capsys.readouterr().err
    assert not out.exists()


def test_killed_run_resumes_to_the_same_history(sphere_mesh, tmp_path):
    """SIGKILL a run after a few steps, resume it: same history as an uninterrupted run."""
    import signal
    import subprocess
    import sys
    import time

    args = [sys.executable, "-m", "fem_app.cli.main", "compress", str(sphere_mesh),
            "--plate-travel", "0.008", "--steps", "8", "-q"]
    full = subprocess.run(args + ["-o", str(tmp_path / "full")], capture_output=True, text=True)
    # full diagnostics: this plain run once exited 1 in a fresh-clone CI run on a loaded machine
    assert full.returncode == 0, (full.returncode, full.stdout[-3000:], full.stderr[-3000:])
    proc = subprocess.Popen(args + ["-o", str(tmp_path / "killed")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    history = tmp_path / "killed" / "history.csv"
    # no deadline on reaching step 4: on a loaded machine it can take minutes (the uninterrupted run
    # above bounds it), and a deadline that lets the run finish fails the test for the wrong reason
    while proc.poll() is None:
        if history.exists() and len(history.read_text().splitlines()) >= 5:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.02)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    res = subprocess.run(args + ["-o", str(tmp_path / "killed"), "--resume"], capture_output=True, text=True)
    # full diagnostics: this resume once exited 1 with an empty stderr in a fresh-clone CI run
    assert res.returncode == 0, (res.returncode, res.stdout[-3000:], res.stderr[-3000:],
                                 sorted(p.name for p in (tmp_path / "killed").iterdir()))
    full, resumed = read_rows(tmp_path / "full" / "history.csv"), read_rows(history)
    assert len(full) == len(resumed)
    # Agreement to solver tolerance, measured against each column's scale over the run: while the
    # sphere floats its forces, stresses and strain energy are round-off sized, and the step that is
    # recomputed after the kill reproduces them only to round-off (the proximal stabilisation passes
    # re-centre the drag of the floating body, so round-off is not damped as with a fixed anchor).
    # stabilisation_ratio = stabilisation_work / strain_energy divides by that round-off, so only
    # its two factors are compared.
    scale = {k: max(abs(r[k]) for r in full) for k in full[0]}
    for k in scale:  # every force against the run's force scale
        if "force" in k:
            scale[k] = max(scale[k], scale["plate_force"])
    for a, b in zip(full, resumed):
        for k, v in a.items():
            if k == "stabilisation_ratio":
                continue
            tol = 1e-3 if k == "strain_energy" or "von_mises" in k else 1e-9
            assert b[k] == pytest.approx(v, rel=tol, abs=max(1e-14, 1e-9 * scale[k])), k
