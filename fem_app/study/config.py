"""The ``[study]`` table of a configuration file: :class:`StudyConfig` (and ``[study.jamming]``).

A sweep configuration is an ordinary run configuration (``[pack]``, ``[mesh]``,
``[compress]``, ``[run]`` tables for the pipeline) plus a ``[study]`` table saying which
settings to run::

    [study]
    frictions = [0.0, 0.1, 0.3, 0.5, 1.0, 10.0]
    shapes = ["ellipsoid", "sphere"]
    seeds = [1, 2, 3]
    output = "study"                       # results directory (relative to the config file)
    von_mises_at = [0.60, 0.65, 0.70]      # volume fractions at which von Mises / E is tabulated
    von_mises_statistic = "p99"            # "p99" (volume-weighted 99th percentile) or "max" (single cell)
    stages = "all"                         # "all": pack -> [precompact] -> mesh -> FEM for every run;
                                           # "precompact": every run packs and precompacts (DEM) only, its
                                           # jamming fraction is the DEM's; FEM only for fem_frictions
    fem_frictions = [0.1]                  # stages = "precompact": these frictions also get the FEM compression
    fem_seeds = [1]                        # ... for these seeds only (default: every seed)
    fem_shapes = ["ellipsoid"]             # ... and these shapes only (default: every shape)
    [study.jamming]
    threshold = 5.0                        # see fem_app.study.jamming
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from ..config import require
from .jamming import JammingCriterion

SHAPES = ("ellipsoid", "sphere")


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    frictions: tuple[float, ...] = (0.0, 0.1, 0.3, 0.5, 1.0, 10.0)
    shapes: tuple[str, ...] = ("ellipsoid", "sphere")
    seeds: tuple[int, ...] = (1, 2, 3)
    output: str = "study"
    von_mises_at: tuple[float, ...] = (0.60, 0.65, 0.70)
    von_mises_statistic: Literal["p99", "max"] = "p99"
    curve_step: float = 0.0  # 0: the runs' own volume fractions (no resampling); > 0: an even grid
    runner: str = ""  # "module:function" of a replacement for fem_app.pipeline.run; "" = the pipeline
    retry_failed: bool = False
    stages: Literal["all", "precompact"] = "all"
    fem_frictions: tuple[float, ...] = ()
    fem_seeds: tuple[int, ...] = ()
    fem_shapes: tuple[str, ...] = ()
    jamming: JammingCriterion = dataclasses.field(default_factory=JammingCriterion)

    def validate(self) -> None:
        s = "study"
        require(len(self.frictions) >= 1, f"{s}.frictions", "give at least one friction coefficient")
        require(all(f >= 0 for f in self.frictions), f"{s}.frictions", "friction coefficients must be >= 0")
        require(len(set(self.frictions)) == len(self.frictions), f"{s}.frictions", "values must be distinct")
        require(len(self.shapes) >= 1 and all(x in SHAPES for x in self.shapes), f"{s}.shapes",
                f"each shape must be one of {', '.join(SHAPES)}")
        require(len(set(self.shapes)) == len(self.shapes), f"{s}.shapes", "values must be distinct")
        require(len(self.seeds) >= 1 and len(set(self.seeds)) == len(self.seeds), f"{s}.seeds",
                "give at least one seed, all distinct")
        require(all(x >= 0 for x in self.seeds), f"{s}.seeds", f"seeds must be >= 0, got {list(self.seeds)}")
        require(all(0 < v < 1 for v in self.von_mises_at), f"{s}.von_mises_at", "volume fractions must lie in (0, 1)")
        require(0 <= self.curve_step < 0.1, f"{s}.curve_step", "must lie in [0, 0.1) (0: the runs' own points)")
        require(not self.runner or ":" in self.runner, f"{s}.runner", "must be 'module:function' (or empty: the pipeline)")
        require(bool(self.output.strip()), f"{s}.output", "must be a directory name")
        if self.stages == "all":
            require(not self.fem_frictions and not self.fem_seeds and not self.fem_shapes, f"{s}.fem_frictions",
                    "selects the FEM runs of stages = 'precompact'; with stages = 'all' every run gets the FEM "
                    "compression: remove fem_frictions/fem_seeds/fem_shapes or set stages = 'precompact'")
        extra = sorted(set(self.fem_frictions) - set(self.frictions))
        require(not extra, f"{s}.fem_frictions", f"{extra} not in study.frictions {list(self.frictions)}")
        require(len(set(self.fem_frictions)) == len(self.fem_frictions), f"{s}.fem_frictions", "values must be distinct")
        extra = sorted(set(self.fem_seeds) - set(self.seeds))
        require(not extra, f"{s}.fem_seeds", f"{extra} not in study.seeds {list(self.seeds)}")
        require(not self.fem_seeds or self.fem_frictions, f"{s}.fem_seeds",
                "selects seeds of the fem_frictions runs: give fem_frictions too")
        extra = sorted(set(self.fem_shapes) - set(self.shapes))
        require(not extra, f"{s}.fem_shapes", f"{extra} not in study.shapes {list(self.shapes)}")
        require(len(set(self.fem_shapes)) == len(self.fem_shapes), f"{s}.fem_shapes", "values must be distinct")
        require(not self.fem_shapes or self.fem_frictions, f"{s}.fem_shapes",
                "selects shapes of the fem_frictions runs: give fem_frictions too")
        self.jamming.validate()

    def wants_fem(self, friction: float, seed: int, shape: str) -> bool:
        """Whether the run (shape, friction, seed) gets the FEM compression (every run with stages = 'all')."""
        if self.stages == "all":
            return True
        return (friction in self.fem_frictions and (not self.fem_seeds or seed in self.fem_seeds)
                and (not self.fem_shapes or shape in self.fem_shapes))
