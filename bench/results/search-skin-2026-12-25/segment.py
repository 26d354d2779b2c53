"""The first K load steps of a study run's compression again, on the current code: rows of history.csv
identical to the run's, and the time split.

    .venv/bin/python bench/results/search-skin-2026-12-25/segment.py RUN_DIR OUT_DIR K
    mpirun -n 2 .venv/bin/python bench/results/search-skin-2026-12-25/segment.py RUN_DIR OUT_DIR K

RUN_DIR: a run directory of ``fem-app study sweep`` / ``fem-app run`` (mesh.xdmf/.h5/.json/.msh and
config.json are read; the mesh is copied to OUT_DIR).
"""
import json, shutil, sys, time
from pathlib import Path
from mpi4py import MPI
from fem_app.config import from_mapping
from fem_app.compress.config import CompressConfig
from fem_app.compress.runner import run_compression
from fem_app.mesh.io import load_mesh

src, out, K = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
comm = MPI.COMM_WORLD
if comm.rank == 0:
    out.mkdir(parents=True, exist_ok=True)
    for f in ("mesh.xdmf", "mesh.h5", "mesh.json", "mesh.msh"):
        shutil.copy(src / f, out / f)
comm.Barrier()
cfg = from_mapping(CompressConfig, json.loads((src / "config.json").read_text())["compress"], "compress")
loaded = load_mesh(out / "mesh.xdmf", comm)
t = time.perf_counter()
s = run_compression(loaded.mesh, loaded.cell_tags, loaded.facet_tags, loaded.box, cfg, out, shell_offset=loaded.shell_offset,
                    progress=True, max_steps=K, true_volumes=loaded.true_volumes)
if comm.rank == 0:
    print("wall", time.perf_counter() - t, "timings", s["timings_s"], "searches", s.get("contact_searches"), "builds", s.get("contact_list_builds"))
    a = (src / "history.csv").read_text().splitlines()
    b = (out / "history.csv").read_text().splitlines()
    print("rows identical:", sum(x == y for x, y in zip(a[1:], b[1:])), "of", len(b) - 1)
