"""A loosely packed bed compresses past jamming with the default settings only.

Six Table-2 ellipsoids (Yi, Wang & Sastry 2006) packed at volume fraction 0.45 in a 1 : 1 : 2
box, meshed coarsely (element size 0.8) and compressed with friction 0.1 to a final volume
fraction past the bed's jamming, every other [compress] key left at its default (the "auto"
keys resolve to the bed values, docs/compress.md "Defaults"). With the single-body values
(alpha 1e-4, l2, steps up to 0.2 of the travel, passes to 1e-4) this bed stopped at min_step at
load 0.32, before jamming, after 303 steps (bench/README.md, "Defaults that work", 2026-12-16);
with the defaults it takes 79 steps, about 40 s on the loaded 2-core machine.

Checked: the run completes; the resolved bed values are recorded in summary.json; the bed is
past jamming at the end (the bottom carries at least half the plate force, the criterion of
the jamming analysis); the z force balance of the rigid planes and the stabilisation drag,
plate = bottom - stabilisation_force_z (eq. S6 of docs/stabilisation.md; side walls
frictionless), closes to the solver tolerance at every step past jamming; the final volume
fraction is the one asked for.
"""

import numpy as np
import pytest
from mpi4py import MPI

from fem_app.compress.config import AUTO_VALUES, CompressConfig
from fem_app.compress.runner import run_compression
from fem_app.formats.history import read_rows
from fem_app.formats.summary import read_summary
from fem_app.geometry.ellipsoid import TABLE2_AXES
from fem_app.mesh.config import MeshConfig
from fem_app.mesh.io import load_mesh
from fem_app.mesh.pipeline import mesh_packing
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing

COMM = MPI.COMM_SELF
COUNT, VF0, SEED = 6, 0.45, 1
FINAL_VF = 0.60
BALANCE_RTOL = 2e-4  # of the final plate force, at every step past jamming


def box_for(count: int, vf: float) -> tuple[float, float, float]:
    """Box L x L x 2L holding ``count`` Table-2 ellipsoids at volume fraction ``vf``."""
    volume = 4.0 / 3.0 * np.pi * float(np.prod(TABLE2_AXES))
    L = (count * volume / vf / 2.0) ** (1.0 / 3.0)
    return (L, L, 2.0 * L)


@pytest.fixture(scope="module")
def bed_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("defaults_bed")
    packing, _ = generate_packing(PackConfig(count=COUNT, box=box_for(COUNT, VF0), seed=SEED, export_vtu=False))
    mesh_packing(packing, d / "bed.msh", MeshConfig(element_size=0.8), COMM)
    m = load_mesh(d / "bed.msh", COMM)
    # defaults only: the plate motion, the friction and frictionless side walls (for eq. S6)
    cfg = CompressConfig(final_volume_fraction=FINAL_VF, friction=0.1, side_wall_friction=0.0)
    summary = run_compression(m.mesh, m.cell_tags, m.facet_tags, m.box, cfg, d / "out", progress=False,
                              shell_offset=m.shell_offset, true_volumes=m.true_volumes)
    rows = read_rows(d / "out" / "history.csv")
    return summary, {k: np.array([r[k] for r in rows]) for k in rows[0]}, d / "out"


def test_bed_completes_with_the_bed_values_recorded(bed_run):
    summary, _, out = bed_run
    assert summary["status"] == "completed" and summary["particle_contact"]
    recorded = read_summary(out)["config"]
    for key, (_, bed) in AUTO_VALUES.items():
        assert recorded[key] == bed, key


def test_bed_ends_past_jamming_at_the_requested_fraction(bed_run):
    summary, h, _ = bed_run
    plate, bottom = h["plate_force"], h["bottom_force"]
    assert plate[-1] > 0 and bottom[-1] >= 0.5 * plate[-1]
    # final_volume_fraction: initial true particle volume / (Lx Ly H_final) (the history's
    # volume_fraction holds the current, compressed, volume instead)
    Lx, Ly, _ = summary["box"]
    assert summary["initial_particle_volume"] / (Lx * Ly * h["plate_height"][-1]) == pytest.approx(FINAL_VF, rel=1e-6)
    # the load went through the bed before the end: jamming is not the last step only
    past = np.flatnonzero(bottom >= 0.5 * plate)
    past = past[plate[past] > 0]
    assert len(past) >= 3


def test_force_balance_closes_past_jamming(bed_run):
    """plate = bottom - f_s,z (eq. S6) at every step past jamming, to the pass tolerance of the
    bed values (passes stop near 1e-3 of a step's first residual, a fraction of the step's load
    increment): 2e-4 of the final plate force at every such step, 1e-6 of it at the end."""
    _, h, _ = bed_run
    plate, bottom, drag = h["plate_force"], h["bottom_force"], h["stabilisation_force_z"]
    past = (plate > 0) & (bottom >= 0.5 * plate)
    gap = np.abs(plate - (bottom - drag))
    assert gap[past].max() <= BALANCE_RTOL * plate[-1], gap[past].max() / plate[-1]
    assert gap[-1] <= 1e-6 * plate[-1]
