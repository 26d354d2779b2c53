"""The command line of ``bench/bench_run.py`` reaches the [compress] configuration it runs with:
the proximal-pass keys of the drag (docs/stabilisation.md) and alpha, which the onset
segments of bench/README.md (2026-12-22) vary."""

import sys
from pathlib import Path

from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import bench_run  # noqa: E402

from fem_app.compress.config import CompressConfig  # noqa: E402


def _config(*flags):
    return bench_run.compress_config(bench_run.parser().parse_args(list(flags)), MPI.COMM_WORLD)


def test_the_stabilisation_flags_reach_the_config():
    cfg = _config("--regularisation", "2.5e-3", "--stabilisation-passes", "32",
                  "--stabilisation-max-passes", "32", "--stabilisation-tol", "5e-4",
                  "--stabilisation-shrink", "0.25")
    assert (cfg.regularisation, cfg.stabilisation_passes, cfg.stabilisation_max_passes,
            cfg.stabilisation_tol, cfg.stabilisation_shrink) == (2.5e-3, 32, 32, 5e-4, 0.25)


def test_without_the_flags_the_passes_are_the_compress_defaults():
    cfg, default = _config(), CompressConfig(plate_travel=0.1)
    for key in ("stabilisation_passes", "stabilisation_max_passes", "stabilisation_tol", "stabilisation_shrink"):
        assert getattr(cfg, key) == getattr(default, key), key
    assert cfg.regularisation == 1e-2  # the bed value (docs/stabilisation.md, "Choosing alpha")
