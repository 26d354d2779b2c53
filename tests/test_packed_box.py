"""A small packed box compressed past jamming with particle-particle contact in the real solver.

Three spheres (radius R) in a narrow box: two on the bottom, one resting in the gap above
them, every particle a little off the walls and its neighbours. The plate first pushes the
top sphere alone (only the floating-body drag resists), it slides down between
the two bottom spheres, then the chain plate -> top -> bottom spheres -> bottom forms and
the force rises by orders of magnitude (over the force of pushing the top sphere
alone). Side walls are frictionless, particles and
plates have f = 0.1. Checked: the run completes, the force rise, the contact chain (2
pairs, coordination 4/3), penetration a small fraction of the element size, and the
equilibrium of the bodies: plate force = bottom force + stabilisation force (exactly, to
solver tolerance), so plate = bottom once the drag has died out.
The MPI version compares ``mpirun -n 2`` with a serial run of the same mesh.
"""

import dataclasses

import numpy as np
import pytest
from mpi4py import MPI

from support import simple_meshes
from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.formats.history import HISTORY_COLUMNS, read_rows
from fem_app.compress.runner import run_compression

R, H = 0.25, 0.125
CENTRES = [(0.26, 0.26, 0.26), (0.78, 0.26, 0.26), (0.52, 0.26, 0.73)]
BOX = (1.04, 0.52, 1.0)
# the drag anchored at u_prev (one stabilisation pass): these tests check the contact machinery;
# on this wedge the bottom spheres slide apart against friction, a mechanism on which the
# proximal passes run to their cap at several times the Newton iterations (docs/stabilisation.md)
# The other step and pass settings are the single-body values of AUTO_VALUES, not the bed defaults:
# the force-balance tolerances and step-by-step comparisons below need each contact pass solved to
# the SNES tolerance (contact_pass_rtol 1e-4, no cap; the bed values stop at 1e-2 of a step's
# first residual), and 20 nominal steps up to 0.2 of the travel keep the module fast.
CFG = resolve_auto(CompressConfig(plate_travel=0.15, friction=0.1, side_wall_friction=0.0, steps=20,
                                  linear_solver="mumps", regularisation=1e-3, stabilisation_passes=1), bed=False)


# Two tests below compare runs that differ in how a step is solved, not in what is solved
# (wall terms on near facets only, one Newton iteration per contact pass), step by step. The
# line search decides the step sequence (through the iteration counts and the cuts), and on
# this frictional wedge the path depends on the steps, so both runs of such a comparison set
# the line search explicitly rather than through the default.
CFG_L2 = dataclasses.replace(CFG, line_search="l2")


def run(comm, outdir, cfg=CFG):
    msh, ct, ft = simple_meshes.spheres(comm, CENTRES, R, H)
    return run_compression(msh, ct, ft, BOX, cfg, outdir, progress=False)


def _history(outdir, cfg=CFG):
    summary = run(MPI.COMM_SELF, outdir, cfg)
    assert summary["status"] == "completed"
    assert summary["particle_contact"]
    return {k: np.array([r[k] for r in read_rows(outdir / "history.csv")]) for k in HISTORY_COLUMNS}


@pytest.fixture(scope="module")
def history(tmp_path_factory):
    return _history(tmp_path_factory.mktemp("packed_box"))


@pytest.fixture(scope="module")
def history_l2(request, tmp_path_factory):
    """The packed box with line search l2 (CFG_L2): the module's run when that is CFG's line search."""
    if CFG.line_search == "l2":
        return request.getfixturevalue("history")
    return _history(tmp_path_factory.mktemp("packed_box_l2"), CFG_L2)


def test_force_rises_by_orders_of_magnitude_after_the_chain_forms(history):
    plate, bottom = history["plate_force"], history["bottom_force"]
    first = np.flatnonzero(bottom > 0)[0]  # the chain plate -> particles -> bottom exists
    assert first > 1
    assert np.all(bottom[:first] == 0)
    alone = (plate > 0) & (history["contact_pairs"] == 0)  # the plate pushes the top sphere alone
    assert alone.sum() >= 2
    assert plate[-1] > 100 * plate[alone].max()
    assert plate[-1] > 10 * plate[: first + 1].max()
    assert history["contact_pairs"][-1] == 2  # top sphere on both bottom spheres
    assert history["coordination_number"][-1] == pytest.approx(4 / 3)
    # every plane contact plus the two pairs: plate-top, bottom x2, and the pairs
    assert history["active_contacts"][-1] >= 3 + 2


def test_jamming_criterion_finds_the_chain_not_the_drag(history):
    """The load-transmission criterion puts the onset where the bottom first feels force; the plate-pressure
    fit is fooled by the drag on the top sphere, which the plate pushes alone before the chain forms."""
    from fem_app.study.jamming import transmission_jamming

    vf, area, E = history["volume_fraction"], BOX[0] * BOX[1], CFG.youngs_modulus
    first = np.flatnonzero(history["bottom_force"] > 0)[0]
    res = transmission_jamming(vf, history["plate_force"] / area / E, history["bottom_force"] / area / E)
    assert vf[first - 1] - 3 * res.uncertainty <= res.fraction <= vf[first]     # 0.3718 +- 0.0018 measured
    assert res.plate_onset < vf[first - 1] - 0.02                              # 0.344 measured
    # the final contact network: top sphere on both bottom spheres and the walls, no rattler
    assert history["mechanical_coordination_number"][-1] == pytest.approx(4.0)
    assert history["rattler_fraction"][-1] == 0.0


def test_penetration_stays_a_small_fraction_of_the_element_size(history):
    assert history["max_penetration"].max() < 0.1 * H
    assert history["max_penetration"][-1] > 0  # the contact is active (penalty-like Nitsche)


def test_plate_and_bottom_forces_balance(history):
    plate, bottom, reg = history["plate_force"], history["bottom_force"], history["stabilisation_force_z"]
    # the bodies' equilibrium: the plate force goes to the bottom or into the drag
    assert np.abs(plate - bottom + reg).max() < 1e-6 * plate.max()
    assert abs(plate[-1] - bottom[-1]) < 2e-3 * plate[-1]
    assert np.all(history["side_wall_force"] >= 0)


@pytest.mark.mpi(min_size=2)
def test_parallel_packed_box_equals_serial(tmp_path):
    world = MPI.COMM_WORLD
    base = world.bcast(str(tmp_path), root=0)
    run(world, f"{base}/np")
    if world.rank == 0:
        run(MPI.COMM_SELF, f"{base}/serial")
    world.barrier()
    par = read_rows(f"{base}/np/history.csv")
    ser = read_rows(f"{base}/serial/history.csv")
    assert len(par) == len(ser)
    for a, b in zip(ser, par):
        for k in ("plate_force", "bottom_force", "volume_fraction", "max_penetration", "coordination_number",
                  "von_mises_max", "von_mises_p99", "von_mises_mean", "mechanical_coordination_number"):
            assert b[k] == pytest.approx(a[k], rel=1e-5, abs=1e-9 * max(1.0, abs(ser[-1]["plate_force"]))), k
        assert b["contact_pairs"] == a["contact_pairs"]


def test_paused_run_resumes_to_the_same_history(history, tmp_path):
    """A run paused after 8 steps and resumed (fresh contact search) reproduces the uninterrupted history."""
    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    paused = run_compression(msh, ct, ft, BOX, CFG, tmp_path, progress=False, max_steps=8)
    assert paused["status"] == "paused"
    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    done = run_compression(msh, ct, ft, BOX, CFG, tmp_path, progress=False, resume=True)
    assert done["status"] == "completed"
    rows = read_rows(tmp_path / "history.csv")
    assert len(rows) == len(history["step"])
    for k in ("plate_force", "bottom_force", "max_penetration", "contact_pairs"):
        assert np.array([r[k] for r in rows]) == pytest.approx(history[k], rel=1e-6, abs=1e-9), k


def test_wall_terms_on_near_facets_only_change_nothing(history_l2, tmp_path, monkeypatch):
    """The plane contact terms are integrated only on facets near a plane
    (CompressionProblem.update_wall_facets). These spheres are two edges across, so at the
    default reach every facet is near (the module fixture); with a reach of 0.1 edges the
    set is a fraction of the surface, rebuilt as the spheres move, and the history is the
    same: exactly until a facet comes near a wall during a solve; that step is then solved
    again (a new round of search/solve passes, whose stopping test contact_pass_rtol leaves
    differences of order 1e-5). Both runs with line search l2 (CFG_L2)."""
    from fem_app.compress import problem as problem_module

    history = history_l2
    monkeypatch.setattr(problem_module, "WALL_REACH", 0.1)
    run(MPI.COMM_SELF, tmp_path, CFG_L2)
    every = {k: np.array([r[k] for r in read_rows(tmp_path / "history.csv")]) for k in HISTORY_COLUMNS}
    assert len(every["step"]) == len(history["step"])
    for k in ("load", "contact_pairs"):
        assert np.array_equal(every[k], history[k]), k
    for k in ("plate_force", "bottom_force", "side_wall_force", "max_von_mises", "volume_fraction", "max_penetration"):
        assert every[k] == pytest.approx(history[k], rel=1e-4, abs=1e-12), k
    assert every["plate_force"][:10] == pytest.approx(history["plate_force"][:10], rel=1e-9, abs=1e-12)


def test_kept_factorisation_changes_nothing(history, tmp_path):
    """factor_reuse (GMRES to 1e-10 on an earlier Jacobian's LU) gives the history of exact
    Newton with far fewer factorisations than Newton iterations."""
    import dataclasses

    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    cfg = dataclasses.replace(CFG, factor_reuse=True)
    summary = run_compression(msh, ct, ft, BOX, cfg, tmp_path, progress=False)
    assert summary["status"] == "completed"
    kept = {k: np.array([r[k] for r in read_rows(tmp_path / "history.csv")]) for k in HISTORY_COLUMNS}
    assert np.array_equal(kept["load"], history["load"])
    for k in ("plate_force", "bottom_force", "max_penetration", "contact_pairs"):
        assert kept[k] == pytest.approx(history[k], rel=1e-6, abs=1e-9), k
    assert summary["lu_factorisations"] < 0.5 * kept["newton_iterations"].sum()


def test_particle_preconditioner_changes_nothing(history, tmp_path):
    """linear_solver = "particles" (GMRES to 1e-10 with the two-level per-particle
    preconditioner, particle_pc.py) gives the history of the direct LU."""
    import dataclasses

    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    summary = run_compression(msh, ct, ft, BOX, dataclasses.replace(CFG, linear_solver="particles"), tmp_path,
                              progress=False)
    assert summary["status"] == "completed"
    iterative = {k: np.array([r[k] for r in read_rows(tmp_path / "history.csv")]) for k in HISTORY_COLUMNS}
    assert np.array_equal(iterative["load"], history["load"])
    for k in ("plate_force", "bottom_force", "max_penetration", "contact_pairs"):
        assert iterative[k] == pytest.approx(history[k], rel=1e-6, abs=1e-9), k


def test_auto_solver_is_the_particle_preconditioner_for_beds(tmp_path):
    import dataclasses

    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    summary = run_compression(msh, ct, ft, BOX, dataclasses.replace(CFG, linear_solver="auto"), tmp_path,
                              progress=False, max_steps=2)
    assert summary["config"]["linear_solver"] == "particles" and summary["status"] == "paused"


@pytest.mark.mpi(min_size=2)
def test_parallel_particle_preconditioner_equals_serial(tmp_path):
    """The per-particle preconditioner under MPI (particles split between ranks, coarse
    problem by MUMPS) gives the serial history."""
    import dataclasses

    world = MPI.COMM_WORLD
    base = world.bcast(str(tmp_path), root=0)
    cfg = dataclasses.replace(CFG, linear_solver="particles")
    for comm, name in ((world, "np"), (MPI.COMM_SELF, "serial")):
        if comm is world or world.rank == 0:
            msh, ct, ft = simple_meshes.spheres(comm, CENTRES, R, H)
            run_compression(msh, ct, ft, BOX, cfg, f"{base}/{name}", progress=False)
    world.barrier()
    par = read_rows(f"{base}/np/history.csv")
    ser = read_rows(f"{base}/serial/history.csv")
    assert len(par) == len(ser)
    for a, b in zip(ser, par):
        for k in ("plate_force", "bottom_force", "volume_fraction", "max_penetration"):
            assert b[k] == pytest.approx(a[k], rel=1e-5, abs=1e-9 * max(1.0, abs(ser[-1]["plate_force"]))), k


def test_one_iteration_per_contact_pass_changes_nothing(history_l2, tmp_path):
    """contact_pass_iterations = 1 (one Newton iteration per pass after the first, then a new
    search) reaches the same states, to the contact-pass tolerance, in fewer iterations.
    Both runs with line search l2 (CFG_L2)."""
    history = history_l2
    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    cfg = dataclasses.replace(CFG_L2, contact_pass_iterations=1, contact_max_passes=16)
    summary = run_compression(msh, ct, ft, BOX, cfg, tmp_path, progress=False)
    assert summary["status"] == "completed"
    capped = {k: np.array([r[k] for r in read_rows(tmp_path / "history.csv")]) for k in HISTORY_COLUMNS}
    # the step sizes adapt to the iteration counts, so the load sequences part after a while
    # (and the path of a sliding particle depends on the steps): the same states while the
    # sequences agree, the same end state
    n = min(len(capped["load"]), len(history["load"]))
    same = int(np.argmax(capped["load"][:n] != history["load"][:n]))
    assert same >= 10
    scale = history["plate_force"].max()
    for k in ("plate_force", "bottom_force", "contact_pairs"):
        assert capped[k][:same] == pytest.approx(history[k][:same], rel=1e-3, abs=1e-4 * scale), k
        assert capped[k][-1] == pytest.approx(history[k][-1], rel=1e-2), k
    assert capped["newton_iterations"].sum() < history["newton_iterations"].sum()


def test_near_wall_facet_set_is_small_and_follows_the_plate(monkeypatch):
    from fem_app.compress import problem as problem_module

    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, CENTRES, R, H)
    monkeypatch.setattr(problem_module, "WALL_REACH", 0.1)  # these spheres are only 2 edges across
    p = problem_module.CompressionProblem(msh, ct, ft, BOX, CFG)
    near0 = int(p._wall_mask.sum())
    assert 0 < near0 < len(p._wall_mask)  # the top sphere's upper half is far from every plane
    rebuilds = p.wall_facet_rebuilds
    p.set_load(0.0, 1.0)  # plate down by 0.15, into the top sphere
    assert p.update_wall_facets()
    assert p.wall_facet_rebuilds == rebuilds + 1 and int(p._wall_mask.sum()) > near0
    assert not p.update_wall_facets()  # nothing moved: the set stays
