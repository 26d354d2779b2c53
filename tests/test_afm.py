"""AFM reconstruction (section 2.4): round trip on synthetic ellipsoids, Table 1 rows, bad files."""

import numpy as np
import pytest

from fem_app.errors import InputFileError
from fem_app.pack import afm
from fem_app.pack.population import TABLE1_ABC


def test_round_trip_synthetic_ellipsoids():
    rng = np.random.default_rng(0)
    c = rng.uniform(1, 10, 50)
    b = c * rng.uniform(1, 1.5, 50)
    a = b * rng.uniform(1, 1.5, 50)
    h = c * rng.uniform(0.02, 0.9, 50)  # the scanned cap is a small part of the particle
    m = afm.cap_measurements(a, b, c, h)
    assert np.allclose(afm.reconstruct_axes(*m.T), np.c_[a, b, c], rtol=1e-10)


def test_printed_eq18_is_a_misprint():
    """The printed S = pi (2hc - c^2) sqrt(R1 R2) disagrees with the exact cap area; ours matches it."""
    a, b, c, h = 16.84, 13.72, 11.89, 1.5
    a_s, b_s, _, R1, R2 = afm.cap_measurements(a, b, c, h)
    exact = np.pi * a_s * b_s
    assert np.isclose(exact, np.pi * np.sqrt(R1 * R2) * (2 * h - h**2 / c))
    assert not np.isclose(exact, np.pi * (2 * h * c - c**2) * np.sqrt(R1 * R2), rtol=0.1)


def test_table1_mean_and_spread_rows(tmp_path, capsys):
    """Synthetic AFM data of the five Table 1 particles reproduce its mean row and the a, b, c spreads."""
    a, b, c = TABLE1_ABC.T
    m = afm.cap_measurements(a, b, c, 0.2 * c)
    f = tmp_path / "afm.csv"
    f.write_text("# SL-20\nid,a_star,b_star,h,R1,R2\n" + "".join(f"{i+1},{','.join(map(repr, r))}\n" for i, r in enumerate(m)))
    table = afm.axes_table(afm.reconstruct_axes(*afm.read_afm_csv(f).T))
    mean, sd = afm.summary_rows(table)
    assert np.allclose(mean[:3], [10.46, 8.31, 7.16], atol=0.006)
    # Table 1 prints a/c = 1.29 for particle 2, whose a/c is 4.10/3.32 = 1.23: the printed mean 1.49 is
    # therefore 0.013 above the mean of the tabulated axes' ratios; a/b agrees to rounding.
    assert abs(mean[3] - 1.49) < 0.015 and abs(mean[4] - 1.27) < 0.006
    assert np.allclose(sd[:3], [5.07, 4.27, 3.75], atol=0.006)
    from fem_app.cli.main import main
    out = tmp_path / "axes.csv"
    assert main(["afm", str(f), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "mean" in printed and "10.46" in printed
    lines = out.read_text().splitlines()
    assert lines[0] == "id,a,b,c,a_over_c,a_over_b" and len(lines) == 6
    assert np.allclose([float(v) for v in lines[1].split(",")[1:4]], TABLE1_ABC[0])


@pytest.mark.parametrize(
    "text, msg",
    [("a_star,b_star,h,R1\n1,1,1,1\n", "missing column"), ("a_star,b_star,h,R1,R2\n1,1,x,1,1\n", "non-numeric"),
     ("a_star,b_star,h,R1,R2\n1,1,1,1\n", "expected 5 columns"), ("a_star,b_star,h,R1,R2\n1,1,-1,1,1\n", "positive"),
     ("a_star,b_star,h,R1,R2\n1,1,5,1,1\n", "no ellipsoid cap fits"), ("", "empty")],
)
def test_malformed_afm_file(tmp_path, text, msg, capsys):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputFileError, match=msg):
        afm.read_afm_csv(f)
    from fem_app.cli.main import main
    out = tmp_path / "out.csv"
    assert main(["afm", str(f), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fem-app: error:") and err.count("\n") == 1
    assert not out.exists()


def test_missing_afm_file(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        afm.read_afm_csv(tmp_path / "none.csv")
