"""Volume fractions in the particles' true volume (docs/volume.md).

Mesh stage: particle nodes scaled towards the ellipsoid volume where the clearance allows,
never into a neighbour or a wall (checked here with an independent exact test). Compress
stage: volume_fraction = sum_b V_true,b V_mesh,b(t) / V_mesh,b(0) / (Lx Ly H), so the first
history row is the packing's nominal fraction and final_volume_fraction is reached in
true volume. A bed jammed by construction transmits load to the bottom from the first step.
"""

import json

import numpy as np
import pytest
from mpi4py import MPI
from scipy.spatial import ConvexHull

from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.formats.history import read_rows
from fem_app.compress.runner import run_compression
from fem_app.mesh.config import MeshConfig
from fem_app.mesh.io import load_mesh
from support.lattice import lattice_packing
from fem_app.mesh.pipeline import mesh_packing
from fem_app.mesh.quality import region_volumes
from fem_app.mesh.replicate import build_mesh
from fem_app.mesh.volume import MARGIN, mesh_particle_volumes, scale_to_true_volume, surface_nodes
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.geometry.ellipsoid import TABLE2_AXES, ellipsoid_volume, random_quaternions
from fem_app.geometry.overlap import bounding_radii, candidate_pairs
from fem_app.pack.packing import Packing

COMM = MPI.COMM_SELF


def hulls_intersect(p: np.ndarray, q: np.ndarray) -> bool:
    """Exact test, independent of the LP of fem_app.mesh.volume: the convex hulls of p and q
    intersect iff the origin lies in the hull of the Minkowski difference p - q."""
    diff = (p[:, None, :] - q[None, :, :]).reshape(-1, 3)
    hull = ConvexHull(diff)
    return bool(np.all(hull.equations[:, :3] @ np.zeros(3) + hull.equations[:, 3] <= 1e-15))


@pytest.fixture(scope="module")
def dense():
    """A pack-stage packing at 0.5 (overlap removal leaves many pairs within the gap 1e-3)."""
    p, _ = generate_packing(PackConfig(count=24, box=(0.3, 0.3, 0.6), volume_fraction=0.5, seed=3))
    inscribed = build_mesh(p, MeshConfig())
    scaled = build_mesh(p, MeshConfig())
    res = scale_to_true_volume(scaled, p)
    return p, inscribed, scaled, res


def test_particles_with_room_get_the_true_volume_at_the_default_element_size(tmp_path):
    p = lattice_packing(8, seed=4)  # Table-2 ellipsoids, 5 % clearance
    side = mesh_packing(p, tmp_path / "lat.msh", MeshConfig(), COMM)
    v = side["particle_volumes"]
    assert v["inscribed_error"]["mean"] == pytest.approx(-0.062, abs=0.002)  # the inscribed polyhedron
    assert v["limited"] == 0 and all(b is None for b in v["limited_by"])
    assert np.allclose(v["true"], ellipsoid_volume(p.outer_axes), rtol=1e-14)
    assert np.allclose(v["mesh"], v["true"], rtol=1e-12)  # exact, not only to 1 %
    assert abs(side["volume_error"]["min"]) < 1e-12 and abs(side["volume_error"]["max"]) < 1e-12
    # the file holds the scaled nodes: volumes from the loaded mesh
    L = load_mesh(tmp_path / "lat.msh", COMM)
    tets = L.mesh.geometry.dofmap.array.reshape(-1, 4)
    tag = np.empty(len(tets), np.int64)
    tag[L.cell_tags.indices] = L.cell_tags.values
    got = region_volumes(L.mesh.geometry.x, tets, tag)
    assert np.allclose([got[i] for i in p.ids], v["true"], rtol=1e-12)
    assert L.true_volumes == {int(i): float(x) for i, x in zip(p.ids, v["true"])}


def test_scaled_particles_do_not_overlap_neighbours_or_walls(dense):
    p, inscribed, scaled, res = dense
    assert res.limited > 0  # the packing gap is smaller than the vertices' protrusion: limits are exercised
    assert np.all(res.scale >= 1.0) and np.all(res.scale <= res.full_scale + 1e-15)
    assert np.all(res.mesh >= res.inscribed) and np.all(res.mesh <= res.true * (1 + 1e-12))
    assert np.allclose(mesh_particle_volumes(scaled), res.mesh, rtol=1e-12)
    assert np.all(scaled.x >= 0.0) and np.all(scaled.x <= p.box)
    nodes = surface_nodes(scaled)
    pairs = candidate_pairs(p.centres, bounding_radii(p.outer_axes), float(res.full_scale.max()) * 1.01)
    assert len(pairs) > p.count
    for i, j in pairs:
        assert not hulls_intersect(scaled.x[nodes[i]], scaled.x[nodes[j]]), (i + 1, j + 1)


def test_limited_particles_reach_their_neighbour_or_wall(dense):
    """Regrowth: a limited particle, grown by a little more than the kept margin, would overlap."""
    p, inscribed, scaled, res = dense
    nodes = surface_nodes(scaled)
    grow = 1.0 + 3.0 * MARGIN
    for k in np.nonzero(res.scale < res.full_scale * (1 - 1e-12))[0]:
        if res.scale[k] == 1.0:  # touching within the margin before any scaling
            continue
        bigger = p.centres[k] + grow * (scaled.x[nodes[k]] - p.centres[k])
        lim = res.limited_by[k]
        if lim == "wall":
            assert np.any(bigger < 0.0) or np.any(bigger > p.box)
        else:
            assert hulls_intersect(bigger, scaled.x[nodes[lim - 1]]), (k + 1, lim)


def _tiny_run(tmp_path, packing, mesh_cfg, cfg, name):
    side = mesh_packing(packing, tmp_path / f"{name}.msh", mesh_cfg, COMM)
    L = load_mesh(tmp_path / f"{name}.msh", COMM)
    summary = run_compression(L.mesh, L.cell_tags, L.facet_tags, L.box, cfg, tmp_path / name, progress=False,
                              shell_offset=L.shell_offset, true_volumes=L.true_volumes)
    return side, summary, read_rows(tmp_path / name / "history.csv")


@pytest.mark.parametrize("true_volume", [True, False])
def test_first_row_is_the_nominal_fraction_and_final_fraction_is_reached_in_true_volume(tmp_path, true_volume):
    R = 0.05
    p = lattice_packing(1, axes=(R, R, R), seed=1)  # sphere 0.0025 from every wall
    L2, Lz = p.box[0] * p.box[1], p.box[2]
    nominal = ellipsoid_volume(p.axes)[0] / (L2 * Lz)
    target = nominal * 1.12  # compresses the sphere by 3 % (inscribed mesh) to 6 % (true volume) of its diameter
    cfg = CompressConfig(final_volume_fraction=target, steps=4, max_step=1 / 4)
    side, summary, rows = _tiny_run(tmp_path, p, MeshConfig(true_volume=true_volume), cfg, "s")
    v = side["particle_volumes"]
    assert (abs(v["error"]["max"]) < 1e-12) == true_volume  # inscribed (-8.5 %) without scaling
    assert rows[0]["volume_fraction"] == pytest.approx(nominal, rel=1e-12)
    assert summary["volume_fraction_measure"].startswith("true particle volume")
    assert summary["initial_particle_volume"] == pytest.approx(ellipsoid_volume(p.axes)[0], rel=1e-14)
    # the plate stops where the true volume fills the target fraction of the container ...
    assert rows[-1]["plate_height"] == pytest.approx(ellipsoid_volume(p.axes)[0] / (L2 * target), rel=1e-12)
    # ... and the current true volume (eq. T1: V_true times the mesh's own volume change) is below it by
    # the particle's volume loss (nu = 0.3, 3-6 % compression: < 2 %); the mesh volume would be 6-8 % off
    assert rows[-1]["volume_fraction"] == pytest.approx(target, rel=2e-2)
    assert rows[-1]["volume_fraction"] < target
    assert rows[-1]["plate_force"] > 0


def test_current_true_volume_is_exact_for_the_mesh_own_deformation(tmp_path):
    """Eq. T1 with a prescribed displacement: particle b dilated by (1 + e_b) about its centre
    (det F = (1 + e_b)^3) gives V = sum_b V_true,b (1 + e_b)^3, whatever the mesh's own volume."""
    from fem_app.compress.problem import CompressionProblem
    from fem_app.compress.volume import TrueVolume

    p = lattice_packing(2, seed=5)
    mesh_packing(p, tmp_path / "two.msh", MeshConfig(true_volume=False), COMM)  # inscribed: V_mesh != V_true
    L = load_mesh(tmp_path / "two.msh", COMM)
    prob = CompressionProblem(L.mesh, L.cell_tags, L.facet_tags, L.box,
                              resolve_auto(CompressConfig(plate_travel=0.0), bed=False),
                              particle_volume=sum(L.true_volumes.values()))
    vol = TrueVolume(prob, L.true_volumes)
    true = ellipsoid_volume(p.axes)
    assert vol.current() == pytest.approx(true.sum(), rel=1e-12)
    e = np.array([0.03, -0.02])
    x = prob.V.tabulate_dof_coordinates()
    pid = prob.node_particle[: len(x)]
    u = (e[pid - 1][:, None]) * (x - p.centres[pid - 1])
    prob.u.x.array[:] = u.ravel()
    assert vol.current() == pytest.approx(np.sum(true * (1 + e) ** 3), rel=1e-12)
    assert vol.fraction(np.prod(p.box[:2]), p.box[2]) == pytest.approx(np.sum(true * (1 + e) ** 3) / np.prod(p.box),
                                                                        rel=1e-12)


def test_core_shell_particles_count_core_and_shell(tmp_path):
    R = 0.05
    p = lattice_packing(2, axes=(R, 0.9 * R, 0.8 * R), shell=0.3 * 0.8 * R, seed=2)
    cfg = CompressConfig(plate_travel=1e-4, steps=1)
    side, summary, rows = _tiny_run(tmp_path, p, MeshConfig(), cfg, "cs")
    v = side["particle_volumes"]
    outer = ellipsoid_volume(p.outer_axes)
    assert np.allclose(v["true"], outer, rtol=1e-14) and np.all(outer > ellipsoid_volume(p.axes) * 1.5)
    assert v["limited"] == 0 and np.allclose(v["mesh"], outer, rtol=1e-12)
    assert rows[0]["volume_fraction"] == pytest.approx(outer.sum() / np.prod(p.box), rel=1e-12)


def _column(n=3, R=0.1, seed=2) -> Packing:
    """n equal spheres stacked on the bottom, each tangent to the next, the top one tangent to the
    lid, in a square tube 2.1 R wide: jammed between bottom and lid by construction (contacts known
    exactly; the side walls are not contacts)."""
    w = 2.1 * R
    return Packing(centres=[[w / 2, w / 2, R * (2 * k + 1)] for k in range(n)], axes=np.full((n, 3), R),
                   quaternions=random_quaternions(n, np.random.default_rng(seed)), box=[w, w, 2 * n * R])


@pytest.mark.parametrize("mesh_cfg,feels_bottom", [
    (MeshConfig(grading="contacts", true_volume=True), True),
    (MeshConfig(true_volume=False), False),
], ids=["graded-true-volume", "inscribed"])
@pytest.mark.parametrize("seed", [2])
def test_jammed_column_transmits_load_from_the_first_step(tmp_path, mesh_cfg, feels_bottom, seed):
    """The FEM's onset of load transmission agrees with the packing's jamming when the meshes keep
    its contacts. Graded meshes (refined to 0.1 c at the contacts) scaled within the clearance feel
    the bottom at the first plate step of 0.01 R (measured onset 0.008 R for this 3-sphere column,
    a strain of 1.3e-3); the inscribed ungraded polyhedra leave gaps at the contacts, and the same
    bed carries no load to the bottom within 0.02 R (the FEM bed is un-jammed)."""
    R = 0.1
    p = _column(R=R, seed=seed)
    cfg = CompressConfig(plate_travel=2e-2 * R, steps=2, max_step=0.5, friction=0.0)
    side, summary, rows = _tiny_run(tmp_path, p, mesh_cfg, cfg, "col")
    if feels_bottom:
        first = rows[1]
        assert first["plate_force"] > 0 and first["bottom_force"] > 0.5 * first["plate_force"]
    else:
        assert all(r["bottom_force"] == 0.0 for r in rows)
    assert rows[0]["volume_fraction"] == pytest.approx(3 * ellipsoid_volume(p.axes[:1])[0] / np.prod(p.box),
                                                       rel=1e-12)


@pytest.fixture(scope="module")
def shared_dir(tmp_path_factory):
    comm = MPI.COMM_WORLD
    path = str(tmp_path_factory.mktemp("tvmpi")) if comm.rank == 0 else None
    from pathlib import Path

    return Path(comm.bcast(path, root=0))


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("partition", ["graph", "particles"])
def test_true_volume_under_mpi_equals_serial(shared_dir, partition):
    """Eq. T2 summed over ranks (owned cells once): the same current true volume as serially,
    for a prescribed per-particle dilation, with particles split over ranks or whole per rank."""
    from fem_app.compress.problem import CompressionProblem
    from fem_app.compress.volume import TrueVolume

    comm = MPI.COMM_WORLD
    p = lattice_packing(8, seed=6)
    out = shared_dir / f"tv{partition}.msh"
    mesh_packing(p, out, MeshConfig(true_volume=False), comm)
    L = load_mesh(out, comm, partition=partition)
    prob = CompressionProblem(L.mesh, L.cell_tags, L.facet_tags, L.box,
                              resolve_auto(CompressConfig(plate_travel=0.0), bed=False),
                              particle_volume=sum(L.true_volumes.values()))
    vol = TrueVolume(prob, L.true_volumes)
    true = ellipsoid_volume(p.axes)
    assert vol.current() == pytest.approx(true.sum(), rel=1e-12)
    e = np.linspace(-0.02, 0.03, p.count)
    x = prob.V.tabulate_dof_coordinates()
    pid = prob.node_particle[: len(x)]
    prob.u.x.array[:] = ((e[pid - 1])[:, None] * (x - p.centres[pid - 1])).ravel()
    assert vol.current() == pytest.approx(np.sum(true * (1 + e) ** 3), rel=1e-12)
