"""``fem-app study``: sweeps, jamming fractions, the HTML report, the design check and calibration.

Verbs (each a thin shell over :mod:`fem_app.study`):

* ``sweep CONFIG.toml``: run the missing runs of the [study] sweep, then analyse them
  (``--shard K/N``: only the K-th of N shares of the runs, no analysis);
* ``merge RESULTS_DIR``: after every share: the index and analysis of the whole sweep;
* ``report RESULTS_DIR``: analyse a study results directory and write the HTML report;
* ``jamming RUN_DIR|history.csv``: the jamming fraction of one run;
* ``design --pressure "100 kg/cm^2" --friction 0.1 --curves RESULTS_DIR``: the section-4.2 check;
* ``calibrate DATA.csv --curves RESULTS_DIR``: fit the friction (and modulus) to measurements.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from pathlib import Path

from ..errors import ConfigError

# Exit status of 'study sweep' and 'study merge': every planned run done / some failed / none done;
# of 'study merge' also: some runs not finished by any share, nothing written.
SWEEP_ALL_DONE, SWEEP_SOME_FAILED, SWEEP_NONE_DONE, MERGE_INCOMPLETE = 0, 3, 4, 5


def add_parser(sub) -> None:
    p = sub.add_parser("study", help="jamming, friction sweeps, figures, report, design check, calibration",
                       description="Turn compression results into the paper's figures and design answers.")
    verbs = p.add_subparsers(dest="study_command", metavar="VERB")
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])

    s = verbs.add_parser("sweep", help="run a friction x shape x seed sweep (resumable), then analyse it",
                         epilog=f"Exit status: {SWEEP_ALL_DONE} when every run of the sweep is done, "
                                f"{SWEEP_SOME_FAILED} when some failed, {SWEEP_NONE_DONE} when none is done, "
                                "2 for a configuration error.")
    s.add_argument("config", type=Path, help="TOML file with the run tables and a [study] table")
    s.add_argument("-o", "--output", type=Path, help="results directory (default: study.output of the config)")
    s.add_argument("--dry-run", action="store_true", help="list the runs and their status, run nothing")
    s.add_argument("--shard", metavar="K/N",
                   help="run only the K-th of N disjoint shares of the runs (1 <= K <= N), e.g. one Slurm array "
                        "task each; writes index-K-of-N.csv and no analysis: 'study merge' the shares when all "
                        "are done")
    s.set_defaults(func=run_sweep)

    m = verbs.add_parser("merge", help="merge the shares of a sharded sweep (--shard K/N) and analyse the whole",
                         description="Build index.csv, runs.csv, settings.csv and curves.csv of the whole sweep "
                                     "from the run directories and index-K-of-N.csv files of its shares, as an "
                                     "unsharded sweep would have; every run not done is named on one line.",
                         epilog=f"Exit status: {SWEEP_ALL_DONE} when every run is done, {SWEEP_SOME_FAILED} when "
                                f"some failed (or, with --partial, are missing), {SWEEP_NONE_DONE} when none is "
                                f"done, {MERGE_INCOMPLETE} when some runs are not finished by any share (nothing "
                                "written), 2 for an input error.")
    m.add_argument("results", type=Path, help="study results directory the shares wrote into")
    m.add_argument("--config", type=Path, help="the sweep's TOML file (default: the study.json the shares saved)")
    m.add_argument("--partial", action="store_true",
                   help="write the tables even though some runs are missing (they are listed and left out)")
    m.set_defaults(func=run_merge)

    r = verbs.add_parser("report", help="analyse a study results directory and write an HTML report")
    r.add_argument("results", type=Path, help="study results directory (with index.csv)")
    r.add_argument("--config", type=Path, help="TOML file whose [study] table sets the analysis "
                   "(default: the study.json the sweep saved)")
    r.add_argument("-o", "--output", type=Path, help="report directory (default: RESULTS/report)")
    r.set_defaults(func=run_report)

    j = verbs.add_parser("jamming", help="the jamming fraction of one compression run")
    j.add_argument("run", type=Path, help="compress result directory or its history.csv")
    j.add_argument("--box", type=float, nargs=3, metavar=("LX", "LY", "LZ"),
                   help="container sides, in the length unit of the run (default: summary.json)")
    j.add_argument("--youngs-modulus", type=float, metavar="E",
                   help="particle modulus, in the stress unit of the run's history (default: summary.json)")
    j.add_argument("--config", type=Path, help="TOML file whose [study.jamming] table sets the criterion")
    j.add_argument("--shape", choices=("ellipsoid", "sphere"),
                   help="particle shape, for the isostatic reference of the coordination cross-check")
    j.set_defaults(func=run_jamming_cmd)

    d = verbs.add_parser("design", help="battery design check: does a pressing pressure damage the particles?")
    d.add_argument("--pressure", required=True,
                   help="applied pressure with its unit (Pa, kPa, MPa, GPa, psi, bar, atm, kg/cm^2, ...), "
                        "e.g. '100 kg/cm^2', '9.8 MPa'")
    d.add_argument("--modulus", default="4.8 GPa", help="particle modulus E with its unit [default: 4.8 GPa]")
    d.add_argument("--ultimate", default="131 MPa", help="ultimate stress with its unit [default: 131 MPa]")
    d.add_argument("--friction", type=float, required=True, help="friction coefficient f (dimensionless, >= 0)")
    d.add_argument("--shape", default="ellipsoid", choices=("ellipsoid", "sphere"), help="[default: ellipsoid]")
    d.add_argument("--curves", type=Path, required=True, help="curves.csv or a study results directory")
    d.add_argument("--von-mises", choices=("p99", "max"), default="p99",
                   help="stress statistic: volume-weighted 99th percentile or single-cell maximum [default: p99]")
    d.add_argument("--measured-volume-fraction", type=float, metavar="VF",
                   help="also name the friction that reproduces this measured volume fraction at the pressure")
    d.set_defaults(func=run_design)

    c = verbs.add_parser("calibrate", help="fit the friction (and modulus) to measured pressure-density points")
    c.add_argument("data", type=Path, help="CSV with columns pressure, volume_fraction [, volume_fraction_sd]; "
                   "pressures with a unit ('9.8 MPa') or bare numbers in --pressure-unit")
    c.add_argument("--curves", type=Path, required=True, help="curves.csv or a study results directory")
    c.add_argument("--modulus", default="4.8 GPa",
                   help="particle modulus E with its unit (initial guess with --fit-modulus) [default: 4.8 GPa]")
    c.add_argument("--fit-modulus", action="store_true", help="also fit an effective modulus")
    c.add_argument("--modulus-factor", type=float, default=5.0, help="search E within E/x .. E*x [default: 5]")
    c.add_argument("--pressure-unit", help="unit of bare numbers in the pressure column (e.g. kg/cm^2, MPa)")
    c.add_argument("--shape", default="ellipsoid", choices=("ellipsoid", "sphere"), help="[default: ellipsoid]")
    c.set_defaults(func=run_calibrate)


def _number(value: float | None, flag: str, low: float = -math.inf, high: float = math.inf,
            low_open: bool = False) -> None:
    """ConfigError unless ``value`` (a flag's number) is finite and in range."""
    if value is None:
        return
    ok = math.isfinite(value) and (value > low if low_open else value >= low) and value <= high
    if not ok:
        lo = f"> {low:g}" if low_open else (f">= {low:g}" if math.isfinite(low) else "")
        rng = " and ".join(x for x in (lo, f"<= {high:g}" if math.isfinite(high) else "") if x)
        raise ConfigError(f"{flag} must be a finite number{' ' + rng if rng else ''}, got {value!r}")


def _text_input(path: Path, what: str, default_name: str | None = None) -> None:
    """Fail in one line if an input file (or DIR/default_name) is missing, a directory or binary."""
    from ..fileio import read_text_input

    if default_name and path.is_dir():
        path = path / default_name
    read_text_input(path, what)


def _study_config(path: Path | None):
    from ..config import CONFIG_TABLES, from_mapping, load_toml, section
    from ..study.config import StudyConfig

    if path is None:
        return StudyConfig(), {}
    data = load_toml(path)
    section(data, "study", CONFIG_TABLES)
    return from_mapping(StudyConfig, data.get("study", {}), "study"), data


def _comm():
    try:
        from mpi4py import MPI
    except ImportError:
        return None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.size > 1 else None


def _runner(spec: str):
    """The function that runs one setting: the pipeline, or the ``module:function`` of ``study.runner``."""
    if not spec:
        from ..pipeline import run

        return run
    module, _, name = spec.partition(":")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ConfigError(f"study.runner '{spec}' is not available ({e}); set [study] runner = 'module:function' "
                          "to the pipeline's run(config, directory, resume)") from None
    if not callable(fn):
        raise ConfigError(f"study.runner '{spec}' is not a function")
    return fn


def run_sweep(args: argparse.Namespace) -> int:
    from ..config import to_mapping
    from ..fileio import check_output_dir, json_text, write_text_atomic
    from ..study.sweep import Shard, check_shard, check_tables, plan, read_index, run_status, run_sweep as sweep

    shard = Shard.parse(args.shard) if args.shard is not None else None
    cfg, data = _study_config(args.config)
    results = args.output or (args.config.parent / cfg.output)
    check_output_dir(results, "study results directory", inputs=(args.config,))
    check_tables(data, cfg)
    settings = plan(cfg)
    if shard is not None:
        check_shard(shard, settings)
        settings = shard.select(settings)
    comm = _comm()
    rank0 = comm is None or comm.rank == 0
    if args.dry_run:
        if not rank0:
            return 0
        index = read_index(results, shard.index_name if shard else "index.csv")
        for s in settings:
            state = run_status(results / "runs" / s.name, s.fem)
            if state == "missing" and index.get(s.name, {}).get("status") == "failed":
                state = "failed"
            print(f"{s.name}: {state}{'' if s.fem else ' (pack + precompact only)'}")
        return 0
    runner = _runner(cfg.runner)
    base = json.loads(json_text({k: v for k, v in data.items() if k != "study"}))
    _check_sweep_config(results, base)
    if rank0:
        results.mkdir(parents=True, exist_ok=True)
        # every share writes the same two files (atomically: shares on other nodes may do it at the same time)
        write_text_atomic(results / "study.json", json_text(to_mapping(cfg)))
        write_text_atomic(results / SWEEP_CONFIG, json_text(base))
    index = sweep(data, cfg, results, runner, comm=comm, shard=shard)
    if shard is not None:
        return _share_done(results, shard, settings, index) if rank0 else _exit_status(settings, index)[0]
    return _finish(results, cfg, index, "sweep") if rank0 else _exit_status(settings, index)[0]


def _exit_status(settings, index) -> tuple[int, list[str], list[str]]:
    """(exit status, done runs, runs not done) of ``settings`` by their ``index`` rows."""
    from ..study.sweep import is_done

    done = [s.name for s in settings if is_done(index.get(s.name, {}).get("status", ""), s.fem)]
    rest = [s.name for s in settings if s.name not in done]
    return (SWEEP_ALL_DONE if not rest else (SWEEP_SOME_FAILED if done else SWEEP_NONE_DONE)), done, rest


def _share_done(results: Path, shard, settings, index) -> int:
    """The closing lines of a share (rank 0): no analysis, which needs every share."""
    code, done, failed = _exit_status(settings, index)
    print(f"share {shard.label}: {len(done)} of {len(settings)} runs done -> {results / shard.index_name}; when "
          f"every share is done: fem-app study merge {results}")
    if failed:
        print(f"fem-app: share {shard.label}: {len(failed)} of {len(settings)} runs failed ("
              f"{', '.join(failed[:3])}{', ...' if len(failed) > 3 else ''}); see {results / shard.index_name}",
              file=sys.stderr)
    return code


def _finish(results: Path, cfg, index, verb: str) -> int:
    """Analyse a whole sweep's results (rank 0): runs.csv, settings.csv, curves.csv (and Fig. 8 for a
    DEM sweep), the per-setting lines; the exit status of the sweep."""
    from ..study.sweep import analyse, plan

    settings = plan(cfg)
    code, done, failed = _exit_status(settings, index)
    word = "failed" if verb == "sweep" else "not done"  # a partial merge also leaves out missing runs
    a = analyse(results, cfg)
    print(f"{verb}: {len(a.runs)} runs analysed, {len(failed)} {word} -> {results}/settings.csv, runs.csv, "
          "curves.csv")
    if cfg.stages == "precompact":  # Fig. 8 from the DEM jamming fractions
        from ..study.plots import jamming_figure

        fig = jamming_figure(a, results / "fig8_jamming_friction.png")
        print(f"  jamming fractions from the DEM (precompact/summary.json of each run); "
              f"{sum(s['fem_runs'] for s in a.settings)} FEM runs{'; ' + str(fig) if fig else ''}")
    for s in a.settings:
        print(f"  {s['shape']:9s} f = {s['friction']:<5g} jamming {s['jamming_mean']:.4f} "
              f"(sd {s['jamming_sd']:.2g} over {s['jammed_runs']} of {s['runs']} runs)")
    if failed:
        print(f"fem-app: {verb}: {len(done)} of {len(settings)} runs done, {len(failed)} {word} ("
              f"{', '.join(failed[:3])}{', ...' if len(failed) > 3 else ''}); see {results / 'index.csv'}",
              file=sys.stderr)
    return code


def run_merge(args: argparse.Namespace) -> int:
    """``study merge``: index.csv of the whole sweep from its shares, then the sweep's analysis."""
    from ..errors import InputFileError
    from ..fileio import check_output_dir, json_text
    from ..study.sweep import INDEX, merge_shares, share_indexes, write_index

    results = args.results
    if not results.is_dir():
        raise InputFileError(f"results directory '{results}' not found; give the directory the shares wrote into "
                             "(study.output of the config, or their -o)")
    check_output_dir(results, "study results directory")
    if args.config is not None:
        cfg, data = _study_config(args.config)
        _check_sweep_config(results, json.loads(json_text({k: v for k, v in data.items() if k != "study"})))
    elif (results / "study.json").exists():
        cfg = _saved_config(results)
    else:
        raise InputFileError(f"'{results}' holds no study.json (a sweep or share writes it when it starts); run "
                             "the shares first, or give --config")
    if not share_indexes(results) and not (results / INDEX).exists():
        raise InputFileError(f"'{results}' holds no index-K-of-N.csv and no index.csv: no share has run there; "
                             "run 'fem-app study sweep CONFIG --shard K/N' first")
    comm = _comm()
    if comm is not None and comm.rank != 0:
        return 0
    merged = merge_shares(cfg, results)
    for name, why in merged.failed:
        print(f"fem-app: merge: failed: {name}: {why}", file=sys.stderr)
    for name, why in merged.missing:
        print(f"fem-app: merge: missing: {name}: {why}", file=sys.stderr)
    if merged.missing and not args.partial:
        print(f"fem-app: merge: {len(merged.missing)} of {len(merged.index)} runs not finished by any share; nothing "
              "written: run their shares again (they resume), or give --partial", file=sys.stderr)
        return MERGE_INCOMPLETE
    write_index(results, merged.index)
    return _finish(results, cfg, merged.index, "merge")


SWEEP_CONFIG = "sweep_config.json"  # the run tables a study was started with


def _check_sweep_config(results: Path, base: dict) -> None:
    """A study directory continued with other run tables would mix two set-ups in one table of
    results: refuse it, naming the key (the per-run keys pack.shape, pack.seed, compress.friction
    and what a resumed compression may change are exempt)."""
    from ..compress.checkpoint import RESUME_MAY_CHANGE, config_differences

    path = results / SWEEP_CONFIG
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    exempt = {"pack": frozenset({"shape", "seed"}), "compress": RESUME_MAY_CHANGE | {"friction"},
              "run": frozenset({"plot", "progress"})}
    for table in sorted(set(old) | set(base)):
        a, b = old.get(table, {}), base.get(table, {})
        if not (isinstance(a, dict) and isinstance(b, dict)):
            continue
        diff = config_differences(a, b, table, exempt.get(table, frozenset()))
        if diff:
            raise ConfigError(f"study directory '{results}' was started with other settings: {diff[0]} (from its "
                              f"{SWEEP_CONFIG}); its runs would mix two set-ups: restore the value or give another "
                              "-o / study.output")


def _saved_config(results: Path):
    from ..config import from_mapping
    from ..errors import InputFileError
    from ..study.config import StudyConfig

    path = results / "study.json"
    if not path.exists():
        return StudyConfig()
    try:
        return from_mapping(StudyConfig, json.loads(path.read_text(encoding="utf-8")), "study")
    except json.JSONDecodeError as e:
        raise InputFileError(f"'{path}' is not valid JSON ({e.msg}); remove it or give --config") from None
    except ConfigError as e:
        # a study.json written by another version of fem_app (keys renamed or removed since)
        raise ConfigError(f"{e} (in '{path}', written when the study started); give the study's configuration "
                          "with --config to analyse it with the current [study] settings") from None


def run_report(args: argparse.Namespace) -> int:
    from ..errors import InputFileError
    from ..study.report import write_report

    from ..fileio import check_output_dir

    if not args.results.is_dir():
        raise InputFileError(f"results directory '{args.results}' not found")
    check_output_dir(args.output or args.results / "report", "report directory")
    cfg = _study_config(args.config)[0] if args.config else _saved_config(args.results)
    rep = write_report(args.results, cfg, args.output)
    print(f"report: {rep.path} ({len(rep.files) - 1} figures)")
    return 0


def run_jamming_cmd(args: argparse.Namespace) -> int:
    from ..study.history import read_run
    from ..study.jamming import run_jamming

    for v in args.box or ():
        _number(v, "--box", 0.0, low_open=True)
    _number(args.youngs_modulus, "--youngs-modulus", 0.0, low_open=True)
    _text_input(args.run, "history file", "history.csv")
    cfg = _study_config(args.config)[0]
    run = read_run(args.run, box=args.box, youngs_modulus=args.youngs_modulus)
    res = run_jamming(run, cfg.jamming, shape=args.shape)
    print(res.describe())
    if res.coordination_reference is None and run.history.has("mechanical_coordination_number"):
        print("no coordination cross-check: give --shape (or [study.jamming] coordination_reference)")
    return 0


def _pressure(text: str, what: str) -> tuple[float, str | None]:
    from ..study.units import parse_pressure, split_unit

    return parse_pressure(text, what=what), split_unit(text)


def run_design(args: argparse.Namespace) -> int:
    from ..study.calibrate import Observation, calibrate
    from ..study.curves import read_curves
    from ..study.design import design_check

    p, unit = _pressure(args.pressure, "pressure")
    E, _ = _pressure(args.modulus, "modulus")
    su, _ = _pressure(args.ultimate, "ultimate stress")
    _number(args.friction, "--friction", 0.0)
    _number(args.measured_volume_fraction, "--measured-volume-fraction", 0.0, 1.0, low_open=True)
    _text_input(args.curves, "curves file", "curves.csv")
    curves = read_curves(args.curves)
    r = design_check(curves, p, E, su, args.friction, args.shape, unit, statistic=args.von_mises)
    for i, line in enumerate(r.reasoning, 1):
        print(f"{i}. {line}")
    if args.measured_volume_fraction is not None:
        vf = args.measured_volume_fraction
        if not 0 < vf < 1:
            raise ConfigError("--measured-volume-fraction must lie in (0, 1)")
        cal = calibrate(curves, [Observation(p, vf, None, args.pressure)], E, args.shape)
        print(f"{len(r.reasoning) + 1}. measured volume fraction {vf:.4f} at this pressure: the friction that "
              f"reproduces it is f = {cal.friction:.3g} (predicted {cal.predicted[0]:.4f})")
    what = "99th-percentile von Mises" if args.von_mises == "p99" else "max von Mises"
    print(f"DAMAGE: {what} exceeds the ultimate stress" if r.damaged else
          f"OK: {what} stays below the ultimate stress")
    return 0


def run_calibrate(args: argparse.Namespace) -> int:
    from ..study.calibrate import calibrate, read_observations
    from ..study.curves import read_curves
    from ..study.units import unit_factor

    if args.pressure_unit:
        unit_factor(args.pressure_unit)
    _number(args.modulus_factor, "--modulus-factor", 1.0, 1e6, low_open=True)
    E, _ = _pressure(args.modulus, "modulus")
    _text_input(args.data, "data file")
    _text_input(args.curves, "curves file", "curves.csv")
    obs = read_observations(args.data, args.pressure_unit)
    curves = read_curves(args.curves)
    res = calibrate(curves, obs, E, args.shape, fit_modulus=args.fit_modulus, modulus_factor=args.modulus_factor)
    for line in res.lines():
        print(line)
    return 0
