"""Benchmark of the whole pipeline on Table-2 ellipsoids: pack -> mesh -> compress.

For each particle count N (default 50, 200, 500): N Table-2 ellipsoids (Yi, Wang & Sastry
2006) in a box of aspect 1 : 1 : 2 at the initial volume fraction ``--initial-vf`` (pack
fraction, default 0.55 as in the main demo), friction ``--friction`` (default 0.1; Table 3's 1000-particle
case: 0.5; side walls frictionless), compressed to the (mesh) volume fraction
``--final-vf`` (default 0.70). Prints per run: wall time, load reached, steps, Newton
iterations, the time split (contact search, contact assembly, bulk assembly, linear solve,
matrix setup, output; max over ranks), the ratio of the compression time to its floor (Newton
iterations x one linear solve, i.e. the solves' total) and the peak memory (max RSS per rank, summed).
Solver: the demo's settings, with ``--linear-solver particles`` (default: GMRES with the
per-particle two-level preconditioner) or ``mumps`` (LU; serial runs use PETSc's own LU
with AMD ordering, ``--factor-reuse 1`` keeps factorisations).
Load steps grow up to ``--max-step`` (default 0.0125 of the travel: at 0.025 the 50-particle
bed ends on another branch, its force 8 % higher; bench/README.md), line search ``--line-search``
(default bt).
``--max-steps K`` stops each compression after K steps (status "paused"): the per-step
figures are then measured, the totals are not. ``--resume`` continues the runs in
``--output`` from their checkpoints (a killed or paused run); the printed times then add up
every session of the run (``bench_segments.json``; peak memory: the largest). Serial or under mpirun::

    .venv/bin/python bench/bench_run.py --counts 50
    mpirun -n 2 .venv/bin/python bench/bench_run.py --counts 50

Outputs go to ``--output`` (default /tmp/fem_app_bench_run/np<P>/N<N>).
"""

from __future__ import annotations

import argparse
import json
import resource
import signal
import time
from pathlib import Path

from mpi4py import MPI

from fem_app.compress.config import CompressConfig
from fem_app.compress.runner import run_compression
from fem_app.compress.stepping import StepTooSmall
from fem_app.mesh.config import MeshConfig
from fem_app.mesh.io import load_mesh
from fem_app.mesh.pipeline import mesh_packing
from fem_app.parallel import on_root
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.pack.packing import write_packing

TABLE2_VOLUME = 4.0 / 3.0 * 3.141592653589793 * 0.0767 * 0.0604 * 0.0515


def box_for(count: int, vf: float) -> tuple[float, float, float]:
    """Box L x L x 2L holding ``count`` Table-2 ellipsoids at volume fraction ``vf``."""
    L = (count * TABLE2_VOLUME / vf / 2.0) ** (1.0 / 3.0)
    return (round(L, 5), round(L, 5), round(2 * L, 5))


def _lu_options(args, comm) -> tuple[str, ...]:
    """Serial LU runs: PETSc's own LU with AMD ordering (the fastest measured, bench/README.md)."""
    if args.linear_solver == "mumps" and comm.size == 1 and args.serial_lu == "petsc":
        return ("pc_factor_mat_solver_type petsc", "pc_factor_mat_ordering_type amd")
    return ()


def compress_config(args, comm) -> CompressConfig:
    """The [compress] configuration of the benchmark from its command-line ``args``."""
    return CompressConfig(final_volume_fraction=args.final_vf, friction=args.friction, side_wall_friction=0.0,
                          regularisation=args.regularisation, steps=args.steps, easy_iterations=8, grow_factor=2.0,
                          max_step=args.max_step,
                          linear_solver=args.linear_solver, factor_reuse=bool(args.factor_reuse),
                          fields_every=10**6, contact_pass_rtol=args.contact_pass_rtol,
                          contact_pass_iterations=args.contact_pass_iterations, contact_max_passes=args.contact_max_passes,
                          contact_first_pass_factor=args.first_pass_factor,
                          contact_first_pass_iterations=args.first_pass_iterations,
                          snes_rtol=args.snes_rtol, line_search=args.line_search,
                          stabilisation_passes=args.stabilisation_passes,
                          stabilisation_max_passes=args.stabilisation_max_passes,
                          stabilisation_tol=args.stabilisation_tol, stabilisation_shrink=args.stabilisation_shrink,
                          petsc_options=_lu_options(args, comm) + tuple(args.petsc_option))


def bench(count: int, args, comm) -> dict:
    out = Path(args.output) / f"np{comm.size}" / f"N{count}"
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    resume = args.resume and (out / "checkpoint.npz").exists()
    t0 = time.perf_counter()
    pcfg = PackConfig(count=count, box=box_for(count, args.initial_vf), seed=args.seed, export_vtu=False)

    def pack():
        packing, _ = generate_packing(pcfg)
        write_packing(packing, out / "packing.csv")
        return packing

    if not resume:
        packing = comm.bcast(on_root(comm, pack), root=0)
    t_pack = time.perf_counter() - t0
    t0 = time.perf_counter()
    if not resume:
        mesh_packing(packing, out / "mesh.msh", MeshConfig(element_size=args.element_size), comm)
    loaded = load_mesh(out / "mesh.xdmf", comm)
    t_mesh = time.perf_counter() - t0
    cfg = compress_config(args, comm)
    if resume:  # the call this one continues may have been interrupted: count its time now
        _record_interrupted(out, _read_summary(out, comm), comm)
    t0 = time.perf_counter()
    try:
        s = run_compression(loaded.mesh, loaded.cell_tags, loaded.facet_tags, loaded.box, cfg, out,
                            shell_offset=loaded.shell_offset, progress=args.progress, max_steps=args.max_steps,
                            resume=resume, true_volumes=loaded.true_volumes)
    except StepTooSmall:
        s = json.loads((out / "summary.json").read_text()) if comm.rank == 0 else None
        s = comm.bcast(s, root=0)
    t_comp = time.perf_counter() - t0
    rss = comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=MPI.SUM)
    hist = (out / "history.csv").read_text().splitlines() if comm.rank == 0 else []
    col = hist[0].split(",").index("newton_iterations") if hist else 0  # by name: the columns grow
    its = sum(int(line.split(",")[col]) for line in hist[1:]) if hist else 0
    segment = dict(compress_s=t_comp, timings=s.get("timings_s", {}), factorisations=s.get("lu_factorisations"),
                   peak_mb=rss, pack_s=t_pack, mesh_s=t_mesh, load=s["load"])
    segments = _segments(out, segment, resume, comm)  # a resumed run adds up its sessions
    total = lambda key: sum(g[key] or 0 for g in segments)  # noqa: E731
    timings = {k: sum(g["timings"].get(k, 0.0) for g in segments) for k in segment["timings"]}
    return dict(N=count, ranks=comm.size, cells=s["cells"], dofs=s["dofs"], status=s["status"], load=s["load"],
                vf=(s["last"] or {}).get("volume_fraction", float("nan")), steps=s["steps"], newton=its,
                factorisations=total("factorisations") if segment["factorisations"] is not None else None,
                pack_s=segments[0]["pack_s"], mesh_s=segments[0]["mesh_s"], compress_s=total("compress_s"),
                timings=timings, peak_mb=max(g["peak_mb"] for g in segments), sessions=len(segments))


def _read_summary(out: Path, comm) -> dict | None:
    path = out / "summary.json"
    s = json.loads(path.read_text()) if comm.rank == 0 and path.exists() else None
    return comm.bcast(s, root=0)


def _write_segments(path: Path, segments: list[dict]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(segments, indent=1))
    tmp.replace(path)


def _record_interrupted(out: Path, previous: dict | None, comm) -> None:
    """Add the segment of an interrupted call (killed at the end of a session, or Ctrl-C: its
    summary.json was written, its segment not) to bench_segments.json, at the start of the
    call that resumes it, so that a chain of interrupted calls keeps every segment."""
    path = out / "bench_segments.json"
    if comm.rank == 0 and previous is not None:
        segments = json.loads(path.read_text()) if path.exists() else []
        if previous.get("load", 0.0) > max((g.get("load", 0.0) for g in segments), default=0.0):
            segments.append(dict(compress_s=previous.get("wall_time_s", 0.0), timings=previous.get("timings_s", {}),
                                 factorisations=previous.get("lu_factorisations"), peak_mb=0.0, pack_s=0.0,
                                 mesh_s=0.0, load=previous["load"], note="interrupted call, from its summary.json"))
            _write_segments(path, segments)
    comm.barrier()


def _segments(out: Path, segment: dict, resume: bool, comm) -> list[dict]:
    """The compression segments of this run (one per call; ``--resume`` appends), kept in
    bench_segments.json."""
    path = out / "bench_segments.json"
    segments = []
    if comm.rank == 0:
        if resume and path.exists():
            segments = json.loads(path.read_text())
        segments.append(segment)
        _write_segments(path, segments)
    return comm.bcast(segments, root=0)


def parser() -> argparse.ArgumentParser:
    """The benchmark's command line."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--counts", type=int, nargs="+", default=[50, 200, 500])
    ap.add_argument("--initial-vf", type=float, default=0.55, help="packing fraction (as the main demo)")
    ap.add_argument("--final-vf", type=float, default=0.70)
    ap.add_argument("--element-size", type=float, default=0.5)
    ap.add_argument("--friction", type=float, default=0.1, help="particle-particle and plate friction (0.5 in Table 3)")
    ap.add_argument("--regularisation", type=float, default=1e-2)
    ap.add_argument("--linear-solver", default="particles", choices=("particles", "mumps", "gamg"))
    ap.add_argument("--serial-lu", default="petsc", choices=("petsc", "mumps"), help="LU package of serial runs")
    ap.add_argument("--factor-reuse", type=int, default=1, choices=(0, 1), help="keep LU factorisations (1, default)")
    ap.add_argument("--steps", type=int, default=40,
                    help="nominal steps: first step 1/steps; the drag coefficient scales with (1/steps)/dt (docs/stabilisation.md, eq. S2)")
    ap.add_argument("--max-step", type=float, default=0.0125,
                    help="largest load step (fraction of the travel; steps of 0.025 moved the 50-particle final force by 8 %%)")
    ap.add_argument("--line-search", default="bt", choices=("bt", "l2", "basic", "cp"),
                    help="SNES line search (bt: 1 cut attempt instead of 10 on the 50-particle bed)")
    ap.add_argument("--contact-pass-rtol", type=float, default=1e-2, help="compress.contact_pass_rtol")
    ap.add_argument("--contact-pass-iterations", type=int, default=1, help="compress.contact_pass_iterations")
    ap.add_argument("--contact-max-passes", type=int, default=12, help="compress.contact_max_passes")
    ap.add_argument("--first-pass-factor", type=float, default=5.0,
                    help="compress.contact_first_pass_factor (first pass solved to this x contact_pass_rtol x R0; "
                         "the bed default 5; 0.1 before 2026-12-22)")
    ap.add_argument("--first-pass-iterations", type=int, default=0,
                    help="compress.contact_first_pass_iterations (1: search after every Newton iteration)")
    ap.add_argument("--snes-rtol", type=float, default=1e-8, help="compress.snes_rtol")
    # the proximal passes of the drag (docs/stabilisation.md); defaults: the compress defaults
    ap.add_argument("--stabilisation-passes", type=int, default=CompressConfig.stabilisation_passes,
                    help="compress.stabilisation_passes (anchors asked for by the drag per step; 1: w = u_prev)")
    ap.add_argument("--stabilisation-max-passes", type=int, default=CompressConfig.stabilisation_max_passes,
                    help="compress.stabilisation_max_passes (anchors per step at most)")
    ap.add_argument("--stabilisation-tol", type=float, default=CompressConfig.stabilisation_tol,
                    help="compress.stabilisation_tol (passes stop at net drag <= this x max(plate, bottom force))")
    ap.add_argument("--stabilisation-shrink", type=float, default=CompressConfig.stabilisation_shrink,
                    help="compress.stabilisation_shrink (drag coefficient x this after a slow pass; 1: fixed)")
    ap.add_argument("--petsc-option", action="append", default=[], metavar="'NAME VALUE'",
                    help="extra compress.petsc_options entry (repeatable), e.g. 'snes_lag_jacobian 2'")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--resume", action="store_true", help="continue runs from their checkpoints in --output")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--output", default="/tmp/fem_app_bench_run")
    return ap


def main():
    args = parser().parse_args()
    # kill (SIGTERM) and Ctrl-C, also in a background job (which ignores SIGINT), stop a run the
    # way Ctrl-C does: the compression writes its summary.json, so --resume counts the segment.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    comm = MPI.COMM_WORLD
    for n in args.counts:
        try:
            r = bench(n, args, comm)
        except KeyboardInterrupt:
            if comm.rank == 0:
                print(f"N={n}: interrupted (summary.json written); continue with --resume", flush=True)
            raise SystemExit(130)
        if comm.rank == 0:
            t = r["timings"]
            split = ", ".join(f"{k} {v:.1f}" for k, v in t.items())
            per_it = r["compress_s"] / max(r["newton"], 1)
            # the floor of a run: its Newton iterations x the time of one linear solve (the solves' total)
            solve = t.get("linear_solve", 0.0)
            floor = f"; time / floor (Newton iterations x one linear solve) {r['compress_s'] / solve:.2f}" if solve > 0 else ""
            print(f"N={r['N']} np={r['ranks']}: {r['cells']} tets, {r['dofs']} dofs; {r['status']} at load "
                  f"{r['load']:.3f} (vf {r['vf']:.3f}); {r['steps']} steps, {r['newton']} Newton iterations"
                  + (f", {r['factorisations']} LU factorisations" if r["factorisations"] is not None else "") + "; wall "
                  f"pack {r['pack_s']:.1f} s, mesh {r['mesh_s']:.1f} s, compress {r['compress_s']:.1f} s "
                  f"({per_it:.2f} s/iteration; {r['sessions']} session(s)); split [s]: {split}{floor}; peak memory "
                  f"{r['peak_mb']:.0f} MB", flush=True)


if __name__ == "__main__":
    main()
