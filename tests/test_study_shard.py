"""``fem-app study sweep --shard K/N`` and ``fem-app study merge``: a sweep split over machines.

The shares must be disjoint, together hold every run, be balanced (in runs, in FEM runs, across
frictions) and not depend on the order of the [study] lists; a share writes only its runs and its
own ``index-K-of-N.csv``; the merge of all shares must give the tables of the unsharded sweep
byte for byte (real DEM runs of a tiny bed; synthetic FEM histories, with a failing run, for the
curves), must name every run no share has finished instead of writing a partial table, and a
share run again resumes its unfinished runs.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
from pathlib import Path

import pytest

from fem_app.cli.main import main
from fem_app.study.config import StudyConfig
from fem_app.study.sweep import Shard, deal_order, plan, share_of
from test_study_sweep_precompact import TABLES
from test_study_synthetic import synthetic_history, write_run

TABLES_OUT = ("runs.csv", "settings.csv", "curves.csv")


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _index_without_times(path: Path) -> list[dict]:
    """index.csv rows without the wall time (the only column that differs between two runs of a sweep)."""
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in _csv(path)]


FAIL = {"name": os.environ.get("FEM_APP_TEST_FAIL_RUN", "")}  # a subprocess's runner reads it from the environment
CALLS: list[tuple[str, bool]] = []


def synthetic_runner(config, directory, resume):
    """A stand-in for the pipeline with friction- and seed-dependent SYNTHETIC histories (the test is of
    the sweep's book-keeping); the run named FAIL['name'] fails with a user error."""
    from fem_app.errors import InfeasibleError

    f, seed = config["compress"]["friction"], config["pack"]["seed"]
    CALLS.append((directory.name, resume))
    if directory.name == FAIL["name"]:
        raise InfeasibleError(f"friction {f} seed {seed} cannot be run (test)")
    write_run(directory, synthetic_history(phi_j=0.58 - 0.06 * f + 0.004 * seed, seed=seed), friction=f)


SYNTHETIC = """[study]
frictions = [0.0, 0.5, 1.0]
shapes = ["sphere", "ellipsoid"]
seeds = [1, 2]
runner = "test_study_shard:synthetic_runner"
"""
SYNTHETIC_PLAN = plan(StudyConfig(frictions=(0.0, 0.5, 1.0), shapes=("sphere", "ellipsoid"), seeds=(1, 2)))


# ---------------------------------------------------------------- the shares themselves

@pytest.mark.parametrize("cfg", [
    StudyConfig(frictions=(0.0, 0.1, 0.3, 0.5, 1.0, 10.0), shapes=("ellipsoid", "sphere"), seeds=(1, 2, 3, 4, 5)),
    StudyConfig(frictions=(0.0, 0.5, 1.0), shapes=("sphere",), seeds=(1, 2), stages="precompact",
                fem_frictions=(0.5,)),
    StudyConfig(frictions=(0.0, 0.1, 0.3, 0.5, 1.0, 10.0), shapes=("ellipsoid", "sphere"), seeds=(1, 2, 3),
                stages="precompact", fem_frictions=(0.1, 0.5), fem_seeds=(1,)),
])
def test_shares_are_disjoint_complete_and_balanced(cfg):
    settings = plan(cfg)
    for n in range(1, len(settings) + 1):
        shares = [Shard(k, n).select(settings) for k in range(1, n + 1)]
        names = [s.name for share in shares for s in share]
        assert sorted(names) == sorted(s.name for s in settings)             # complete
        assert len(names) == len(set(names))                                  # disjoint
        sizes = [len(share) for share in shares]
        fem = [sum(s.fem for s in share) for share in shares]
        assert max(sizes) - min(sizes) <= 1 and max(fem) - min(fem) <= 1       # balanced, FEM runs too
        for fem, f in itertools.product((True, False), cfg.frictions):  # balanced in friction, in each group
            group = [sum(s.fem == fem and s.friction == f for s in share) for share in shares]
            assert max(group) - min(group) <= 1, (n, fem, f, group)
            if n <= sum(group):  # fewer shares than runs of that friction: every share gets some
                assert min(group) >= 1
        for k, share in enumerate(shares, 1):
            assert [s for s in settings if s in share] == share               # in the order of the plan
            assert all(share_of(s, settings, n) == Shard(k, n) for s in share)


def test_shares_do_not_depend_on_the_order_of_the_study_lists():
    a = StudyConfig(frictions=(0.0, 0.5, 1.0), shapes=("ellipsoid", "sphere"), seeds=(1, 2, 3))
    b = StudyConfig(frictions=(1.0, 0.0, 0.5), shapes=("sphere", "ellipsoid"), seeds=(3, 1, 2))
    assert deal_order(plan(a)) == deal_order(plan(b))
    for n in (2, 4, 7):
        for k in range(1, n + 1):
            assert {s.name for s in Shard(k, n).select(plan(a))} == {s.name for s in Shard(k, n).select(plan(b))}


@pytest.mark.parametrize("text, k, n", [("1/1", 1, 1), ("3/4", 3, 4), (" 2 / 5 ", 2, 5)])
def test_shard_parses_k_of_n(text, k, n):
    shard = Shard.parse(text)
    assert (shard.k, shard.n, shard.label, shard.index_name) == (k, n, f"{k}/{n}", f"index-{k}-of-{n}.csv")


@pytest.mark.parametrize("flag, says", [
    ("0/3", "the share number K must lie in 1..3"),
    ("4/3", "the share number K must lie in 1..3"),
    ("1/0", "the number of shares N must be >= 1"),
    ("-1/2", "is not K/N"),
    ("2", "is not K/N"),
    ("1/2/3", "is not K/N"),
    ("a/b", "is not K/N"),
    ("1.5/3", "is not K/N"),
    ("1/13", "the sweep has 12 runs, fewer than 13 shares; give N <= 12"),
])
@pytest.mark.parametrize("dry_run", [False, True])
def test_a_bad_shard_is_a_one_line_error_and_writes_nothing(tmp_path, capsys, flag, says, dry_run):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC)
    out = tmp_path / "s"
    CALLS.clear()
    argv = ["study", "sweep", str(cfg), "-o", str(out), f"--shard={flag}"] + (["--dry-run"] if dry_run else [])
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("fem-app: error: --shard") and says in captured.err, captured.err
    assert len(captured.err.splitlines()) == 1 and captured.out == ""
    assert not out.exists() and CALLS == []


# ---------------------------------------------------------------- shares, merge, unsharded: the same tables

def _unsharded_and_sharded(tmp_path: Path, config: str, n: int, capsys) -> tuple[Path, Path, list[int], str]:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(config)
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    code_whole = main(["study", "sweep", str(cfg), "-o", str(whole)])
    codes = [main(["study", "sweep", str(cfg), "-o", str(parts), "--shard", f"{k}/{n}"]) for k in range(1, n + 1)]
    # the shares wrote their runs and their own indexes, none of the whole sweep's tables
    assert sorted(p.name for p in parts.glob("index*.csv")) == [f"index-{k}-of-{n}.csv" for k in range(1, n + 1)]
    assert not any((parts / name).exists() for name in TABLES_OUT + ("fig8_jamming_friction.png",))
    capsys.readouterr()
    codes.append(main(["study", "merge", str(parts)]))
    codes.insert(0, code_whole)
    return whole, parts, codes, capsys.readouterr().err


def test_merged_dem_shares_give_the_unsharded_tables(tmp_path, capsys):
    """Real DEM runs (12 particles, seconds in all): 1 shape x 2 frictions x 2 seeds, unsharded and
    as 3 shares (2 + 1 + 1 runs) + merge."""
    study = '[study]\nstages = "precompact"\nfrictions = [0.0, 0.5]\nshapes = ["sphere"]\nseeds = [1, 2]\n'
    whole, parts, codes, err = _unsharded_and_sharded(tmp_path, TABLES + study, 3, capsys)
    assert codes == [0, 0, 0, 0, 0] and err == ""
    for name in TABLES_OUT:
        assert (parts / name).read_text() == (whole / name).read_text(), name
    assert _index_without_times(parts / "index.csv") == _index_without_times(whole / "index.csv")
    assert len(_csv(parts / "runs.csv")) == 4
    assert all(0.3 < float(r["jamming_fraction"]) < 0.66 for r in _csv(parts / "runs.csv"))  # real DEM jamming
    assert (parts / "fig8_jamming_friction.png").stat().st_size > 0


def test_merged_shares_give_the_unsharded_tables_with_curves_and_a_failed_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(FAIL, "name", "sphere-f0.5-s2")
    whole, parts, codes, err = _unsharded_and_sharded(tmp_path, SYNTHETIC, 2, capsys)
    assert codes[0] == 3 and codes[-1] == 3 and sorted(codes[1:3]) == [0, 3]  # one share holds the failed run
    for name in TABLES_OUT:
        assert (parts / name).read_text() == (whole / name).read_text(), name
    assert _index_without_times(parts / "index.csv") == _index_without_times(whole / "index.csv")
    curves = _csv(parts / "curves.csv")
    assert {(c["shape"], float(c["friction"])) for c in curves} == {(s, f) for s in ("sphere", "ellipsoid")
                                                                     for f in (0.0, 0.5, 1.0)}
    # the failed run: one line of its own, and its status and message in index.csv
    lines = err.splitlines()
    assert "fem-app: merge: failed: sphere-f0.5-s2: friction 0.5 seed 2 cannot be run (test)" in lines
    assert any("11 of 12 runs done, 1 not done" in line for line in lines)
    row = {r["name"]: r for r in _csv(parts / "index.csv")}["sphere-f0.5-s2"]
    assert row["status"] == "failed" and "cannot be run" in row["message"]
    settings = {(s["shape"], float(s["friction"])): int(s["runs"]) for s in _csv(parts / "settings.csv")}
    assert settings[("sphere", 0.5)] == 1 and sum(settings.values()) == 11


# ---------------------------------------------------------------- missing shares, resume, errors

def test_merge_names_every_missing_run_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(FAIL, "name", "")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC)
    out = tmp_path / "s"
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", "2/3"]) == 0
    mine = {s.name for s in Shard(2, 3).select(SYNTHETIC_PLAN)}
    assert {r["name"] for r in _csv(out / "index-2-of-3.csv")} == mine and len(mine) == 4
    # an interrupted run of share 1: a history without summary
    other = Shard(1, 3).select(SYNTHETIC_PLAN)
    write_run(out / "runs" / other[0].name, synthetic_history(), summary=False)
    before = sorted(p.name for p in out.iterdir())
    capsys.readouterr()
    assert main(["study", "merge", str(out)]) == 5
    err = capsys.readouterr().err.splitlines()
    missing = [line for line in err if line.startswith("fem-app: merge: missing: ")]
    assert len(missing) == 8 and len(err) == 9  # one line per run not done, and the verdict
    assert f"fem-app: merge: missing: {other[0].name}: unfinished (run status 'partial': interrupted, or still " \
        "running); it is in share 1/3" in err
    assert all(("share 1/3" in line) != ("share 3/3" in line) for line in missing)
    assert "8 of 12 runs not finished by any share; nothing written" in err[-1]
    assert sorted(p.name for p in out.iterdir()) == before  # no index.csv, no tables
    # --partial writes what there is, says so, and the index shows every run's state
    assert main(["study", "merge", str(out), "--partial"]) == 3
    index = {r["name"]: r["status"] for r in _csv(out / "index.csv")}
    assert len(index) == 12 and sum(v == "completed" for v in index.values()) == 4
    assert index[other[0].name] == "partial"
    assert len(_csv(out / "runs.csv")) == 4
    # the other shares, then the merge: complete
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", "1/3"]) == 0
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", "3/3"]) == 0
    capsys.readouterr()
    assert main(["study", "merge", str(out)]) == 0
    assert capsys.readouterr().err == ""
    assert {r["status"] for r in _csv(out / "index.csv")} == {"completed"} and len(_csv(out / "runs.csv")) == 12


def test_a_share_run_again_resumes_only_its_unfinished_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(FAIL, "name", "")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC)
    out = tmp_path / "s"
    for k in (1, 2):
        assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", f"{k}/2"]) == 0
    other = (out / "index-2-of-2.csv").read_text()
    share = Shard(1, 2).select(SYNTHETIC_PLAN)
    (out / "runs" / share[2].name / "summary.json").unlink()  # killed before its summary
    capsys.readouterr()
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", "1/2", "--dry-run"]) == 0
    said = capsys.readouterr().out.splitlines()
    assert len(said) == 6 and f"{share[2].name}: partial" in said
    CALLS.clear()
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", "1/2"]) == 0
    assert CALLS == [(share[2].name, True)]
    said = capsys.readouterr().out
    assert said.count("skipped") == 5 and f"{share[2].name}: resuming" in said
    assert (out / "index-2-of-2.csv").read_text() == other   # the other share's index untouched
    assert not (out / "index.csv").exists()


def test_a_failed_run_of_a_share_is_skipped_unless_retried(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(FAIL, "name", "sphere-f0.5-s2")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC)
    out = tmp_path / "s"
    k = share_of(next(s for s in SYNTHETIC_PLAN if s.name == FAIL["name"]), SYNTHETIC_PLAN, 2).k
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", f"{k}/2"]) == 3
    err = capsys.readouterr().err
    assert f"fem-app: share {k}/2: 1 of 6 runs failed (sphere-f0.5-s2)" in err and len(err.splitlines()) == 1
    CALLS.clear()
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", f"{k}/2"]) == 3
    assert CALLS == []  # done runs and the failed run skipped
    cfg.write_text(SYNTHETIC + "retry_failed = true\n")
    monkeypatch.setitem(FAIL, "name", "")
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", f"{k}/2"]) == 0
    assert CALLS == [("sphere-f0.5-s2", False)]


@pytest.mark.parametrize("setup, argv, says", [
    ("nothing", ["study", "merge", "{out}"], "results directory '{out}' not found"),
    ("empty", ["study", "merge", "{out}"], "holds no study.json"),
    ("study.json", ["study", "merge", "{out}"], "holds no index-K-of-N.csv and no index.csv"),
    ("empty", ["study", "merge", "{out}", "--config", "{out}/none.toml"], "none.toml"),
])
def test_merge_input_errors_are_one_line(tmp_path, capsys, setup, argv, says):
    out = tmp_path / "s"
    if setup != "nothing":
        out.mkdir()
    if setup == "study.json":
        (out / "study.json").write_text('{"frictions": [0.0], "shapes": ["sphere"], "seeds": [1]}\n')
    assert main([a.format(out=out) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fem-app: error:") and says.format(out=out) in err and len(err.splitlines()) == 1, err
    if out.exists():  # nothing written
        assert sorted(p.name for p in out.iterdir()) == (["study.json"] if setup == "study.json" else [])


def test_merge_with_the_config_of_other_run_settings_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(FAIL, "name", "")
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SYNTHETIC + "[compress]\nyoungs_modulus = 1000.0\n")
    out = tmp_path / "s"
    assert main(["study", "sweep", str(cfg), "-o", str(out), "--shard", "1/1"]) == 0
    other = tmp_path / "other.toml"
    other.write_text(SYNTHETIC + "[compress]\nyoungs_modulus = 50.0\n")
    capsys.readouterr()
    assert main(["study", "merge", str(out), "--config", str(other)]) == 2
    err = capsys.readouterr().err
    assert "compress.youngs_modulus (1000.0 -> 50.0)" in err and len(err.splitlines()) == 1
    assert not (out / "index.csv").exists()
    assert main(["study", "merge", str(out), "--config", str(cfg)]) == 0
    assert len(_csv(out / "index.csv")) == 12 and math.isfinite(float(_csv(out / "settings.csv")[0]["jamming_mean"]))


def test_merge_of_a_study_saved_by_another_version_names_the_key_and_the_fix(tmp_path, capsys):
    """A study.json whose [study.jamming] has a key this version does not know (a renamed one): one line,
    exit 2, pointing to --config; nothing is written."""
    import json

    out = tmp_path / "old"
    out.mkdir()
    saved = {"frictions": [0.1], "seeds": [1], "jamming": {"noise_floor": 1e-4}}
    (out / "study.json").write_text(json.dumps(saved))
    (out / "index-1-of-2.csv").write_text("name,shape,friction,seed,stages,status,directory,message,wall_time_s\n")
    assert main(["study", "merge", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fem-app: error: unknown key 'study.jamming.noise_floor'")
    assert "--config" in err[0] and "study.json" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["index-1-of-2.csv", "study.json"]
