"""``fem-app run`` with a [precompact] table: pack -> precompact -> mesh -> compress.

The hand-over packing (jammed by the DEM, overlaps removed) meshes unchanged and the
FEM compression from it carries a load from plate to bottom from its first load step
(the rearrangement regime was done by the DEM), unlike a loose packing. The mesh is coarse
but refined at the contact points (grading = "contacts"), so the chords of the faceted
surfaces do not open gaps where the DEM found contacts.
"""

import json

from fem_app.cli.main import main
from fem_app.formats.history import read_rows
from fem_app.study.history import read_run
from fem_app.study.jamming import run_jamming

CONFIG = """
[pack]
count = 10
shape = "sphere"
volume_fraction = 0.3
box = [0.3, 0.3, 0.6]
seed = 4

[precompact]
frames_every = 0
past_jamming = 0.002

[mesh]
element_size = 1.0
grading = "contacts"
grading_size = 0.1

[compress]
plate_travel = 0.012
steps = 14
friction = 0.1
side_wall_friction = 0.0
regularisation = 1e-3
linear_solver = "mumps"
max_step = 0.0715  # not the bed default 0.0125: 14 nominal steps keep the test fast (the jamming criterion needs >= 13 rows)

[run]
plot = false
"""


def test_run_with_precompact_loads_bed_from_first_step(tmp_path, capsys):
    cfg = tmp_path / "pc.toml"
    cfg.write_text(CONFIG.replace("plot = false", "plot = true"))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "-o", str(out)]) == 0
    pre = json.loads((out / "precompact" / "summary.json").read_text())
    assert pre["status"] == "completed"
    assert pre["friction"]["particle"] == 0.1 and pre["friction"]["side_wall"] == 0.0  # from [compress]
    run = json.loads((out / "run.json").read_text())
    assert "precompact" in run["stages"]
    # loaded from plate to bottom within 3 % plate strain (the loose bed at 0.3 would need about
    # 30 % to reach its jamming fraction 0.44); the slack left is the hand-over gap and shrink plus
    # the chords of the faceted mesh (measured: bottom load from 1.8 % strain)
    rows = read_rows(out / "history.csv")
    assert rows[1]["plate_force"] > 0.0
    assert rows[-1]["bottom_force"] > 0.0
    assert rows[-1]["plate_displacement"] <= 0.03 * pre["box"][2] + 1e-12
    # the protocol figure (DEM, then FEM) and the hand-over check: the FEM's own onset of load
    # transmission lies inside the FEM's range, and the printed line names both fractions
    assert run["protocol_plot"] == "protocol.png" and (out / "protocol.png").stat().st_size > 0
    onset = run_jamming(read_run(out)).fraction
    assert rows[0]["volume_fraction"] <= onset <= rows[-1]["volume_fraction"]
    said = capsys.readouterr().out
    assert f"FEM onset of load transmission {onset:.4f}; DEM jamming fraction {pre['jamming_volume_fraction']:.4f}" in said
    # resume skips every finished stage
    assert main(["run", str(cfg), "-o", str(out), "-q", "--resume"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert all(v["skipped"] for v in run["stages"].values())


def test_run_resumes_an_interrupted_dem_from_its_checkpoint(tmp_path, monkeypatch, capsys):
    import fem_app.precompact.runner as runner
    real, saved = runner.save_checkpoint, []

    def interrupt(path, *args, **kw):  # the first checkpoint is written, then Ctrl-C
        real(path, *args, **kw)
        saved.append(path)
        raise KeyboardInterrupt

    cfg = tmp_path / "pc.toml"
    cfg.write_text(CONFIG.replace("frames_every = 0", "frames_every = 0\ncheckpoint_seconds = 0.2")
                   .replace("plate_travel = 0.012\nsteps = 3", "plate_travel = 0.004\nsteps = 1"))
    out = tmp_path / "out"
    monkeypatch.setattr(runner, "save_checkpoint", interrupt)
    assert main(["run", str(cfg), "-o", str(out)]) == 130
    assert saved and (out / "precompact" / "checkpoint.npz").is_file()
    assert not (out / "precompact" / "summary.json").exists() and not (out / "mesh.msh").exists()
    monkeypatch.setattr(runner, "save_checkpoint", real)
    capsys.readouterr()
    assert main(["run", str(cfg), "-o", str(out), "--resume"]) == 0
    printed = capsys.readouterr()
    assert "continuing from precompact/checkpoint.npz" in printed.out
    pre = json.loads((out / "precompact" / "summary.json").read_text())
    assert pre["status"] == "completed" and not (out / "precompact" / "checkpoint.npz").exists()
    assert read_rows(out / "history.csv")[-1]["plate_force"] > 0.0
