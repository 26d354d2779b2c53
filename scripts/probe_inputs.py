#!/usr/bin/env python3
"""Probe every ``fem-app`` stage with bad inputs; fail on a traceback, a hang, exit 0 or a leftover file.

Each probe runs one command line in a fresh working directory (``fem-app`` as
``python -m fem_app.cli.main``, under ``mpirun -n 2`` for the MPI probes) with a timeout,
and passes when

* the exit status is the expected one (2 for a user's mistake unless the probe says otherwise),
* the first line of stderr is ``fem-app: error: ...`` naming what the probe expects,
* no ``Traceback`` appears on the terminal and no error log was written (a log means exit 1),
* no file appeared or changed in the working directory or the shared fixtures (apart from
  the files a probe declares).

Usage::

    .venv/bin/python scripts/probe_inputs.py            # every serial probe
    .venv/bin/python scripts/probe_inputs.py --fast     # the quick ones (the test suite runs these)
    .venv/bin/python scripts/probe_inputs.py --mpi      # also the mpirun -n 2 probes
    .venv/bin/python scripts/probe_inputs.py -k compress --verbose

Exit status 0 when every probe passed, 1 otherwise (one line per probe is printed).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
TIMEOUT_S = 120.0

TINY_RUN = """
[pack]
count = 2
shape = "sphere"
axes = [0.05, 0.05, 0.05]
box = [0.2, 0.2, 0.3]
seed = 1

[mesh]
element_size = 1.0

[compress]
plate_travel = 0.02
steps = 2
linear_solver = "mumps"

[run]
plot = false
"""

# one AFM measurement: the cap of height 1.5 of the ellipsoid (16.84, 13.72, 11.89) (fem_app.pack.afm.cap_measurements)
AFM = "a_star,b_star,h,R1,R2\n8.187728915332602,6.670762512966943,1.5,23.850765349032798,15.83165685449958\n"


@dataclasses.dataclass
class Probe:
    name: str
    argv: list[str]  # fem-app arguments; "{F}" is the fixtures directory
    expect: str = ""  # text the error line must contain
    rc: int = 2
    fast: bool = True
    mpi: int = 0  # ranks (0: serial)
    setup: Callable[[Path, Path], None] | None = None  # (workdir, fixtures)
    allowed: tuple[str, ...] = ()  # files the probe may create or change in workdir


def _write(rel: str, text: str | bytes):
    def setup(work: Path, fixtures: Path) -> None:
        p = work / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return setup


def _copy(src: str, dst: str):
    def setup(work: Path, fixtures: Path) -> None:
        s = fixtures / src
        (shutil.copytree if s.is_dir() else shutil.copy)(s, work / dst)
    return setup


def _chain(*fns):
    def setup(work: Path, fixtures: Path) -> None:
        for fn in fns:
            fn(work, fixtures)
    return setup


def _packing_with(text_fn):
    """A copy of the fixture packing edited by ``text_fn(text) -> text``."""
    def setup(work: Path, fixtures: Path) -> None:
        (work / "p.csv").write_text(text_fn((fixtures / "one.csv").read_text()))
    return setup


def _run_config(edit=lambda t: t, name="c.toml"):
    return _write(name, edit(TINY_RUN))


MESH = "{F}/mesh/one.msh"
# one Table-2 ellipsoid (0.0767, 0.0604, 0.0515) in the middle of a 0.3 x 0.3 x 0.3 box
ELLIPSOID_PACKING = """# fem_app packing v1
# box = 0.3 0.3 0.3
# seed = 1
# count = 1
id,x,y,z,a,b,c,qw,qx,qy,qz
1,0.15,0.15,0.15,0.0767,0.0604,0.0515,1.0,0.0,0.0,0.0
"""
BINARY = bytes(range(256)) * 8


def probes() -> list[Probe]:
    P = Probe
    out = [
        # ---------------------------------------------------------------- pack
        P("pack-out-under-file", ["pack", "-o", "/etc/passwd/x.csv", "--count", "1"], "/etc/passwd"),
        P("pack-out-is-dir", ["pack", "-o", "d", "--count", "1"], "directory", setup=_write("d/keep", "")),
        P("pack-out-is-config", ["pack", "-o", "c.toml", "--config", "c.toml"], "input",
          setup=_write("c.toml", "[pack]\ncount = 1\n")),
        P("pack-out-unwritable", ["pack", "-o", "/proc/fem_app_probe.csv", "--count", "1"], "/proc"),
        P("pack-seed-negative", ["pack", "-o", "p.csv", "--seed", "-1"], "pack.seed"),
        P("pack-count-huge", ["pack", "-o", "p.csv", "--count", "1000000000"], "memory"),
        P("pack-count-overflow", ["pack", "-o", "p.csv", "--count", "99999999999999999999999"], "pack.count"),
        P("pack-box-inf", ["pack", "-o", "p.csv", "--box", "1", "1", "inf"], "pack.box"),
        P("pack-gap-nan", ["pack", "-o", "p.csv", "--gap", "nan"], "pack.gap"),
        P("pack-axes-1e400", ["pack", "-o", "p.csv", "--axes", "1e400", "1", "1"], "pack.axes"),
        P("pack-time-limit-inf", ["pack", "-o", "p.csv", "--time-limit", "inf"], "pack.time_limit"),
        P("pack-toml-overflow", ["pack", "-o", "p.csv", "--config", "c.toml"], "pack.box",
          setup=_write("c.toml", "[pack]\nbox = [1.0, 1.0, 1e400]\n")),
        P("pack-config-missing", ["pack", "-o", "p.csv", "--config", "none.toml"], "not found"),
        P("pack-config-is-dir", ["pack", "-o", "p.csv", "--config", "d"], "d", setup=_write("d/keep", "")),
        P("pack-config-binary", ["pack", "-o", "p.csv", "--config", "b.toml"], "b.toml", setup=_write("b.toml", BINARY)),
        # ---------------------------------------------------------------- afm
        P("afm-out-is-input", ["afm", "a.csv", "-o", "a.csv"], "input", setup=_write("a.csv", AFM)),
        P("afm-out-under-file", ["afm", "a.csv", "-o", "/etc/passwd/x.csv"], "/etc/passwd", setup=_write("a.csv", AFM)),
        P("afm-out-is-dir", ["afm", "a.csv", "-o", "d"], "directory",
          setup=_chain(_write("a.csv", AFM), _write("d/keep", ""))),
        P("afm-input-is-dir", ["afm", "d"], "d", setup=_write("d/keep", "")),
        P("afm-input-binary", ["afm", "b.csv"], "b.csv", setup=_write("b.csv", BINARY)),
        # ---------------------------------------------------------------- mesh
        P("mesh-count-mismatch", ["mesh", "p.csv", "-o", "m.msh"], "count",
          setup=_packing_with(lambda t: t.replace("# count = 1", "# count = 5"))),
        P("mesh-bad-seed-header", ["mesh", "p.csv", "-o", "m.msh"], "seed",
          setup=_packing_with(lambda t: t.replace("# seed = 1", "# seed = abc"))),
        P("mesh-input-is-dir", ["mesh", "d", "-o", "m.msh"], "d", setup=_write("d/keep", "")),
        P("mesh-input-binary", ["mesh", "b.csv", "-o", "m.msh"], "b.csv", setup=_write("b.csv", BINARY)),
        P("mesh-out-under-file", ["mesh", "{F}/one.csv", "-o", "/etc/passwd/m.msh"], "/etc/passwd"),
        P("mesh-out-is-dir", ["mesh", "{F}/one.csv", "-o", "d.msh"], "directory", setup=_write("d.msh/keep", "")),
        P("mesh-element-size-inf", ["mesh", "{F}/one.csv", "-o", "m.msh", "--element-size", "inf"], "mesh.element_size"),
        P("mesh-element-size-2-too-coarse", ["mesh", "p.csv", "-o", "m.msh", "--element-size", "2"],
          "mesh.element_size", setup=_write("p.csv", ELLIPSOID_PACKING)),
        P("mesh-toml-overflow", ["mesh", "{F}/one.csv", "-o", "m.msh", "--config", "c.toml"], "mesh.grading_radius",
          setup=_write("c.toml", "[mesh]\ngrading_radius = 1e400\n")),
        # ---------------------------------------------------------------- precompact
        P("precompact-out-under-file", ["precompact", "{F}/one.csv", "-o", "/etc/passwd/x"], "/etc/passwd"),
        P("precompact-out-is-input", ["precompact", "p.csv", "-o", "p.csv"], "not a directory",
          setup=_write("p.csv", ELLIPSOID_PACKING)),
        P("precompact-foreign-dir", ["precompact", "{F}/one.csv", "-o", "d"], "--overwrite",
          setup=_write("d/notes.txt", "mine")),
        P("precompact-input-is-dir", ["precompact", "d", "-o", "r"], "d", setup=_write("d/keep", "")),
        P("precompact-input-binary", ["precompact", "b.csv", "-o", "r"], "b.csv", setup=_write("b.csv", BINARY)),
        P("precompact-friction-inf", ["precompact", "{F}/one.csv", "-o", "r", "--friction", "inf"],
          "precompact.friction"),
        P("precompact-toml-1e400", ["precompact", "{F}/one.csv", "-o", "r", "--config", "c.toml"], "precompact.density",
          setup=_write("c.toml", "[precompact]\ndensity = 1e400\n")),
        P("precompact-resume-without-checkpoint", ["precompact", "{F}/one.csv", "-o", "r", "--resume"], "checkpoint"),
        P("precompact-resume-and-overwrite", ["precompact", "{F}/one.csv", "-o", "d", "--resume", "--overwrite"],
          "exclude", setup=_write("d/notes.txt", "mine")),
        # ---------------------------------------------------------------- compress (no solve)
        P("compress-out-under-file", ["compress", MESH, "-o", "/etc/passwd/x", "--plate-travel", "0.01"], "/etc/passwd"),
        P("compress-out-is-file", ["compress", MESH, "-o", "f", "--plate-travel", "0.01"], "not a directory",
          setup=_write("f", "x")),
        P("compress-out-is-input", ["compress", MESH, "-o", "{F}/mesh", "--plate-travel", "0.01"], "not empty"),
        P("compress-friction-inf", ["compress", MESH, "-o", "r", "--plate-travel", "0.01", "--friction", "inf"],
          "compress.friction"),
        P("compress-modulus-1e300", ["compress", MESH, "-o", "r", "--plate-travel", "0.01",
                                     "--youngs-modulus", "1e300"], "compress.youngs_modulus"),
        P("compress-toml-1e400", ["compress", MESH, "-o", "r", "--config", "c.toml"], "compress.youngs_modulus",
          setup=_write("c.toml", "[compress]\nplate_travel = 0.01\nyoungs_modulus = 1e400\n")),
        P("compress-checkpoint-every-0", ["compress", MESH, "-o", "r", "--plate-travel", "0.01",
                                          "--checkpoint-every", "0"], "compress.checkpoint_every"),
        P("compress-snes-max-it-overflow", ["compress", MESH, "-o", "r", "--plate-travel", "0.01",
                                            "--snes-max-it", "99999999999"], "compress.snes_max_it"),
        P("compress-mesh-is-dir", ["compress", "d", "-o", "r", "--plate-travel", "0.01"], "d",
          setup=_write("d/keep", "")),
        P("compress-mesh-binary", ["compress", "b.msh", "-o", "r", "--plate-travel", "0.01"], "b.json",
          setup=_write("b.msh", BINARY)),
        P("compress-xdmf-without-h5", ["compress", "m/one.xdmf", "-o", "r", "--plate-travel", "0.01"], ".h5",
          setup=_chain(_copy("mesh", "m"), lambda w, f: (w / "m" / "one.h5").unlink())),
        P("compress-existing-run", ["compress", MESH, "-o", "done", "--plate-travel", "0.004", "--steps", "1"],
          "--overwrite", setup=_copy("done", "done"), fast=False),
        P("compress-foreign-dir", ["compress", MESH, "-o", "d", "--plate-travel", "0.004", "--steps", "1"],
          "--overwrite", setup=_write("d/notes.txt", "mine")),
        P("compress-resume-changed-modulus", ["compress", MESH, "-o", "done", "--plate-travel", "0.004", "--steps", "1",
                                              "--resume", "--youngs-modulus", "50"], "compress.youngs_modulus",
          setup=_copy("done", "done"), fast=False),
        # ---------------------------------------------------------------- run
        P("run-travel-beyond-box", ["run", "c.toml", "-o", "r"], "plate_travel",
          setup=_run_config(lambda t: t.replace("plate_travel = 0.02", "plate_travel = 0.5"))),
        P("run-final-vf-below-initial", ["run", "c.toml", "-o", "r"], "final_volume_fraction",
          setup=_run_config(lambda t: t.replace("plate_travel = 0.02", "final_volume_fraction = 0.01"))),
        P("run-particles-too-large", ["run", "c.toml", "-o", "r"], "too large",
          setup=_run_config(lambda t: t.replace("axes = [0.05, 0.05, 0.05]", "axes = [0.12, 0.12, 0.12]")
                            .replace("count = 2", "count = 1"))),
        P("run-mesh-too-coarse", ["run", "c.toml", "-o", "r"], "mesh.element_size", fast=False,
          setup=_run_config(lambda t: t.replace('shape = "sphere"\naxes = [0.05, 0.05, 0.05]', "axes = [0.06, 0.05, 0.04]")
                            .replace("element_size = 1.0", "element_size = 2.0"))),
        P("run-out-under-file", ["run", "c.toml", "-o", "/etc/passwd/x"], "/etc/passwd", setup=_run_config()),
        P("run-out-is-config", ["run", "c.toml", "-o", "c.toml"], "c.toml", setup=_run_config()),
        P("run-config-is-dir", ["run", "d", "-o", "r"], "d", setup=_write("d/keep", "")),
        P("run-friction-inf", ["run", "c.toml", "-o", "r"], "compress.friction",
          setup=_run_config(lambda t: t.replace("[compress]", "[compress]\nfriction = inf"))),
        P("run-seed-negative", ["run", "c.toml", "-o", "r"], "pack.seed",
          setup=_run_config(lambda t: t.replace("seed = 1", "seed = -1"))),
        # ---------------------------------------------------------------- study
        P("study-report-missing", ["study", "report", "none"], "none"),
        P("study-report-out-under-file", ["study", "report", "s", "-o", "/etc/passwd/x"], "/etc/passwd",
          setup=_write("s/index.csv", "name\n")),
        P("study-jamming-dir-without-history", ["study", "jamming", "d"], "history", setup=_write("d/keep", "")),
        P("study-jamming-binary", ["study", "jamming", "h.csv"], "h.csv", setup=_write("h.csv", BINARY)),
        P("study-jamming-box-inf", ["study", "jamming", "h.csv", "--box", "1", "1", "inf"], "box",
          setup=_write("h.csv", "step\n")),
        P("study-design-friction-inf", ["study", "design", "--pressure", "1 MPa", "--friction", "inf",
                                        "--curves", "c.csv"], "friction"),
        P("study-design-pressure-1e400", ["study", "design", "--pressure", "1e400 MPa", "--friction", "0.1",
                                          "--curves", "c.csv"], "positive and finite"),
        P("study-design-curves-dir", ["study", "design", "--pressure", "1 MPa", "--friction", "0.1",
                                      "--curves", "d"], "d", setup=_write("d/keep", "")),
        P("study-design-curves-binary", ["study", "design", "--pressure", "1 MPa", "--friction", "0.1",
                                         "--curves", "b.csv"], "b.csv", setup=_write("b.csv", BINARY)),
        P("study-calibrate-data-dir", ["study", "calibrate", "d", "--curves", "c.csv"], "d", setup=_write("d/keep", "")),
        P("study-calibrate-modulus-factor-inf", ["study", "calibrate", "x.csv", "--curves", "c.csv",
                                                 "--modulus-factor", "inf"], "modulus-factor"),
        P("study-sweep-out-under-file", ["study", "sweep", "c.toml", "-o", "/etc/passwd/x"], "/etc/passwd",
          setup=_write("c.toml", "[study]\nfrictions = [0.0]\nshapes = ['sphere']\nseeds = [1]\n")),
        P("study-sweep-seed-negative", ["study", "sweep", "c.toml", "-o", "s"], "study.seeds",
          setup=_write("c.toml", "[study]\nseeds = [-1]\n")),
        P("study-sweep-all-failed", ["study", "sweep", "c.toml", "-o", "s"], "0 of 2 runs done", rc=4,
          setup=_write("c.toml", TINY_RUN.replace("axes = [0.05, 0.05, 0.05]", "axes = [0.15, 0.15, 0.15]")
                       + "[study]\nfrictions = [0.0, 0.5]\nshapes = ['sphere']\nseeds = [1]\n"),
          allowed=("s",)),
        P("study-sweep-shard-zero", ["study", "sweep", "c.toml", "-o", "s", "--shard", "0/2"], "must lie in 1..2",
          setup=_write("c.toml", "[study]\nfrictions = [0.0]\nshapes = ['sphere']\nseeds = [1]\n")),
        P("study-sweep-shard-not-k-n", ["study", "sweep", "c.toml", "-o", "s", "--shard", "a/b"], "is not K/N",
          setup=_write("c.toml", "[study]\nfrictions = [0.0]\nshapes = ['sphere']\nseeds = [1]\n")),
        P("study-merge-missing", ["study", "merge", "none"], "'none' not found"),
        P("study-merge-no-study-json", ["study", "merge", "e"], "holds no study.json", setup=_write("e/keep", "")),
        # ---------------------------------------------------------------- MPI (mpirun -n 2)
        P("mpi-compress-out-under-file", ["compress", MESH, "-o", "/etc/passwd/x", "--plate-travel", "0.01"],
          "/etc/passwd", mpi=2, fast=False),
        P("mpi-run-out-under-file", ["run", "c.toml", "-o", "/etc/passwd/x"], "/etc/passwd", mpi=2, fast=False,
          setup=_run_config()),
        P("mpi-compress-serial-lu", ["compress", MESH, "-o", "r", "--plate-travel", "0.01", "--linear-solver", "mumps",
                                     "--petsc-options", "pc_factor_mat_solver_type petsc"], "serial", mpi=2, fast=False),
        P("mpi-compress-ilu", ["compress", MESH, "-o", "r", "--plate-travel", "0.01", "--linear-solver", "gamg",
                               "--petsc-options", "pc_type ilu"], "serial", mpi=2, fast=False),
    ]
    return out


def _fem_app(argv: list[str], mpi: int) -> list[str]:
    cmd = [PY, "-m", "fem_app.cli.main", *argv]
    if mpi:
        cmd = ["mpirun", "-n", str(mpi), "--oversubscribe", *cmd]
    return cmd


def _snapshot(*dirs: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for d in dirs:
        for p in d.rglob("*"):
            try:
                st = p.lstat()
            except FileNotFoundError:
                continue
            out[str(p)] = (st.st_size, st.st_mtime_ns) if p.is_file() else (-1, 0)
    return out


def make_fixtures(fixtures: Path, env: dict, full: bool) -> None:
    """one.csv (one sphere), mesh/one.msh (+ .json, .xdmf, .h5) and, with ``full``, done/ (a completed run)."""
    def run(argv):
        r = subprocess.run(_fem_app(argv, 0), cwd=fixtures, env=env, capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            sys.exit(f"probe fixtures: fem-app {' '.join(argv)} failed ({r.returncode}):\n{r.stderr}")

    run(["pack", "-o", "one.csv", "--count", "1", "--shape", "sphere", "--axes", "0.05", "0.05", "0.05",
         "--box", "0.2", "0.2", "0.2", "--seed", "1", "--no-export-vtu", "-q"])
    run(["mesh", "one.csv", "-o", "mesh/one.msh", "--element-size", "1.0"])
    if full:
        run(["compress", "mesh/one.msh", "-o", "done", "--plate-travel", "0.004", "--steps", "1", "-q"])


def run_probe(p: Probe, work: Path, fixtures: Path, env: dict, verbose: bool) -> str | None:
    """None if the probe passed, else the reason."""
    work.mkdir(parents=True)
    if p.setup:
        p.setup(work, fixtures)
    logs = Path(env["FEM_APP_LOG_DIR"])
    before = _snapshot(work, fixtures)
    nlogs = len(list(logs.glob("fem-app-*-r*.log")))
    argv = [a.replace("{F}", str(fixtures)) for a in p.argv]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(_fem_app(argv, p.mpi), cwd=work, env=env, capture_output=True, text=True,
                           timeout=TIMEOUT_S, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return f"hang: no exit within {TIMEOUT_S:.0f} s"
    dt = time.perf_counter() - t0
    if verbose:
        print(f"    [{dt:.1f} s] rc {r.returncode}\n    stderr: " + r.stderr.strip().replace("\n", "\n            "))
    problems = []
    if "Traceback" in r.stderr or "Traceback" in r.stdout:
        problems.append("traceback on the terminal")
    if r.returncode != p.rc:
        problems.append(f"exit {r.returncode}, expected {p.rc}")
    first = next((ln for ln in r.stderr.splitlines() if ln.strip()), "")
    if p.mpi:  # mpirun adds its own notice around the message: the one fem-app line counts
        ours = [ln for ln in r.stderr.splitlines() if ln.startswith("fem-app:")]
        if len(ours) != 1:
            problems.append(f"{len(ours)} 'fem-app:' lines on stderr under mpirun, expected one")
        first = ours[0] if ours else ""
    if p.rc == 2 and not first.startswith("fem-app: error:"):
        problems.append(f"first stderr line is not 'fem-app: error: ...': {first[:160]!r}")
    elif p.expect and p.expect.lower() not in r.stderr.lower():
        problems.append(f"message does not mention {p.expect!r}: {first[:200]!r}")
    if not p.mpi and p.rc == 2 and len([ln for ln in r.stderr.splitlines() if ln.strip()]) != 1:
        problems.append(f"{len(r.stderr.splitlines())} lines on stderr, expected one")
    if len(list(logs.glob("fem-app-*-r*.log"))) != nlogs:
        problems.append("an error log was written (internal error)")
    after = _snapshot(work, fixtures)
    allowed = [str(work / a) for a in p.allowed]
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k)
                     and not any(k == a or k.startswith(a + os.sep) for a in allowed))
    if changed:
        problems.append("files left or changed: " + ", ".join(os.path.relpath(c, work.parent) for c in changed[:5]))
    if problems and not verbose:  # what the command printed, to tell a real failure from a machine hiccup
        problems.append("stderr: " + " | ".join(r.stderr.strip().splitlines()[:12])[:1500])
    return "; ".join(problems) or None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="only the quick serial probes (no solve, no mpirun)")
    ap.add_argument("--mpi", action="store_true", help="also the mpirun -n 2 probes")
    ap.add_argument("-k", dest="pattern", help="only probes whose name contains this")
    ap.add_argument("--verbose", "-v", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the working directories")
    ap.add_argument("-j", "--jobs", type=int, default=1, help="probes run at the same time (serial probes only)")
    a = ap.parse_args(argv)
    selected = [p for p in probes() if (not a.fast or p.fast) and (a.mpi or not p.mpi)
                and (a.pattern is None or a.pattern in p.name)]
    root = Path(tempfile.mkdtemp(prefix="fem_app-probe-"))
    env = dict(os.environ, FEM_APP_LOG_DIR=str(root / "logs"), OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_ess_singleton_isolated="1", MPLBACKEND="Agg",
               FEM_APP_ABORT_TIMEOUT="5", PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    fixtures = root / "fixtures"
    fixtures.mkdir()
    make_fixtures(fixtures, env, full=any(not p.fast for p in selected))
    failed = 0

    def report(p, why):
        print(f"{'ok  ' if why is None else 'FAIL'} {p.name}" + (f": {why}" if why else ""), flush=True)
        return why is not None

    serial = [p for p in selected if not p.mpi]
    if a.jobs > 1:  # each probe has its own directory; the fixtures are only read
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(a.jobs) as pool:
            results = list(pool.map(lambda p: run_probe(p, root / "work" / p.name, fixtures, env, a.verbose), serial))
        failed += sum(report(p, why) for p, why in zip(serial, results))
    else:
        failed += sum(report(p, run_probe(p, root / "work" / p.name, fixtures, env, a.verbose)) for p in serial)
    for p in selected:  # mpirun jobs one at a time
        if p.mpi:
            failed += report(p, run_probe(p, root / "work" / p.name, fixtures, env, a.verbose))
    print(f"{len(selected) - failed} of {len(selected)} probes passed" + (f" (kept {root})" if a.keep else ""))
    if not a.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
