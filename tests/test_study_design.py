"""Units, the battery design check (the paper's SL-20 worked example) and friction calibration.

The study curves used here are SYNTHETIC, shaped like the paper's Figs. 7-9 (see
test_study_synthetic.paper_like_curves): they are not simulation results.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_app.errors import InfeasibleError, InputFileError
from fem_app.study import paper
from fem_app.study.calibrate import Observation, calibrate, read_observations
from fem_app.study.design import design_check
from fem_app.study.units import UnitError, convert, parse_pressure
from test_study_synthetic import PHI_J, paper_like_curves

KG = 98066.5


# ---- units ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, pa", [
    ("100 kg/cm^2", 100 * KG), ("100kg/cm2", 100 * KG), ("100 kgf/cm^2", 100 * KG), ("100 KG/CM²", 100 * KG),
    ("9.80665 MPa", 9.80665e6), ("9.80665 N/mm^2", 9.80665e6), ("0.01 GPa", 1e7), ("1e7 Pa", 1e7),
    ("131 MPa", 131e6), ("4.8 GPa", 4.8e9), ("1 bar", 1e5), ("1 atm", 101325.0), (".5 kPa", 500.0),
])
def test_parse_pressure(text, pa):
    assert parse_pressure(text) == pytest.approx(pa, rel=1e-12)


def test_unit_round_trips():
    p = parse_pressure("100 kg/cm^2")
    assert convert(p, "MPa") == pytest.approx(9.80665, rel=1e-14)
    assert convert(p, "GPa") == pytest.approx(0.00980665, rel=1e-14)
    for unit in ("kg/cm^2", "MPa", "GPa", "Pa", "psi", "bar"):
        v = convert(p, unit)
        assert parse_pressure(f"{v!r} {unit}") == pytest.approx(p, rel=1e-14)
        assert convert(parse_pressure(f"{v!r} {unit}"), "kg/cm^2") == pytest.approx(100.0, rel=1e-14)


@pytest.mark.parametrize("text, match", [
    ("100", "has no unit"), ("100 furlongs", "unknown pressure unit 'furlongs'"), ("abc MPa", "cannot read"),
    ("-5 MPa", "must be positive"), ("0 GPa", "must be positive"),
])
def test_bad_units_give_one_line_error(text, match):
    with pytest.raises(UnitError, match=match) as e:
        parse_pressure(text)
    assert "\n" not in str(e.value)


def test_default_unit_for_bare_numbers():
    assert parse_pressure("200", default_unit="kg/cm^2") == pytest.approx(200 * KG)


# ---- the worked example of section 4.2 ----------------------------------------------------------------

def test_sl20_worked_example():
    """100 kg/cm^2 on 4.8 GPa graphite -> p/E ~ 2e-3 -> vf 68% at f = 0.1 -> max vM ~ 0.1 E ~ 500 MPa > 131 MPa."""
    curves = paper_like_curves()
    r = design_check(curves, parse_pressure("100 kg/cm^2"), parse_pressure("4.8 GPa"), parse_pressure("131 MPa"),
                     0.1, "ellipsoid", "kg/cm^2")
    assert r.normalised_pressure == pytest.approx(9.80665e6 / 4.8e9, rel=1e-12)
    assert 1.9e-3 < r.normalised_pressure < 2.1e-3
    assert r.volume_fraction == pytest.approx(0.68, abs=2e-3)
    assert r.von_mises_over_E == pytest.approx(0.1, abs=5e-3)
    assert 440e6 < r.von_mises < 520e6                   # "approximately 500 MPa (0.1 x 4.8 GPa)"
    assert r.damaged and 1 < r.ratio < 10                # same order of magnitude as 131 MPa
    text = "\n".join(r.reasoning)
    assert "100 kg/cm^2 = 9.80665 MPa = 0.00980665 GPa" in text
    assert "98066.5 Pa" in text and "particle damage expected" in text
    # higher pressures: further above the ultimate stress
    ratios = [design_check(curves, p, 4.8e9, 131e6, 0.1).ratio for p, _ in paper.SL20_COMPRESSION]
    assert ratios[0] < ratios[1] < ratios[2] and ratios[2] > 10


def test_worked_example_friction_from_the_measured_point():
    """The paper reads f close to 0.1 from 68% at 100 kg/cm^2: calibration on that single point."""
    cal = calibrate(paper_like_curves(), [Observation(100 * KG, 0.68)], 4.8e9)
    assert cal.friction == pytest.approx(0.1, abs=0.01)
    assert cal.friction_interval is None and "no uncertainty estimate" in cal.notes[0]


def test_design_between_frictions_and_out_of_range():
    curves = paper_like_curves()
    vf = [design_check(curves, 100 * KG, 4.8e9, 131e6, f).volume_fraction for f in (0.1, 0.2, 0.3)]
    assert vf[1] == pytest.approx(0.5 * (vf[0] + vf[2]), abs=1e-12)
    with pytest.raises(InfeasibleError, match="outside the study's range"):
        design_check(curves, 100 * KG, 4.8e9, 131e6, 20.0)
    with pytest.raises(InfeasibleError, match="extend the sweep"):
        design_check(curves, 3000 * KG, 4.8e9, 131e6, 0.1)
    low = design_check(curves, 10 * KG, 4.8e9, 131e6, 0.1)  # a gentle pressure: below the ultimate stress
    assert not low.damaged and "no particle damage" in low.reasoning[-1]


# ---- calibration ---------------------------------------------------------------------------------------

def _synthetic_data(curves, f_true, E_true, pressures, sd, seed):
    rng = np.random.default_rng(seed)
    vf = np.array([curves.volume_fraction_at(p / E_true, f_true, "ellipsoid") for p in pressures])
    return [Observation(p, v + rng.normal(0, sd), sd) for p, v in zip(pressures, vf + 0)]


@pytest.mark.parametrize("f_true", [0.3, 0.2, 0.05])
def test_calibration_recovers_friction(f_true):
    curves = paper_like_curves()
    pressures = np.array([50, 80, 100, 150, 200, 250]) * KG
    obs = _synthetic_data(curves, f_true, 4.8e9, pressures, 0.002, seed=1)
    cal = calibrate(curves, obs, 4.8e9)
    lo, hi = cal.friction_interval
    half = 0.5 * (hi - lo)
    assert abs(cal.friction - f_true) <= 2 * half + 1e-9
    assert 0 < half < 0.05
    assert np.abs(cal.residuals).max() < 4 * 0.002
    noiseless = calibrate(curves, [Observation(o.pressure, curves.volume_fraction_at(o.pressure / 4.8e9, f_true,
                                               "ellipsoid"), 0.002) for o in obs], 4.8e9)
    assert noiseless.friction == pytest.approx(f_true, abs=2e-3)


def test_calibration_with_modulus():
    curves = paper_like_curves()
    pressures = np.array([20, 40, 60, 80, 100, 120, 150]) * KG
    obs = _synthetic_data(curves, 0.3, 2.0e9, pressures, 0.001, seed=2)
    cal = calibrate(curves, obs, 4.8e9, fit_modulus=True)
    assert cal.fitted_modulus
    f_lo, f_hi = cal.friction_interval
    m_lo, m_hi = cal.modulus_interval
    assert abs(cal.friction - 0.3) <= (f_hi - f_lo) and f_hi - f_lo < 0.05
    assert abs(cal.modulus - 2.0e9) <= (m_hi - m_lo) and (m_hi - m_lo) < 0.1 * 2.0e9
    fixed = calibrate(curves, obs, 4.8e9)  # wrong modulus, friction only: worse fit
    assert fixed.chi2 > 10 * cal.chi2


def test_sl20_three_points_report_residuals():
    obs = [Observation(p, vf, None, f"{p / KG:.0f} kg/cm^2") for p, vf in paper.SL20_COMPRESSION]
    cal = calibrate(paper_like_curves(), obs, 4.8e9)
    lines = cal.lines()
    assert len(cal.residuals) == 3 and "residual" in lines[3]
    assert cal.friction_interval is not None


def test_friction_not_identifiable_beyond_one():
    curves = paper_like_curves()
    obs = _synthetic_data(curves, 5.0, 4.8e9, np.array([80, 100, 150, 200]) * KG, 0.002, seed=3)
    cal = calibrate(curves, obs, 4.8e9)
    lo, hi = cal.friction_interval
    assert lo <= 1.0 and hi == 10.0 and any("highest stored friction" in n for n in cal.notes)


def test_read_observations(tmp_path):
    p = tmp_path / "data.csv"
    p.write_text("# SL-20, Yi et al. 2006\npressure,volume_fraction\n100 kg/cm^2,68\n200,0.83\n0.02942 GPa,90\n")
    obs = read_observations(p, default_unit="kg/cm^2")
    assert [o.volume_fraction for o in obs] == [0.68, 0.83, 0.90]
    assert obs[1].pressure == pytest.approx(200 * KG)
    with pytest.raises(InputFileError, match="row 3.*has no unit"):
        read_observations(p)
    p.write_text("pressure,vf\n1 MPa,0.5\n")
    with pytest.raises(InputFileError, match="missing 'volume_fraction'"):
        read_observations(p)
    p.write_text("pressure,volume_fraction\n1 MPa,150\n")
    with pytest.raises(InputFileError, match="outside"):
        read_observations(p)


def test_calibration_can_leave_out_points_beyond_the_curves():
    curves = paper_like_curves()
    obs = [Observation(p, vf, None, f"{p / KG:.0f} kg/cm^2") for p, vf in paper.SL20_COMPRESSION]
    obs.append(Observation(5000 * KG, 0.95, None, "5000 kg/cm^2"))
    with pytest.raises(InfeasibleError):
        calibrate(curves, obs[3:], 4.8e9)
    cal = calibrate(curves, obs, 4.8e9, drop_out_of_range=True)
    assert len(cal.residuals) == 3 and "left out 5000 kg/cm^2" in cal.notes[0]
    assert any("5000" in line for line in cal.lines())
