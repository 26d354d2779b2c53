"""``fem-app run CONFIG.toml``: pack -> mesh -> compress in one go, resume, bad input.

A tiny pipeline: 3 spheres in a small box, a short plate travel; checks the files of
every stage, that the compress history has the particle-contact columns, that the plate
force balances the bottom force plus the regularisation force, that ``--resume``
skips every finished stage without changing the results, and that bad configurations
give a one-line error (exit 2) without starting the run.
"""

import json

import pytest

from fem_app.cli.main import main
from fem_app.formats.history import read_rows
from fem_app.pack.packing import read_packing

TINY = """
[pack]
count = 3
shape = "sphere"
axes = [0.06, 0.06, 0.06]
box = [0.2, 0.2, 0.3]
seed = 2

[mesh]
element_size = 1.0

[compress]
plate_travel = 0.05
steps = 4
friction = 0.1
side_wall_friction = 0.0
regularisation = 1e-3
linear_solver = "mumps"
# single-body values, not the bed defaults: steps of up to 0.2 of the travel keep the test fast, and
# contact passes solved to the SNES tolerance keep the force balance below at 1e-6
max_step = 0.2
contact_pass_rtol = 1e-4
contact_pass_iterations = 0

[run]
plot = true
"""

FILES = ("config.json", "packing.csv", "packing.vtu", "mesh.msh", "mesh.json", "mesh.xdmf", "history.csv",
         "fields.xdmf", "fields.h5", "summary.json", "plate_force.png", "run.json")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    cfg = d / "tiny.toml"
    cfg.write_text(TINY)
    rc = main(["run", str(cfg), "-o", str(d / "out"), "-q"])
    return rc, cfg, d / "out"


def test_run_writes_every_stage(tiny_run):
    rc, _, out = tiny_run
    assert rc == 0
    for name in FILES:
        assert (out / name).is_file(), name
    assert len(read_packing(out / "packing.csv").centres) == 3
    mesh = json.loads((out / "mesh.json").read_text())
    assert mesh["count"] == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["particle_contact"] is True
    assert summary["config"]["friction"] == 0.1 and summary["box"] == [0.2, 0.2, 0.3]
    assert set(summary["timings_s"]) >= {"contact_search", "contact_assembly", "bulk_assembly", "linear_solve", "output"}
    rows = read_rows(out / "history.csv")
    assert rows[-1]["plate_displacement"] == pytest.approx(0.05)
    for r in rows:
        assert {"contact_pairs", "coordination_number", "max_penetration"} <= set(r)
        assert r["plate_force"] - r["bottom_force"] + r["stabilisation_force_z"] == pytest.approx(
            0.0, abs=1e-6 * max(1.0, rows[-1]["plate_force"]))
    fields = (out / "fields.xdmf").read_text()
    for name in ("u", "von_Mises", "contact_pressure", "particle_contact_pressure", "particle_id"):
        assert f'Name="{name}"' in fields, name
    assert (out / "plate_force.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    info = json.loads((out / "run.json").read_text())
    assert not any(s["skipped"] for s in info["stages"].values())


def test_resume_skips_finished_stages(tiny_run, capsys):
    rc, cfg, out = tiny_run
    before = (out / "history.csv").read_text(), (out / "packing.csv").read_text()
    assert main(["run", str(cfg), "-o", str(out), "--resume"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert all(s["skipped"] for s in info["stages"].values())
    assert ((out / "history.csv").read_text(), (out / "packing.csv").read_text()) == before
    assert "skipped" in capsys.readouterr().out


@pytest.mark.parametrize(
    "text, message",
    [
        (TINY + "\n[mystery]\nx = 1\n", "unknown table(s) [mystery]"),
        (TINY.replace("plate_travel = 0.05", ""), "no plate motion"),
        (TINY.replace("friction = 0.1", "friction = -1.0"), "compress.friction"),
        (TINY.replace("count = 3", "count = 3\ncolour = 1"), "colour"),
    ],
)
def test_bad_config_is_one_line_exit_2(tmp_path, capsys, text, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    assert main(["run", str(cfg), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()  # nothing written


def test_a_run_that_stops_after_precompact_needs_no_plate_motion():
    """[compress] without plate motion is refused only where the FEM runs."""
    import tomllib

    from fem_app.errors import ConfigError
    from fem_app.pipeline import parse_config

    config = tomllib.loads(TINY.replace("plate_travel = 0.05", ""))
    dem_only = parse_config({**config, "precompact": {}, "run": {**config.get("run", {}), "stop_after": "precompact"}})
    assert dem_only.run.stop_after == "precompact" and dem_only.compress.plate_travel is None
    with pytest.raises(ConfigError, match="no plate motion"):
        parse_config({**config, "precompact": {}})


def test_a_dem_only_run_reports_its_jamming_fraction(tmp_path, capsys):
    """The closing line of a run stopped after precompact gives the DEM's results (no NaN)."""
    cfg = tmp_path / "dem.toml"
    cfg.write_text('[pack]\ncount = 8\nshape = "sphere"\nvolume_fraction = 0.2\nbox = [0.3, 0.3, 0.6]\nseed = 1\n'
                   '[precompact]\nframes_every = 0\n[run]\nstop_after = "precompact"\nplot = false\n')
    assert main(["run", str(cfg), "-o", str(tmp_path / "out"), "-q"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    pre = json.loads((tmp_path / "out" / "precompact" / "summary.json").read_text())
    assert f"{pre['steps']} DEM steps, jamming volume fraction {pre['jamming_volume_fraction']:.4f}" in line
    assert "nan" not in line


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("per_rank", [4, 1])  # 3 particles: graph partition (the default), whole particles
def test_run_under_mpi_equals_serial(tmp_path, monkeypatch, per_rank):
    from mpi4py import MPI

    import fem_app.mesh.io

    monkeypatch.setattr(fem_app.mesh.io, "PARTICLES_PER_RANK_AUTO", per_rank)

    world = MPI.COMM_WORLD
    base = world.bcast(str(tmp_path), root=0)
    cfg = f"{base}/tiny.toml"
    if world.rank == 0:
        with open(cfg, "w") as f:
            f.write(TINY)
    world.barrier()
    assert main(["run", cfg, "-o", f"{base}/np", "-q"]) == 0
    if world.rank == 0:
        from fem_app.pipeline import run

        import tomllib

        with open(cfg, "rb") as f:
            run(tomllib.load(f), f"{base}/serial", comm=MPI.COMM_SELF)
    world.barrier()
    par, ser = read_rows(f"{base}/np/history.csv"), read_rows(f"{base}/serial/history.csv")
    assert len(par) == len(ser)
    # Parallel MUMPS is not bitwise reproducible (its dynamic scheduling), so the two runs agree to the
    # solver's tolerance, not to round-off: the residual is a nodal force vector converged to snes_atol, and
    # a displacement is known to snes_atol over the particles' stiffness E a. Before anything is loaded the
    # forces here are ~1e-7, the drag's remainder, so a relative tolerance alone would test noise.
    from fem_app.compress.config import CompressConfig

    defaults = CompressConfig()
    atol = defaults.snes_atol
    abs_tol = {"plate_force": atol, "bottom_force": atol, "volume_fraction": 1e-12,
               "max_penetration": atol / (defaults.youngs_modulus * 0.06)}
    for a, b in zip(ser, par):
        for k, tol in abs_tol.items():
            assert b[k] == pytest.approx(a[k], rel=1e-6, abs=tol), k
        assert b["contact_pairs"] == a["contact_pairs"]
