"""demos/paraview_fields.py opens a real run's fields in ParaView and keeps only the chosen particles."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fem_app.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView (Debian python3-paraview) not installed")
def test_paraview_script_selects_particles(tmp_path):
    assert main(["pack", "-o", str(tmp_path / "p.csv"), "--count", "3", "--box", "0.4", "0.4", "0.4",
                 "--volume-fraction", "0.15", "--seed", "1", "-q"]) == 0
    assert main(["mesh", str(tmp_path / "p.csv"), "-o", str(tmp_path / "m.msh")]) == 0
    assert main(["compress", str(tmp_path / "m.msh"), "-o", str(tmp_path / "res"), "--plate-travel", "0.02",
                 "--steps", "2"]) == 0
    cells = json.loads((tmp_path / "m.json").read_text())["cells_per_tag"]
    res = subprocess.run(["pvpython", str(ROOT / "demos" / "paraview_fields.py"), str(tmp_path / "res" / "fields.xdmf"),
                          "--particles", "2", "--no-render"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout
    assert f"cells: {cells['2']}" in out
    assert "particle_id range: (2.0, 2.0)" in out
