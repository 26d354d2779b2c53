"""Resumable sweeps over frictions x shapes x seeds, and their analysis.

Layout of a study results directory::

    index.csv      one row per run: name, shape, friction, seed, stages, status, directory, message, wall_time_s
    index-K-of-N.csv  the same, for the runs of share K of N only (``--shard K/N``; see :class:`Shard`)
    runs/<name>/   the run's own outputs (history.csv, summary.json, fields.xdmf, ...)
    runs.csv       per run: jamming fraction (onset of load transmission), its uncertainty, the protocol (first
                   volume fraction, median step), the plate-pressure onset, the coordination cross-check, and
                   von Mises / E (study.von_mises_statistic: p99 or max) at the chosen volume fractions
    settings.csv   per (shape, friction): jamming mean, spread (sample sd over seeds), min, max, the paper's value,
                   the protocol, mean von Mises / E at the chosen volume fractions
    curves.csv     seed-averaged curves (see fem_app.study.curves)

Two modes (``study.stages``). ``"all"``: every run is the whole pipeline and its jamming
fraction comes from the FEM history (:mod:`fem_app.study.jamming`). ``"precompact"``: every
run packs and precompacts (DEM, ``[run] stop_after = "precompact"``) and its jamming fraction
and uncertainty are the ``jamming_volume_fraction`` and ``jamming_uncertainty`` of its
``precompact/summary.json`` (:mod:`fem_app.precompact`: onset of a persistent bottom pressure);
only the runs selected by ``study.fem_frictions`` / ``fem_seeds`` go on to mesh and FEM, in the
same run directory (pack and precompact are then skipped), and give the curves and von Mises
columns.

A run is driven by ``runner(config, directory, resume)``: ``config`` is the sweep's
configuration mapping with ``pack.shape``, ``pack.seed`` and ``compress.friction`` set for the
run; it must write ``history.csv`` and ``summary.json`` into ``directory`` (the pipeline's
``run``). Under MPI every rank calls the runner (it is collective); rank 0 decides which
runs are left, and only rank 0 writes the small files. A FEM run is done when its ``summary.json``
says ``completed`` (or ``stopped`` at the minimum load step, when its history is kept), a DEM-only
run when its ``precompact/summary.json`` says ``completed``;
done runs are skipped, so an interrupted sweep continues where it stopped, and a run
directory with a partial history is handed to the runner with ``resume=True``.

Sharding: the runs are independent, so the sweep can be split into N disjoint shares
(:class:`Shard`) run at the same time on different machines over a shared filesystem; share K
runs only its runs and writes only its own index, ``index-K-of-N.csv``, never the shared
``index.csv`` or the analysis tables. :func:`merge_shares` then builds ``index.csv`` from the
run directories and the share indexes, in the order of the plan, so that :func:`analyse`
gives the tables an unsharded sweep would have given.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import io
import math
import re
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import FemAppError
from ..fileio import write_text_atomic
from .config import StudyConfig
from .curves import CurveSet, average_curve, write_curves
from ..formats.summary import read_summary
from .history import read_run
from .jamming import JammingNotFound, run_jamming
from .paper import paper_jamming

INDEX_COLUMNS = ("name", "shape", "friction", "seed", "stages", "status", "directory", "message", "wall_time_s")
DONE = ("completed", "stopped")

Runner = Callable[[dict, Path, bool], Any]


@dataclasses.dataclass(frozen=True)
class RunSetting:
    shape: str
    friction: float
    seed: int
    fem: bool = True  # False: pack and precompact only (study.stages = "precompact", not a fem_frictions run)

    @property
    def stages(self) -> str:
        return "all" if self.fem else "precompact"

    @property
    def name(self) -> str:
        return f"{self.shape}-f{self.friction:g}-s{self.seed}"


def plan(cfg: StudyConfig) -> list[RunSetting]:
    """Every (shape, friction, seed) of the sweep, shapes outermost, with whether it gets the FEM."""
    return [RunSetting(s, float(f), int(seed), cfg.wants_fem(f, seed, s))
            for s in cfg.shapes for f in cfg.frictions for seed in cfg.seeds]


INDEX = "index.csv"
_SHARE_INDEX = re.compile(r"index-(\d+)-of-(\d+)\.csv")


@dataclasses.dataclass(frozen=True)
class Shard:
    """Share ``k`` of ``n`` (1 <= k <= n) of a sweep's runs.

    The shares are disjoint and together hold every run. They are dealt round-robin from the
    runs in a fixed order that does not depend on the order of the lists in the [study] table:
    first the runs that get the FEM (hours each where a DEM run takes minutes), then the DEM-only
    runs (``stages = "precompact"``), each sorted by (friction, shape, seed). Dealing a block of
    m consecutive runs round-robin gives every share floor(m/n) or ceil(m/n) of them, so every
    share gets the same number of runs to within one, of FEM runs too, and of the runs of each
    friction (whose cost depends on it) within each of the two groups.
    """

    k: int
    n: int

    @classmethod
    def parse(cls, text: str) -> "Shard":
        """``"K/N"`` (ConfigError naming the problem otherwise)."""
        from ..errors import ConfigError

        m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
        if not m:
            raise ConfigError(f"--shard '{text}' is not K/N: give the share number K and the number of shares N, "
                              "e.g. --shard 2/4")
        k, n = int(m.group(1)), int(m.group(2))
        if n < 1:
            raise ConfigError(f"--shard {k}/{n}: the number of shares N must be >= 1, e.g. --shard 1/2")
        if not 1 <= k <= n:
            raise ConfigError(f"--shard {k}/{n}: the share number K must lie in 1..{n}")
        return cls(k, n)

    @property
    def label(self) -> str:
        return f"{self.k}/{self.n}"

    @property
    def index_name(self) -> str:
        return f"index-{self.k}-of-{self.n}.csv"

    def select(self, settings: list[RunSetting]) -> list[RunSetting]:
        """The runs of this share, in the order of ``settings``."""
        mine = {s.name for s in deal_order(settings)[self.k - 1::self.n]}
        return [s for s in settings if s.name in mine]


def deal_order(settings: list[RunSetting]) -> list[RunSetting]:
    """The order the shares are dealt from (see :class:`Shard`)."""
    return sorted(settings, key=lambda s: (not s.fem, s.friction, s.shape, s.seed))


def share_of(setting: RunSetting, settings: list[RunSetting], n: int) -> Shard:
    """The one of ``n`` shares of ``settings`` that holds ``setting``."""
    return Shard(deal_order(settings).index(setting) % n + 1, n)


def check_shard(shard: Shard, settings: list[RunSetting]) -> None:
    """A share count larger than the number of runs leaves shares empty: refuse it (ConfigError)."""
    from ..errors import ConfigError

    if shard.n > len(settings):
        raise ConfigError(f"--shard {shard.label}: the sweep has {len(settings)} runs, fewer than {shard.n} shares; "
                          f"give N <= {len(settings)} (e.g. --array=1-{len(settings)} in Slurm)")


def check_tables(base: Mapping[str, Any], cfg: StudyConfig) -> None:
    """Run tables that cannot work with the sweep (ConfigError): the sweep sets the friction of
    every run through ``compress.friction`` (which [precompact] inherits) and the stages through
    ``run.stop_after``, so neither may be fixed in the file; stages = 'precompact' needs [precompact]."""
    from ..errors import ConfigError

    pre = base.get("precompact")
    if cfg.stages == "precompact" and not isinstance(pre, Mapping):
        raise ConfigError("study.stages = 'precompact' needs a [precompact] table (the DEM settings; an empty "
                          "[precompact] takes the defaults)")
    if isinstance(pre, Mapping) and "friction" in pre:
        raise ConfigError("'precompact.friction' is set in a sweep: the sweep sets the friction of every run from "
                          "study.frictions (precompact takes compress.friction); remove precompact.friction")
    run = base.get("run")
    if isinstance(run, Mapping) and "stop_after" in run:
        raise ConfigError("'run.stop_after' is set in a sweep: the sweep sets it per run from study.stages and "
                          "study.fem_frictions; remove it")


def setting_config(base: Mapping[str, Any], setting: RunSetting) -> dict:
    """The run configuration: ``base`` without [study], with pack.shape/seed and compress.friction set."""
    cfg = {k: copy.deepcopy(v) for k, v in base.items() if k != "study"}
    cfg.setdefault("pack", {})
    cfg.setdefault("compress", {})
    cfg["pack"]["shape"] = setting.shape
    cfg["pack"]["seed"] = setting.seed
    cfg["compress"]["friction"] = setting.friction
    if not setting.fem:
        cfg["run"] = {**cfg.get("run", {}), "stop_after": "precompact"}
    return cfg


def read_index(results: Path, name: str = INDEX) -> dict[str, dict]:
    path = Path(results) / name
    if not path.exists():
        return {}
    with open(path, newline="", encoding="utf-8") as f:
        return {r["name"]: r for r in csv.DictReader(f)}


def write_index(results: Path, rows: Mapping[str, Mapping], name: str = INDEX) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=INDEX_COLUMNS, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows.values():
        w.writerow(r)
    write_text_atomic(Path(results) / name, buf.getvalue())


def share_indexes(results: Path) -> list[tuple[Shard, Path]]:
    """The ``index-K-of-N.csv`` files of a results directory, oldest first (by modification time)."""
    found = []
    for path in Path(results).glob("index-*-of-*.csv"):
        m = _SHARE_INDEX.fullmatch(path.name)
        if m and 1 <= int(m.group(1)) <= int(m.group(2)):
            found.append((path.stat().st_mtime_ns, path.name, Shard(int(m.group(1)), int(m.group(2))), path))
    return [(shard, path) for _t, _n, shard, path in sorted(found)]


def precompact_status(directory: Path) -> str:
    """The status of precompact/summary.json ('completed', 'overlap_limit', ...), 'partial' for a run
    directory with a packing but no precompact summary, else 'missing'."""
    summary = read_summary(directory / "precompact") if (directory / "precompact").is_dir() else {}
    if summary.get("status"):
        return str(summary["status"])
    return "partial" if (directory / "packing.csv").exists() else "missing"


def run_status(directory: Path, fem: bool = True) -> str:
    """The state of a run directory.

    FEM run (``fem``): 'completed'/'stopped'/... from summary.json, 'partial' for a history
    without summary or a finished precompact stage (resumed: pack and precompact skipped), else
    'missing'. DEM-only run: :func:`precompact_status`.
    """
    if not fem:
        return precompact_status(directory)
    summary = read_summary(directory) if directory.exists() else {}
    if summary.get("status"):
        if summary["status"] in DONE and not (directory / "history.csv").exists():
            return "partial"
        return str(summary["status"])
    if (directory / "history.csv").exists() or precompact_status(directory) == "completed":
        return "partial"
    return "missing"


def is_done(status: str, fem: bool = True) -> bool:
    return status in DONE if fem else status == "completed"


def _bcast(comm, value):
    return value if comm is None else comm.bcast(value, root=0)


def _start_index(results: Path, shard: Shard | None, todo: list[RunSetting]) -> dict[str, dict]:
    """The index rows a sweep starts from: ``index.csv``; for a share, the rows of its runs in
    ``index.csv`` (a merge's) updated by its own ``index-K-of-N.csv``."""
    index = read_index(results)
    if shard is None:
        return index
    mine = {s.name for s in todo}
    rows = {n: r for n, r in index.items() if n in mine}
    rows.update({n: r for n, r in read_index(results, shard.index_name).items() if n in mine})
    return rows


def run_sweep(base: Mapping[str, Any], cfg: StudyConfig, results: Path, runner: Runner, comm=None,
              log: Callable[[str], None] = print, shard: Shard | None = None) -> dict[str, dict]:
    """Run the runs of the sweep that are not done yet; returns the index rows.

    With ``shard``: only the runs of that share, and the rows go to its ``index-K-of-N.csv``
    (other shares may be writing theirs at the same time), not to ``index.csv``.
    """
    results = Path(results)
    rank0 = comm is None or comm.rank == 0
    say = log if rank0 else (lambda _m: None)
    if rank0:
        results.mkdir(parents=True, exist_ok=True)
    todo = plan(cfg) if shard is None else shard.select(plan(cfg))
    index_name = INDEX if shard is None else shard.index_name
    index = _bcast(comm, _start_index(results, shard, todo) if rank0 else None)
    for k, setting in enumerate(todo, 1):
        directory = results / "runs" / setting.name
        row = dict(index.get(setting.name, {}))
        row.update(name=setting.name, shape=setting.shape, friction=repr(setting.friction), seed=setting.seed,
                   stages=setting.stages, directory=str(Path("runs") / setting.name))
        status = _bcast(comm, run_status(directory, setting.fem) if rank0 else None)
        if is_done(status, setting.fem):
            if row.get("status") != status:
                row.update(status=status, message=row.get("message", ""))
            index[setting.name] = row
            say(f"[{k}/{len(todo)}] {setting.name}: {status}, skipped")
            continue
        if row.get("status") == "failed" and row.get("stages", "all") == setting.stages and not cfg.retry_failed:
            index[setting.name] = row
            say(f"[{k}/{len(todo)}] {setting.name}: failed before ({row.get('message', '')}), skipped "
                "(set study.retry_failed = true to retry)")
            continue
        resume = status != "missing"
        say(f"[{k}/{len(todo)}] {setting.name}: {'resuming' if resume else 'running'}")
        t0 = time.perf_counter()
        try:
            runner(setting_config(base, setting), directory, resume)
            status = _bcast(comm, run_status(directory, setting.fem) if rank0 else None)
            message = "" if is_done(status, setting.fem) else f"runner returned with run status '{status}'"
            if not is_done(status, setting.fem):
                status = "failed"
        except FemAppError as e:
            status = _bcast(comm, run_status(directory, setting.fem) if rank0 else None)
            message = str(e).replace("\n", " ")
            if not is_done(status, setting.fem):
                status = "failed"
        row.update(status=status, message=message, wall_time_s=f"{time.perf_counter() - t0:.1f}")
        index[setting.name] = row
        say(f"[{k}/{len(todo)}] {setting.name}: {status}{': ' + message if message else ''}")
        if rank0:
            write_index(results, index, index_name)
    if rank0:
        write_index(results, index, index_name)
    return index


@dataclasses.dataclass(frozen=True)
class Merge:
    """What :func:`merge_shares` found: the rows of ``index.csv`` in the order of the plan, and the
    runs not done: ``failed`` (a share ran them and they failed) and ``missing`` (no share has
    finished them: not run yet, or interrupted), each as (name, one-line reason)."""

    index: dict[str, dict]
    failed: list[tuple[str, str]]
    missing: list[tuple[str, str]]


def merge_shares(cfg: StudyConfig, results: Path) -> Merge:
    """The index of the whole sweep from its run directories and the shares' indexes.

    A run's status is that of its directory (:func:`run_status`), as at the end of an
    unsharded sweep; its message and wall time come from the most recently written index that
    lists it (the share indexes, and an earlier ``index.csv``). A run not done is ``failed``
    when that index says so, else ``missing`` (its status ``missing`` or ``partial``). Writes
    nothing.
    """
    results = Path(results)
    shares = share_indexes(results)
    books = [(p.stat().st_mtime_ns, p.name) for _sh, p in shares]
    if (results / INDEX).exists():
        books.append(((results / INDEX).stat().st_mtime_ns, INDEX))
    known: dict[str, dict] = {}
    for _t, name in sorted(books):  # oldest first: the newest row of a run wins
        known.update(read_index(results, name))
    counts = {sh.n for sh, _p in shares}
    n = counts.pop() if len(counts) == 1 else None  # the shares' N, when only one was used
    settings = plan(cfg)
    index, failed, missing = {}, [], []
    for setting in settings:
        directory = results / "runs" / setting.name
        row = dict(known.get(setting.name, {}))
        row.update(name=setting.name, shape=setting.shape, friction=repr(setting.friction), seed=setting.seed,
                   stages=setting.stages, directory=str(Path("runs") / setting.name))
        status = run_status(directory, setting.fem)
        if is_done(status, setting.fem):
            if row.get("status") != status:
                row.update(status=status, message="")
        elif row.get("status") == "failed" and row.get("stages", setting.stages) == setting.stages:
            failed.append((setting.name, row.get("message", "") or "failed"))
        else:
            what = "not run yet" if status == "missing" else \
                f"unfinished (run status '{status}': interrupted, or still running)"
            where = f"; it is in share {share_of(setting, settings, n).label}" if n else ""
            missing.append((setting.name, what + where))
            row.update(status=status, message=what, wall_time_s=row.get("wall_time_s", ""))
        index[setting.name] = row
    return Merge(index, failed, missing)


def _table(rows: list[dict], columns: list[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def vm_column(vf: float, statistic: str = "p99") -> str:
    return f"von_mises_{statistic}_over_E_at_{vf:g}"


@dataclasses.dataclass
class Analysis:
    runs: list[dict]
    settings: list[dict]
    curves: CurveSet
    histories: dict[str, Any]


def dem_jamming(directory: Path, friction: float, seed: int) -> dict:
    """The runs.csv columns of a run's DEM jamming fraction, from its ``precompact/summary.json``.

    ``jamming_fraction`` and ``jamming_uncertainty`` are the summary's ``jamming_volume_fraction``
    and ``jamming_uncertainty`` (onset of a persistent bottom pressure in the compress-and-relax
    DEM, docs/precompact.md); the protocol columns are its input volume fraction and its
    volume-fraction resolution at jamming. A summary of another friction or seed than the run's
    is an error (mixed set-ups).
    """
    path = Path(directory) / "precompact"
    summary = read_summary(path)
    if summary.get("status") != "completed":
        raise FemAppError(f"'{path / 'summary.json'}' is missing or not completed; run 'fem-app study sweep' again")
    particle = summary.get("friction", {}).get("particle")
    if particle != friction or summary.get("seed") != seed:
        raise FemAppError(f"'{path / 'summary.json'}' is for friction {particle} and seed {summary.get('seed')}, not "
                          f"the run's {friction:g} and {seed}; remove the run directory and run the sweep again")
    phi, unc = summary.get("jamming_volume_fraction"), summary.get("jamming_uncertainty")
    jammed = phi is not None and math.isfinite(phi)
    mech = summary.get("mechanical_coordination_at_jamming")
    return dict(jamming_fraction=float(phi) if jammed else math.nan,
                jamming_uncertainty=float(unc) if jammed and unc is not None else math.nan,
                pressure_exponent=math.nan, jamming_measure="precompact", start_fraction=summary["input_volume_fraction"],
                step=summary.get("jamming_resolution", math.nan),
                transmission_fraction="", plate_onset="", coordination_reference="",
                coordination_onset="" if mech is None else mech, coordination_consistent="",
                dem_final_volume_fraction=summary["final_volume_fraction"],
                note="" if jammed else "the DEM compaction found no jamming (no persistent bottom pressure)")


def _fem_jamming(run, cfg: StudyConfig, shape: str) -> dict:
    """The runs.csv columns of the jamming criterion of a FEM history (:func:`run_jamming`)."""
    try:
        jam = run_jamming(run, cfg.jamming, shape=shape)
    except JammingNotFound as e:
        return dict(jamming_fraction=math.nan, jamming_uncertainty=math.nan, pressure_exponent=math.nan,
                    jamming_measure=cfg.jamming.measure, start_fraction=float(run.history.volume_fraction.min()),
                    step=float(np.median(np.diff(np.sort(run.history.volume_fraction)))),
                    transmission_fraction="", plate_onset="", coordination_reference="",
                    coordination_onset="", coordination_consistent="", note=str(e))
    return dict(jamming_fraction=jam.fraction, jamming_uncertainty=jam.uncertainty,
                pressure_exponent=jam.exponent, jamming_measure=jam.measure,
                start_fraction=jam.start_fraction, step=jam.step,
                transmission_fraction="" if jam.transmission_fraction is None else jam.transmission_fraction,
                plate_onset="" if jam.plate_onset is None else jam.plate_onset,
                coordination_reference="" if jam.coordination_reference is None
                else jam.coordination_reference.value,
                coordination_onset=jam.coordination_fraction if jam.coordination_fraction is not None else "",
                coordination_consistent="" if jam.coordination_consistent is None else jam.coordination_consistent,
                note="")


def analyse(results: Path, cfg: StudyConfig, write: bool = True) -> Analysis:
    """Jamming and stresses of every done run; per-setting statistics; seed-averaged curves.

    With ``cfg.stages == "precompact"`` the jamming columns of every run come from its DEM
    (:func:`dem_jamming`), and the FEM runs among them add their von Mises columns and curves;
    otherwise every run is a FEM run and its jamming is the FEM criterion's.
    """
    results = Path(results)
    index = read_index(results)
    if not index:
        raise FemAppError(f"'{results}' holds no index.csv; run 'fem-app study sweep' first, or 'fem-app study merge' "
                          "after the shares of a sharded sweep (or give a study results directory)")
    run_rows, histories, groups = [], {}, {}
    stat = cfg.von_mises_statistic
    dem = cfg.stages == "precompact"
    for name, row in index.items():
        fem = row.get("stages", "all") == "all" and row.get("status") in DONE
        directory = results / row["directory"]
        if not (fem or (dem and precompact_status(directory) == "completed")):
            continue  # neither a done FEM run nor, in a DEM sweep, a done DEM compaction
        shape, friction, seed = row["shape"], float(row["friction"]), int(row["seed"])
        out = dict(name=name, shape=shape, friction=friction, seed=seed, stages=row.get("stages", "all"),
                   status=row["status"])
        run = read_run(directory) if fem else None
        out.update(dem_jamming(directory, friction, seed) if dem else _fem_jamming(run, cfg, shape))
        if run is not None:
            vf = run.history.volume_fraction
            order = np.argsort(vf, kind="stable")
            s = run.von_mises_over_E(stat)[order]
            for v in cfg.von_mises_at:
                out[vm_column(v, stat)] = float(np.interp(v, vf[order], s)) if vf.min() <= v <= vf.max() else math.nan
            out["final_volume_fraction"] = float(vf.max())
            histories[name] = run
        else:
            for v in cfg.von_mises_at:
                out[vm_column(v, stat)] = math.nan
            out["final_volume_fraction"] = out["dem_final_volume_fraction"]
        run_rows.append(out)
        groups.setdefault((shape, friction), []).append((out, run))
    settings, curves = [], []
    for (shape, friction), members in sorted(groups.items()):
        jams = np.array([m[0]["jamming_fraction"] for m in members], dtype=float)
        ok = jams[np.isfinite(jams)]
        srow = dict(shape=shape, friction=friction, runs=len(members), jammed_runs=len(ok),
                    jamming_mean=float(ok.mean()) if len(ok) else math.nan,
                    jamming_sd=float(ok.std(ddof=1)) if len(ok) > 1 else math.nan,
                    jamming_min=float(ok.min()) if len(ok) else math.nan,
                    jamming_max=float(ok.max()) if len(ok) else math.nan,
                    jamming_uncertainty_mean=float(np.nanmean([m[0]["jamming_uncertainty"] for m in members]))
                    if len(ok) else math.nan,
                    start_fraction_mean=float(np.mean([m[0]["start_fraction"] for m in members])),
                    step_median=float(np.median([m[0]["step"] for m in members])))
        paper = paper_jamming(shape, friction)
        srow["paper_jamming"] = paper if paper is not None else ""
        for v in cfg.von_mises_at:
            vals = np.array([m[0][vm_column(v, stat)] for m in members if m[1] is not None], dtype=float)
            srow[vm_column(v, stat)] = float(np.mean(vals)) if len(vals) and np.isfinite(vals).all() else math.nan
        settings.append(srow)
        fem_runs = [r for _, r in members if r is not None]
        srow["fem_runs"] = len(fem_runs)
        if not fem_runs:
            continue
        try:
            curves.append(average_curve(shape, friction, [
                (r.history.volume_fraction, r.normalised_pressure(),
                 r.von_mises_over_E("p99") if r.has_von_mises("p99") else np.full(len(r.history), np.nan),
                 r.von_mises_over_E("max")) for r in fem_runs
            ], step=cfg.curve_step))
        except FemAppError:
            pass
    curve_set = CurveSet(tuple(curves))
    if write:
        run_cols = ["name", "shape", "friction", "seed", "stages", "status", "jamming_fraction", "jamming_uncertainty",
                    "jamming_measure", "pressure_exponent", "transmission_fraction", "plate_onset", "start_fraction",
                    "step", "coordination_reference", "coordination_onset", "coordination_consistent",
                    "final_volume_fraction"] + (["dem_final_volume_fraction"] if dem else []) + \
                   [vm_column(v, stat) for v in cfg.von_mises_at] + ["note"]
        set_cols = ["shape", "friction", "runs", "jammed_runs", "fem_runs", "jamming_mean", "jamming_sd", "jamming_min",
                    "jamming_max", "jamming_uncertainty_mean", "start_fraction_mean", "step_median",
                    "paper_jamming"] + [vm_column(v, stat) for v in cfg.von_mises_at]
        write_text_atomic(results / "runs.csv", _table(run_rows, run_cols))
        write_text_atomic(results / "settings.csv", _table(settings, set_cols))
        write_curves(curve_set, results / "curves.csv")
    return Analysis(run_rows, settings, curve_set, histories)
