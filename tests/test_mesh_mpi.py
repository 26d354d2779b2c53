"""Mesh stage under mpirun -n 2: same cells per tag as serial, tags consistent on every rank."""

from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from fem_app.mesh.config import MeshConfig
from fem_app.mesh.io import load_mesh
from fem_app.mesh.lattice import lattice_packing
from fem_app.mesh.pipeline import mesh_packing
from fem_app.mesh.replicate import build_mesh
from fem_app.mesh.io import cells_per_tag


@pytest.fixture(scope="module")
def shared_dir(tmp_path_factory):
    comm = MPI.COMM_WORLD
    path = str(tmp_path_factory.mktemp("mpimesh")) if comm.rank == 0 else None
    return Path(comm.bcast(path, root=0))


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("shell", [None, 0.012])
def test_parallel_mesh_and_load_match_serial(shared_dir, shell):
    comm = MPI.COMM_WORLD
    p = lattice_packing(5, shell=shell, seed=4)
    serial = cells_per_tag(build_mesh(p, MeshConfig()).cell_tags)  # computed independently on each rank
    out = shared_dir / f"p{shell}.msh"
    summary = mesh_packing(p, out, MeshConfig(), comm)  # collective: rank 0 writes, all write the XDMF
    assert {int(k): v for k, v in summary["cells_per_tag"].items()} == serial
    for suffix in (".msh", ".xdmf"):
        L = load_mesh(out.with_suffix(suffix), comm)
        assert L.owned_cells_per_tag() == serial
        msh = L.mesh
        # the mesh really is distributed
        nloc = msh.topology.index_map(3).size_local
        assert min(comm.allgather(nloc)) > 0
        # every owned exterior facet is tagged with the particle id of its (local) cell
        from fem_app._dolfinx import exterior_facets

        nf = msh.topology.index_map(2).size_local
        ext = exterior_facets(msh)
        tagged = L.facet_tags.indices
        assert np.array_equal(np.sort(ext[ext < nf]), np.sort(tagged[tagged < nf]))
        f2c = msh.topology.connectivity(2, 3)
        value = np.full(msh.topology.index_map(3).size_local + msh.topology.index_map(3).num_ghosts, -1)
        value[L.cell_tags.indices] = L.particle_of_tag(L.cell_tags.values)
        cells = np.array([f2c.links(f)[0] for f in tagged])
        assert np.array_equal(value[cells], L.facet_tags.values)
        total_facets = comm.allreduce(int(np.count_nonzero(tagged < nf)))
        serial_facets = len(build_mesh(p, MeshConfig()).facets)
        assert total_facets == serial_facets
