"""The shipped demo and results configurations stay valid: every table and key is accepted by its stage."""

from pathlib import Path

import pytest

from fem_app.config import from_mapping, load_toml
from fem_app.pipeline import parse_config
from fem_app.study.config import StudyConfig
from fem_app.study.sweep import plan, setting_config

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted(str(p.relative_to(ROOT)) for p in [*(ROOT / "demos").glob("*.toml"),
                                                    *(ROOT / "docs" / "results").glob("*.toml")])


def test_the_configs_are_found():
    assert {"demos/main_demo.toml", "demos/paper_study.toml", "docs/results/curves_500.toml"} <= set(CONFIGS)


@pytest.mark.parametrize("name", CONFIGS)
def test_demo_config_is_valid(name):
    data = load_toml(ROOT / name)
    parsed = parse_config({k: v for k, v in data.items() if k != "study"})
    assert parsed.pack.count >= 8
    if "study" in data:
        cfg = from_mapping(StudyConfig, data["study"], "study")
        runs = plan(cfg)
        assert len(runs) == len(cfg.frictions) * len(cfg.shapes) * len(cfg.seeds)
        for setting in runs:  # every run of the sweep is itself a valid pipeline configuration
            parse_config({k: v for k, v in setting_config(data, setting).items() if k != "study"})
