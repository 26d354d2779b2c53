"""The load-transmission jamming criterion on synthetic histories with a stabilisation-drag baseline.

The drag model follows the 500-particle benchmark bed (bench_run.py, mpirun -n 2, 79 steps from
mesh volume fraction 0.516 to 0.687, i.e. steps of ~0.002): before jamming nothing reaches the
bottom while the plate pressure, the drag on the particles the plate pushes, grows steadily to
about 3.7e-3 E; past jamming the bottom pressure rises as (phi - phi_J)^(3/2) to 1.3e-2 E at 0.687
and the plate carries the bottom force plus a drag that levels off at ~2.7e-3 E (final plate
9.45 vs bottom 7.86). SYNTHETIC data: nothing here comes from a simulation.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_app.study.history import read_run
from fem_app.study.jamming import JammingCriterion, JammingNotFound, jamming_fraction, run_jamming, transmission_jamming
from test_study_synthetic import write_run

DRAG_AT_JAMMING = 3.7e-3      # plate pressure / E when the first force reaches the bottom (500-particle bed)
BOTTOM_FINAL = 1.32e-2        # bottom pressure / E at the end, 7.86 / 9.45 of the plate's
VF_END = 0.687


def drag_history(phi_j: float, vf0: float = 0.45, step: float = 0.002, seed: int = 0, growth: float = 0.03,
                 noise: float = 0.01, bottom_spikes: int = 3, beta: float = 1.5, bottom_noise: float = 1e-9):
    """(vf, plate, bottom) normalised pressures: a growing drag baseline, then transmission from phi_j.

    drag(phi) = D_J exp((phi - phi_J) / growth) before phi_J (a steady growth over two decades),
    D_J (1 - 0.3 tanh((phi - phi_J) / 0.03)) after; bottom = A (phi - phi_J)_+^beta with
    A such that the bottom reaches BOTTOM_FINAL at VF_END; relative noise ``noise`` on the drag,
    ``bottom_noise`` E absolute noise on the bottom, and ``bottom_spikes`` isolated transient bottom forces
    before jamming (a chain that forms and breaks).
    """
    rng = np.random.default_rng(seed)
    vf = np.arange(vf0, VF_END + 1e-12, step)
    d = np.clip(vf - phi_j, 0.0, None)
    drag = np.where(vf < phi_j, DRAG_AT_JAMMING * np.exp((vf - phi_j) / growth),
                    DRAG_AT_JAMMING * (1.0 - 0.3 * np.tanh(d / 0.03)))
    drag *= 1.0 + noise * rng.normal(size=len(vf))
    A = BOTTOM_FINAL / (VF_END - phi_j) ** beta
    bottom = A * d ** beta + bottom_noise * rng.normal(size=len(vf))
    early = np.flatnonzero(vf < phi_j - 0.03)
    for i in rng.choice(early, size=min(bottom_spikes, len(early)), replace=False):
        bottom[i] += 0.3 * drag[i]
    return vf, drag + bottom, bottom


@pytest.mark.parametrize("phi_j", [0.57, 0.59, 0.595])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_true_jamming_under_a_growing_drag(phi_j, seed):
    vf, plate, bottom = drag_history(phi_j, seed=seed)
    res = transmission_jamming(vf, plate, bottom)
    assert abs(res.fraction - phi_j) <= 0.005, res.describe()
    assert res.uncertainty < 0.01
    assert res.measure == "bottom"
    # the bottom carries over half of the plate force only past the onset, and then to the end
    assert phi_j < res.transmission_fraction < VF_END
    assert res.start_fraction == pytest.approx(0.45) and res.step == pytest.approx(0.002)


@pytest.mark.parametrize("kw", [dict(beta=2.0), dict(beta=1.2), dict(bottom_noise=2e-6), dict(step=0.004),
                                dict(growth=0.06, noise=0.05)])
@pytest.mark.parametrize("phi_j", [0.57, 0.59])
def test_robust_to_exponent_noise_steps_and_drag_shape(phi_j, kw):
    vf, plate, bottom = drag_history(phi_j, seed=7, **kw)
    res = transmission_jamming(vf, plate, bottom)
    assert abs(res.fraction - phi_j) <= 0.005, res.describe()
    assert abs(res.fraction - phi_j) <= 3 * res.uncertainty + 1e-3


@pytest.mark.parametrize("phi_j", [0.57, 0.59])
def test_plate_pressure_fit_is_fooled_by_the_drag(phi_j):
    """The issue's failure: fitting the plate pressure takes the drag rise for jamming."""
    vf, plate, bottom = drag_history(phi_j, seed=0)
    plate_fit = jamming_fraction(vf, plate)
    assert plate_fit.fraction < phi_j - 0.02
    res = transmission_jamming(vf, plate, bottom)
    assert res.plate_onset == pytest.approx(plate_fit.fraction)
    assert "includes the stabilisation drag" in res.describe()


def test_drag_carrying_most_of_the_load_is_not_jamming():
    """A bottom force that stays below half of the plate force is not load transmission through the bed."""
    vf, plate, bottom = drag_history(0.59, seed=0)
    plate = plate + 3.0 * bottom                    # the plate force is now 4x the bottom force
    with pytest.raises(JammingNotFound, match="stabilisation, not the bed"):
        transmission_jamming(vf, plate, bottom)


def test_run_jamming_uses_the_bottom_force(tmp_path):
    vf, plate, bottom = drag_history(0.59, seed=4)
    E, box = 1e3, (1.0, 1.0, 2.0)
    h = 0.5 / vf
    cols = {
        "step": np.arange(len(vf)), "plate_displacement": 2.0 - h, "plate_height": h, "volume_fraction": vf,
        "plate_force": plate * E, "bottom_force": bottom * E, "max_von_mises": np.full(len(vf), 1.0),
        "newton_iterations": np.full(len(vf), 3), "active_contacts": np.full(len(vf), 10),
    }
    d = write_run(tmp_path, cols, box=box, E=E, friction=0.1)
    res = run_jamming(read_run(d))
    assert abs(res.fraction - 0.59) <= 0.005
    plate_only = run_jamming(read_run(d), JammingCriterion(measure="plate"))
    assert plate_only.measure == "plate" and plate_only.fraction < 0.57


def crossover_history(phi_j: float = 0.562, vf0: float = 0.55, vf1: float = 0.68, step: float = 0.0015):
    """A rise that steepens towards the onset, as on the 50-particle bed (bench/results/n50-evidence-*):
    bottom = A d^3 / (1 + (d / 0.01)^1.5), d = (phi - phi_J)_+, exactly zero before the onset (a bed whose
    bottom touches nothing), 3.5e-6 E at d = 0.003 and ~7e-3 E at 0.68; the plate adds a drag of 2e-5 E.
    No single power law fits the whole rise, so the fitted onset depends on which decades are fitted."""
    vf = np.arange(vf0, vf1 + 1e-12, step)
    d = np.clip(vf - phi_j, 0.0, None)
    bottom = 125.0 * d ** 3 / (1.0 + (d / 0.01) ** 1.5)
    drag = 2e-5 * np.exp(np.minimum(vf - phi_j, 0.0) / 0.005)
    return vf, drag + bottom, bottom


def test_onset_does_not_move_with_where_the_run_ends():
    """A window anchored to the run's peak fitted higher decades of a longer run (0.560 cut vs 0.567 whole
    on the 50-particle bed); anchored to an absolute floor and a pre-rise baseline, it must not move."""
    vf, plate, bottom = crossover_history()
    results = {}
    for cut in (0.62, 0.64, 0.66, 0.68):
        m = vf <= cut + 1e-12
        results[cut] = transmission_jamming(vf[m], plate[m], bottom[m])
    ref = results[0.68]
    assert abs(ref.fraction - 0.562) <= 0.003, ref.describe()
    for cut, res in results.items():
        assert not res.window_limited, (cut, res.describe())
        assert res.fraction == pytest.approx(ref.fraction, abs=1e-9), (cut, res.describe())
        assert res.baseline == 0.0 and res.noise == 0.0
    # a run that ends before its excess reaches twice the window's top is flagged, not silently moved
    m = vf <= 0.575
    short = transmission_jamming(vf[m], plate[m], bottom[m])
    assert short.window_limited and "compress further" in short.describe()


def test_fifty_particle_bed_onset_is_bracketed_and_extent_independent():
    """The committed 50-particle benchmark histories (serial, default / alpha/4 / half step): cut anywhere
    past 0.62 the onset is the same, and it lies between the last step with no bottom force and the first
    with one (within the reported uncertainty)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "bench" / "results" / "n50-evidence-2026-12-22"
    for name in ("default", "alpha4", "halfstep"):
        run = read_run(root / name)
        vf = run.history.volume_fraction
        plate, bottom = run.normalised_pressure(), run.normalised_bottom_pressure()
        fractions = []
        for cut in (0.62, 0.65, vf[-1]):
            m = vf <= cut + 1e-12
            res = transmission_jamming(vf[m], plate[m], bottom[m])
            assert not res.window_limited, (name, cut)
            fractions.append(res.fraction)
        assert max(fractions) - min(fractions) < 1e-9, (name, fractions)
        first_loaded = vf[np.flatnonzero(bottom > 0)[0]]
        last_free = vf[vf < first_loaded].max()
        assert last_free <= res.fraction <= first_loaded + res.uncertainty, (name, res.describe())
