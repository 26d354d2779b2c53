"""Typed TOML configuration: unknown keys and bad values are rejected with the key named."""

import pytest

from fem_app.config import from_mapping, load_toml, override
from fem_app.errors import ConfigError
from fem_app.pack.config import PackConfig


def test_defaults_are_table2_500_in_1x1x2():
    cfg = from_mapping(PackConfig, {}, "pack")
    assert cfg.count == 500 and cfg.box == (1.0, 1.0, 2.0) and cfg.axes is None and cfg.shape == "ellipsoid"


def test_types_are_converted_and_checked():
    cfg = from_mapping(PackConfig, {"count": 10, "box": [1, 1, 1], "volume_fraction": 0.3}, "pack")
    assert cfg.box == (1.0, 1.0, 1.0) and isinstance(cfg.box[0], float)
    with pytest.raises(ConfigError, match=r"'pack.count': expected an integer"):
        from_mapping(PackConfig, {"count": 1.5}, "pack")
    with pytest.raises(ConfigError, match=r"'pack.box': expected a list of 3"):
        from_mapping(PackConfig, {"box": [1, 1]}, "pack")
    with pytest.raises(ConfigError, match=r"'pack.shape': expected one of 'ellipsoid', 'sphere'"):
        from_mapping(PackConfig, {"shape": "cube"}, "pack")
    with pytest.raises(ConfigError, match=r"'pack.polydisperse': expected true/false"):
        from_mapping(PackConfig, {"polydisperse": 1}, "pack")


def test_unknown_key_is_named_with_the_allowed_ones():
    with pytest.raises(ConfigError, match=r"unknown key 'pack.volfrac'; allowed keys in \[pack\]: .*volume_fraction"):
        from_mapping(PackConfig, {"volfrac": 0.3}, "pack")


@pytest.mark.parametrize(
    "data, key",
    [({"count": 0}, "pack.count"), ({"axes": [0.1, -0.1, 0.1]}, "pack.axes"), ({"volume_fraction": 1.2}, "pack.volume_fraction"),
     ({"aspect_ratios": [0.5, 2]}, "pack.aspect_ratios"), ({"hard_core": 2}, "pack.hard_core"),
     ({"box": [1, 0, 1]}, "pack.box"), ({"shape": "sphere", "axes": [0.1, 0.2, 0.1]}, "pack.axes")],
)
def test_invalid_values_name_the_key(data, key):
    with pytest.raises(ConfigError, match=f"invalid '{key}'"):
        from_mapping(PackConfig, data, "pack")


def test_override_validates(tmp_path):
    cfg = PackConfig()
    assert override(cfg, "pack", count=7, seed=None).count == 7
    with pytest.raises(ConfigError, match="pack.count"):
        override(cfg, "pack", count=-1)


def test_toml_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[pack\ncount = 3\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(bad)
