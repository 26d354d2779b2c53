"""Cost of one contact search with and without kept candidate lists (``contact_search_skin``).

Loads a mesh written by the mesh stage (e.g. a bed of the study), builds
:class:`~fem_app.compress.contact.ParticleContact` for each skin and calls ``search`` at
u = 0 three times: the first call builds the candidate lists (broad and mid phase, then
the narrow phase), the later ones reuse them (narrow phase only; with skin 0 every call is
a full search). Prints per skin: the candidate (point, facet) pairs, the contact points
found, the CPU time of the first call and the mean of the later ones, and the narrow phase
of the last call alone (CPU seconds of the process, max over ranks: the figures hold on a
shared machine, where wall times do not). The contact points are checked to be the same for every skin::

    .venv/bin/python bench/bench_search_skin.py MESH.xdmf [--skins 0 0.25 0.5 1]
    mpirun -n 2 .venv/bin/python bench/bench_search_skin.py MESH.xdmf
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from dolfinx import fem
from mpi4py import MPI

from fem_app import _dolfinx
from fem_app.compress.contact import ParticleContact
from fem_app.compress.contact import particle_contact as pcmod
from fem_app.mesh.io import load_mesh


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mesh")
    ap.add_argument("--skins", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0])
    ap.add_argument("--margin", type=float, default=0.5)
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    loaded = load_mesh(args.mesh, comm)
    V = _dolfinx.vector_function_space(loaded.mesh, 1)
    u, up = fem.Function(V), fem.Function(V)
    narrow_time = [0.0]
    project = pcmod.project

    def timed_project(*a, **k):
        t = time.process_time()
        out = project(*a, **k)
        narrow_time[0] += time.process_time() - t
        return out

    pcmod.project = timed_project
    reference = None
    for skin in args.skins:
        pc = ParticleContact(loaded.mesh, loaded.cell_tags, loaded.facet_tags, V, 1e3, 0.3, friction=0.1,
                             margin=args.margin, shell_offset=loaded.shell_offset, search_skin=skin)
        times = []
        for _ in range(3):
            narrow_time[0] = 0.0
            comm.Barrier()
            t = time.process_time()
            rep = pc.search(u, up)
            times.append(comm.allreduce(time.process_time() - t, op=MPI.MAX))
        narrow = comm.allreduce(narrow_time[0], op=MPI.MAX)
        pairs = comm.allreduce(len(pc._lists.candidates[1]), op=MPI.SUM)
        rows = np.column_stack([pc._pts.nodes, pc._pts.qi])
        found = rows[np.lexsort(rows.T[::-1])]
        if reference is None:
            reference = found
        same = comm.allreduce(int(np.array_equal(found, reference)), op=MPI.MIN)
        if comm.rank == 0:
            print(f"skin {skin:4.2f}: candidate pairs {pairs:9d}, contact points {rep.points:7d}, "
                  f"first search {times[0]:6.3f} s CPU, later searches {np.mean(times[1:]):6.3f} s "
                  f"(narrow phase of the last {narrow:6.3f} s), lists built {pc.list_builds}, "
                  f"points as skin {args.skins[0]}: {'yes' if same else 'NO'}", flush=True)


if __name__ == "__main__":
    main()
