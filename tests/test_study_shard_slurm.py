"""demos/slurm_sweep.sh, the Slurm job array of a sharded sweep, run against stand-ins for Slurm.

There is no Slurm here: ``sbatch`` is replaced by a script that records its arguments and prints a
job id, ``mpirun`` by one that records its arguments and runs the command on one process. The test
then plays Slurm: it runs the array tasks at the same time (as on several nodes over a shared
filesystem) with the environment Slurm gives them, and then the dependent job's command. The
commands in the script thereby run through the real CLI, and the merged tables must be those of
the unsharded sweep.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from fem_app.cli.main import main
from fem_app.study.sweep import share_of
from test_study_shard import FAIL, SYNTHETIC, SYNTHETIC_PLAN, TABLES_OUT, _index_without_times

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "demos" / "slurm_sweep.sh"
FEM_APP = Path(sys.executable).parent / "fem-app"

FAKE_SBATCH = """#!/bin/sh
# records its arguments, prints a job id as 'sbatch --parsable' does (the first with a cluster name)
exec "{python}" -c 'import json, sys, os
log = os.environ["FAKE_SLURM_LOG"]
calls = open(log).read().splitlines() if os.path.exists(log) else []
open(log, "a").write(json.dumps(["sbatch"] + sys.argv[1:]) + "\\n")
n = sum(json.loads(c)[0] == "sbatch" for c in calls)
print(f"{{1001 + n}};cluster" if n == 0 else 1001 + n)' "$@"
"""

FAKE_MPIRUN = """#!/bin/sh
# records its arguments, then runs the command on one process
"{python}" -c 'import json, sys, os; open(os.environ["FAKE_SLURM_LOG"], "a").write(json.dumps(["mpirun"] + sys.argv[1:]) + "\\n")' "$@"
[ "$1" = "-n" ] && shift 2
exec "$@"
"""


def _env(tmp_path: Path, **extra) -> dict:
    fake = tmp_path / "fakebin"
    if not fake.exists():
        fake.mkdir()
        for name, text in (("sbatch", FAKE_SBATCH), ("mpirun", FAKE_MPIRUN)):
            (fake / name).write_text(text.format(python=sys.executable))
            (fake / name).chmod(0o755)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "FEM_APP_"))}
    env.update(PATH=f"{fake}:{env['PATH']}", FAKE_SLURM_LOG=str(tmp_path / "slurm.log"), FEM_APP=str(FEM_APP),
               PYTHONPATH=os.pathsep.join([str(ROOT / "tests")] + ([env["PYTHONPATH"]] if "PYTHONPATH" in env
                                                                   else [])))
    env.update(extra)
    return env


def _calls(tmp_path: Path) -> list[list[str]]:
    path = tmp_path / "slurm.log"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_the_script_is_valid_bash_with_an_array_of_mpirun_shares():
    subprocess.run(["bash", "-n", str(SCRIPT)], check=True)
    text = SCRIPT.read_text()
    directives = [line.split()[1] for line in text.splitlines() if line.startswith("#SBATCH")]
    assert any(d.startswith("--array=1-") for d in directives) and any(d.startswith("--ntasks=") for d in directives)
    assert 'mpirun -n "$SLURM_NTASKS"' in text and '--shard "$SLURM_ARRAY_TASK_ID/$shares"' in text
    assert 'shares=${FEM_APP_SHARES:-$SLURM_ARRAY_TASK_COUNT}' in text
    assert '--dependency="afterany:$array"' in text


def test_the_script_wants_its_two_arguments(tmp_path):
    r = subprocess.run(["bash", str(SCRIPT), "only-one.toml"], env=_env(tmp_path), capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("usage: bash") and _calls(tmp_path) == []


def test_the_job_array_and_merge_give_the_unsharded_tables(tmp_path, monkeypatch):
    """Three shares, one of which holds a run that fails: its task exits 3, the merge job still
    merges the rest and writes the report."""
    failing = "ellipsoid-f1-s2"
    monkeypatch.setitem(FAIL, "name", failing)
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC)
    results = tmp_path / "results dir"  # a space: the commands must quote their paths
    # 1. submission from the login node: the array of 3 shares, then the merge depending on it
    sub = subprocess.run(["bash", str(SCRIPT), str(cfg), str(results)], env=_env(tmp_path, SHARES="3"),
                         capture_output=True, text=True, cwd=tmp_path)
    assert sub.returncode == 0, sub.stderr
    assert "job array 1001" in sub.stdout and "as job 1002" in sub.stdout
    array, merge = _calls(tmp_path)
    assert array[:4] == ["sbatch", "--parsable", "--array=1-3", "--export=ALL,FEM_APP_SHARES=3"]
    assert array[4:] == [str(SCRIPT), str(cfg), str(results)]
    assert merge[:5] == ["sbatch", "--parsable", "--dependency=afterany:1001", "--ntasks=1", "--job-name=fem-app-merge"]
    wrap = next(a for a in merge if a.startswith("--wrap="))[len("--wrap="):]
    assert shlex.split(wrap) == ["env", "FEM_APP_MERGE=1", "bash", str(SCRIPT), str(cfg), str(results)]
    assert not results.exists()  # nothing runs on the login node
    owner = share_of(next(s for s in SYNTHETIC_PLAN if s.name == failing), SYNTHETIC_PLAN, 3).k
    late = owner % 3 + 1  # a share that has not run when the merge job first starts

    def array_tasks(ks):
        tasks = [subprocess.Popen(["bash", str(SCRIPT), str(cfg), str(results)], cwd=tmp_path, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  env=_env(tmp_path, SLURM_ARRAY_TASK_ID=str(k), SLURM_ARRAY_TASK_COUNT="3",
                                           SLURM_NTASKS="2", FEM_APP_SHARES="3", FEM_APP_TEST_FAIL_RUN=failing))
                 for k in ks]
        outs = [t.communicate(timeout=300) for t in tasks]
        assert [t.returncode for t in tasks] == [3 if k == owner else 0 for k in ks], [o[1] for o in outs]
        return dict(zip(ks, outs))

    # 2. Slurm runs the array tasks, here two at the same time; the third one has not run yet ...
    outs = array_tasks([k for k in (1, 2, 3) if k != late])
    assert f"1 of 4 runs failed ({failing})" in outs[owner][1]
    early = subprocess.run(["bash", "-c", wrap], cwd=tmp_path, env=_env(tmp_path), capture_output=True, text=True)
    assert early.returncode == 5 and not (results / "report").exists() and not (results / "index.csv").exists()
    missing = [line for line in early.stderr.splitlines() if line.startswith("fem-app: merge: missing: ")]
    assert len(missing) == 4 and all(line.endswith(f"not run yet; it is in share {late}/3") for line in missing)
    # ... and then it does (a resubmitted task)
    array_tasks([late])
    runs = sorted(c for c in _calls(tmp_path) if c[0] == "mpirun")
    assert runs == [["mpirun", "-n", "2", str(FEM_APP), "study", "sweep", str(cfg), "-o", str(results),
                     "--shard", f"{k}/3"] for k in (1, 2, 3)]
    # 3. the dependent job: merge and report
    job = subprocess.run(["bash", "-c", wrap], cwd=tmp_path, env=_env(tmp_path), capture_output=True, text=True)
    assert job.returncode == 3, job.stderr  # the merge's status: some runs failed; the report is written
    assert "merge: 11 runs analysed, 1 not done" in job.stdout and (results / "report" / "report.html").is_file()
    assert f"fem-app: merge: failed: {failing}: " in job.stderr
    # the same sweep unsharded
    whole = tmp_path / "whole"
    assert main(["study", "sweep", str(cfg), "-o", str(whole)]) == 3
    for name in TABLES_OUT:
        assert (results / name).read_text() == (whole / name).read_text(), name
    assert _index_without_times(results / "index.csv") == _index_without_times(whole / "index.csv")


@pytest.mark.parametrize("task_id, count, shares, shard", [("2", "3", None, "2/3"), ("2", "1", "3", "2/3")])
def test_an_array_task_runs_its_share_also_when_submitted_again_alone(tmp_path, task_id, count, shares, shard):
    """``sbatch --array=2 --export=ALL,FEM_APP_SHARES=3 ...`` resubmits one share: its N stays 3."""
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC)
    extra = dict(SLURM_ARRAY_TASK_ID=task_id, SLURM_ARRAY_TASK_COUNT=count, SLURM_NTASKS="1")
    if shares:
        extra["FEM_APP_SHARES"] = shares
    r = subprocess.run(["bash", str(SCRIPT), str(cfg), str(tmp_path / "out")], env=_env(tmp_path, **extra),
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _calls(tmp_path)[-1][-2:] == ["--shard", shard]
    assert f"share {shard}: 4 of 4 runs done" in r.stdout
