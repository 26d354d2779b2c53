"""``--help`` states the unit rule: consistent units for pack/mesh/compress, explicit units for the study."""

from __future__ import annotations

import pytest

from fem_app.cli.main import main


def _help(capsys, *argv):
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    return " ".join(capsys.readouterr().out.split())


def test_compress_and_pack_state_consistent_units(capsys):
    text = _help(capsys, "compress")
    assert "consistent set" in text and "stress unit of the run" in text and "length unit of the mesh" in text
    text = _help(capsys, "pack")
    assert "consistent units" in text and "length unit of --box" in text


def test_study_flags_say_which_units_they_take(capsys):
    text = _help(capsys, "study", "design")
    assert "with its unit (Pa, kPa, MPa, GPa, psi, bar, atm, kg/cm^2" in text and "dimensionless" in text
    assert "with its unit" in _help(capsys, "study", "calibrate")
    assert "length unit of the run" in _help(capsys, "study", "jamming")


@pytest.mark.parametrize("argv, names", [
    (["precompact", "--protocol", "cubic", "p.csv", "-o", "x"], ("precompact", "--protocol", "'cubic'")),
    (["precompact", "--minimiser", "newton", "p.csv", "-o", "x"], ("precompact", "--minimiser", "'newton'")),
    (["study", "design", "--pressure", "1 MPa"], ("study design", "--friction", "--curves")),
    (["pack", "--count"], ("pack", "--count")),
    (["bogus"], ("'bogus'", "pack")),
    # an unknown option names the sub-command whose help lists the valid ones
    (["compress", "c.toml", "-o", "x", "--bogus"], ("compress: unrecognized arguments: --bogus",
                                                    "'fem-app compress --help'")),
    (["study", "sweep", "s.toml", "--bogus"], ("study sweep: unrecognized", "'fem-app study sweep --help'")),
    (["--bogus"], ("unrecognized arguments: --bogus", "'fem-app --help'")),
])
def test_bad_arguments_are_one_line_errors_without_usage(capsys, argv, names):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("fem-app: error: ") and captured.err.count("\n") == 1
    assert "usage:" not in captured.err and all(n in captured.err for n in names)


def test_every_precompact_key_has_help_text():
    """Each [precompact] key is a flag of `fem-app precompact`; none may be left without a description."""
    import dataclasses

    from fem_app.cli.precompact import HELP
    from fem_app.precompact.config import PrecompactConfig

    missing = sorted(f.name for f in dataclasses.fields(PrecompactConfig) if not HELP.get(f.name))
    assert not missing, f"keys without help text: {missing}"
