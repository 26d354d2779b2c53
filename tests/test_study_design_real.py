"""The design check of section 4.2 on curves from a real compression, against the exact answer.

This replaces, for the chain pressure -> density -> stress, the worked example of test_study_design.py,
whose curves are synthetic and built to give the paper's answer.

An elastic block of square cross-section w x w and height Hb stands on the frictionless bottom of a
1 x 1 box and is pressed by the frictionless plate. Its deformation is homogeneous uniaxial stress,
F = diag(l_t, l_t, l), which P1 elements reproduce exactly (patch test), so the compression's
history is known in closed form. For the compressible Neo-Hookean law of fem_app.compress.materials,
psi = mu/2 (tr C - 3) - mu ln J + lambda/2 (ln J)^2, J = l l_t^2, the first Piola-Kirchhoff stresses are

    P_33 = mu (l - 1/l) + lambda ln J / l,      P_11 = mu (l_t - 1/l_t) + lambda ln J / l_t = 0,

so a normalised plate pressure p/E = -P_33 w^2 / E (force over the box area 1 x 1) fixes (l, l_t), the
volume fraction in current particle volume over the box below the plate is

    phi = w^2 Hb l l_t^2 / (Hb l) = w^2 l_t^2                                          (docs/volume.md)

and the von Mises stress is |sigma_33| = -P_33 l / J = -P_33 / l_t^2, uniform, so every statistic
(max, p99) equals it. The design check must turn a pressure in kg/cm^2 on a particle of modulus
4.8 GPa into that volume fraction and that stress in MPa, through the sweep's curves.csv and the CLI.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

runner_mod = pytest.importorskip("fem_app.compress.runner")

from mpi4py import MPI  # noqa: E402

from support import simple_meshes  # noqa: E402
from fem_app.cli.main import main as cli_main  # noqa: E402
from fem_app.compress.config import CompressConfig  # noqa: E402
from fem_app.compress.materials import lame  # noqa: E402
from fem_app.study.config import StudyConfig  # noqa: E402
from fem_app.study.curves import read_curves  # noqa: E402
from fem_app.study.design import design_check  # noqa: E402
from fem_app.study.sweep import analyse, run_sweep  # noqa: E402
from fem_app.study.units import parse_pressure  # noqa: E402

E, NU, W, HB, GAP = 1000.0, 0.3, 0.5, 0.6, 0.002
TRAVEL, STEPS = GAP + 0.03 * HB, 24     # up to 3 % axial strain, 0.14 % per step


def block_runner(config, directory, resume):
    """Stand-in for the pipeline: the 'packing' is one block on the bottom, GAP below the plate."""
    lo = 0.5 - W / 2
    msh, ct, ft = simple_meshes.blocks(MPI.COMM_WORLD, [[lo, lo, 0.0]], [[W, W, HB]], 0.2)
    cfg = CompressConfig(youngs_modulus=E, poisson_ratio=NU, plate_travel=TRAVEL, steps=STEPS, max_step=1 / STEPS,
                         regularisation=1e-3, friction=config["compress"]["friction"])
    runner_mod.run_compression(msh, ct, ft, [1.0, 1.0, HB + GAP], cfg, directory, resume=resume, progress=False)


def uniaxial(p_over_E: float) -> tuple[float, float]:
    """Exact (phi, von Mises / E) of the block at normalised plate pressure p/E (module docstring)."""
    mu, lmbda = lame(E, NU)

    def lateral(l):  # l_t with P_11 = 0 at axial stretch l
        return brentq(lambda t: mu * (t - 1 / t) + lmbda * np.log(l * t * t) / t, 0.5, 2.0, xtol=1e-15)

    def p33(l):
        return mu * (l - 1 / l) + lmbda * np.log(l * lateral(l) ** 2) / l

    target = -p_over_E * E / W**2
    l = brentq(lambda l: p33(l) - target, 0.9, 1.0, xtol=1e-15)
    lt = lateral(l)
    return W**2 * lt**2, -p33(l) / lt**2 / E


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("block_sweep")
    cfg = StudyConfig(frictions=(0.0,), shapes=("ellipsoid",), seeds=(1,), von_mises_at=(0.25,))
    index = run_sweep({}, cfg, d, block_runner, log=lambda m: None)
    assert all(r["status"] == "completed" for r in index.values()), index
    analyse(d, cfg)
    return d


@pytest.mark.parametrize("kg_per_cm2", [100.0, 200.0, 300.0])   # the SL-20 pressures of section 4.2
def test_design_check_on_a_real_compression_matches_uniaxial_stress(sweep_dir, kg_per_cm2):
    curves = read_curves(sweep_dir / "curves.csv")
    pressure, modulus, ultimate = parse_pressure(f"{kg_per_cm2} kg/cm^2"), 4.8e9, 50e6
    phi, vm = uniaxial(pressure / modulus)
    for statistic in ("p99", "max"):
        r = design_check(curves, pressure, modulus, ultimate, 0.0, "ellipsoid", "kg/cm^2", statistic)
        assert r.normalised_pressure == pytest.approx(kg_per_cm2 * 98066.5 / 4.8e9, rel=1e-12)
        # the curve is the run's history, interpolated between load steps 0.14 % of axial strain apart
        # (log-linearly in pressure): the density's rise above the footprint w^2 to 1 %
        assert r.volume_fraction - W**2 == pytest.approx(phi - W**2, rel=1e-2)
        assert r.von_mises_over_E == pytest.approx(vm, rel=1e-2)
        assert r.von_mises == pytest.approx(vm * modulus, rel=1e-2)
        assert r.damaged == (vm * modulus > ultimate)


def test_design_cli_on_the_sweep_prints_the_exact_answer(sweep_dir, capsys):
    phi, vm = uniaxial(parse_pressure("200 kg/cm^2") / 4.8e9)
    assert cli_main(["study", "design", "--pressure", "200 kg/cm^2", "--modulus", "4.8 GPa", "--ultimate",
                     "50 MPa", "--friction", "0", "--curves", str(sweep_dir)]) == 0
    out = capsys.readouterr().out
    assert f"{vm * 4.8e3:.3g}" in out or f"{vm * 4.8e3:.4g}" in out.replace(" MPa", "")
    assert "particle damage expected" in out and "no particle damage" not in out


def test_design_check_outside_the_compressed_range_is_refused(sweep_dir, capsys):
    # 3000 kg/cm^2 needs more than the 3 % strain the run reached
    assert cli_main(["study", "design", "--pressure", "3000 kg/cm^2", "--modulus", "4.8 GPa", "--friction", "0",
                     "--curves", str(sweep_dir)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fem-app: error:") and err.count("\n") == 1
