"""Stabilisation whose effect vanishes where the bed carries load (docs/stabilisation.md).

A column of three blocks in a narrow box, each floating (gaps to the bottom, to each other
and to the plate), particles and plates with f = 0.1, frictionless side walls. The plate
first pushes the top block alone (only the stabilisation drag resists), then the top two,
then the chain plate -> blocks -> bottom forms and the column is compressed elastically.
With the proximal-point passes (eq. S3) the drag is re-centred on the last iterate:

* past jamming quartering alpha changes the plate pressure vs volume fraction by < 1 %;
* plate force = bottom force + stabilisation force (eq. S4) to solver tolerance, and the
  plate and bottom forces agree to 1 % past jamming;
* the cumulative stabilisation work (eq. S5) is <= 1 % of the strain energy at the end
  (``summary.json`` ``stabilisation_to_strain_energy``);
* before the chain reaches the bottom the plate force (carried by the drag alone) is a
  small fraction of the final force, where the drag anchored at u_prev (one pass) carries
  several percent of it (measured: 0.2 of 4.15 at the onset);
* ``mpirun -n 2`` gives the serial history.
"""

import numpy as np
import pytest
from mpi4py import MPI

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.formats.history import HISTORY_COLUMNS, read_rows
from fem_app.compress.runner import run_compression

CORNERS = [(0.01, 0.01, 0.01), (0.01, 0.01, 0.23), (0.01, 0.01, 0.45)]
SIZES = [(0.28, 0.28, 0.2)] * 3
BOX = (0.30, 0.30, 0.67)
H = 0.1
ALPHA = 1e-2


def config(alpha, passes=8):
    # step and pass settings: the single-body values of AUTO_VALUES (those of the measurements in
    # docs/stabilisation.md: each contact pass solved to the SNES tolerance, steps up to 0.2 of the
    # travel), not the bed defaults, which stop the passes at 1e-2 of a step's first residual
    return resolve_auto(CompressConfig(plate_travel=0.10, friction=0.1, side_wall_friction=0.0, steps=8,
                                       linear_solver="mumps", regularisation=alpha, stabilisation_passes=passes),
                        bed=False)


def run(comm, outdir, alpha=ALPHA, passes=8):
    msh, ct, ft = simple_meshes.blocks(comm, CORNERS, SIZES, H)
    summary = run_compression(msh, ct, ft, BOX, config(alpha, passes), outdir, progress=False)
    assert summary["status"] == "completed" and summary["particle_contact"]
    return summary, {k: np.array([r[k] for r in read_rows(f"{outdir}/history.csv")]) for k in HISTORY_COLUMNS}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("stabilisation")
    return {alpha: run(MPI.COMM_SELF, base / f"a{alpha:g}", alpha) for alpha in (ALPHA, ALPHA / 4)}


def past_jamming(h):
    """Rows after the chain carries the load: bottom force above half the plate force."""
    return (h["bottom_force"] > 0.5 * h["plate_force"]) & (h["plate_force"] > 0)


def test_quartering_alpha_changes_the_pressure_curve_below_1_percent_past_jamming(runs):
    (_, a), (_, b) = runs[ALPHA], runs[ALPHA / 4]
    area = BOX[0] * BOX[1]
    keep = past_jamming(a)
    vf, p = a["volume_fraction"][keep], a["plate_force"][keep] / area
    late = past_jamming(b)
    p_quarter = np.interp(vf, b["volume_fraction"][late], b["plate_force"][late] / area)
    inside = (vf >= b["volume_fraction"][late].min()) & (vf <= b["volume_fraction"][late].max())
    assert inside.sum() >= 3
    assert np.max(np.abs(p_quarter[inside] - p[inside]) / p[inside]) < 0.01
    assert p[-1] > 10 * p[0]  # the curve is the compression of the column, not the drag level


def test_force_balance_closes_and_plate_equals_bottom_past_jamming(runs):
    for _, h in runs.values():
        plate, bottom, fs = h["plate_force"], h["bottom_force"], h["stabilisation_force_z"]
        # bodies' equilibrium with frictionless side walls: plate = bottom + stabilisation force
        assert np.abs(plate - bottom + fs).max() < 1e-5 * plate.max()
        late = past_jamming(h)
        assert late.sum() >= 3
        assert np.all(np.abs(plate[late] - bottom[late]) <= 0.01 * plate[late])


def test_stabilisation_work_is_below_1_percent_of_the_strain_energy(runs):
    for summary, h in runs.values():
        work, energy = h["stabilisation_work"], h["strain_energy"]
        assert np.all(np.diff(work) >= 0) and work[-1] > 0  # cumulative, and the drag did act
        assert energy[-1] > 0
        assert summary["stabilisation_to_strain_energy"] == pytest.approx(work[-1] / energy[-1])
        assert summary["stabilisation_to_strain_energy"] <= 0.01
        assert h["stabilisation_passes"].max() > 1  # the drag was re-centred


def test_drag_of_the_floating_blocks_vanishes(runs):
    _, h = runs[ALPHA]
    floating = (h["bottom_force"] == 0) & (h["load"] > 0)
    assert floating.sum() >= 3
    assert np.all(h["plate_force"][floating] < 1e-3 * h["plate_force"][-1])


def test_one_pass_is_the_drag_anchored_at_the_last_step(tmp_path):
    """stabilisation_passes = 1: the drag c (u - u_prev) carries a visible part of the plate
    force (what the passes remove), and the balance still closes."""
    _, h = run(MPI.COMM_SELF, tmp_path, ALPHA, passes=1)
    plate, bottom, fs = h["plate_force"], h["bottom_force"], h["stabilisation_force_z"]
    assert np.all(h["stabilisation_passes"] == 1)
    # closes to the loose first contact pass (0.1 contact_pass_rtol R0, R0 of the plate increment)
    assert np.abs(plate - bottom + fs).max() < 1e-4 * plate.max()
    floating = (bottom == 0) & (plate > 0)
    assert plate[floating].max() > 1e-2 * plate[-1]


@pytest.mark.mpi(min_size=2)
def test_parallel_stabilised_run_equals_serial(tmp_path):
    world = MPI.COMM_WORLD
    base = world.bcast(str(tmp_path), root=0)
    run(world, f"{base}/np")
    if world.rank == 0:
        run(MPI.COMM_SELF, f"{base}/serial")
    world.barrier()
    par = read_rows(f"{base}/np/history.csv")
    ser = read_rows(f"{base}/serial/history.csv")
    assert len(par) == len(ser)
    scale = abs(ser[-1]["plate_force"])
    for a, b in zip(ser, par):
        for k in ("plate_force", "bottom_force", "stabilisation_force_z", "volume_fraction"):
            assert b[k] == pytest.approx(a[k], rel=1e-5, abs=1e-7 * scale), k
        assert b["stabilisation_passes"] == a["stabilisation_passes"]
