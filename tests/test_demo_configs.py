"""The shipped demo configurations stay valid: every table and key is accepted by its stage."""

from pathlib import Path

import pytest

from fem_app.config import from_mapping, load_toml
from fem_app.pipeline import parse_config
from fem_app.study.config import StudyConfig
from fem_app.study.sweep import plan, setting_config

DEMOS = Path(__file__).resolve().parents[1] / "demos"


@pytest.mark.parametrize("name", ["main_demo.toml", "quick_study.toml", "paper_study.toml"])
def test_demo_config_is_valid(name):
    data = load_toml(DEMOS / name)
    parsed = parse_config({k: v for k, v in data.items() if k != "study"})
    assert parsed.pack.count >= 8
    if "study" in data:
        cfg = from_mapping(StudyConfig, data["study"], "study")
        runs = plan(cfg)
        assert len(runs) == len(cfg.frictions) * len(cfg.shapes) * len(cfg.seeds)
        for setting in runs:  # every run of the sweep is itself a valid pipeline configuration
            parse_config({k: v for k, v in setting_config(data, setting).items() if k != "study"})
