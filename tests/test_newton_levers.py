"""The Newton levers of the contact passes (docs/compress.md, bench/README.md 2026-12-22).

``contact_first_pass_factor`` (the first pass's tolerance, x contact_pass_rtol x R0),
``contact_first_pass_iterations`` (a cap on the first pass; 1: search after every Newton
iteration) and the line search ``cp``: their values are range-checked and reach PETSc; that they
reach the pass logic (tolerance and cap of the first pass) is tested on scripted solves in
test_compress_passes.py, and the bed default is recorded by a bed run (test_compress_defaults_bed.py).
"""

import pytest

from fem_app.compress.config import CompressConfig, resolve_auto
from fem_app.compress.solver import default_petsc_options
from fem_app.errors import ConfigError


@pytest.mark.parametrize("key, bad", [("contact_first_pass_factor", 0.0), ("contact_first_pass_iterations", -1)])
def test_the_first_pass_keys_are_range_checked(key, bad):
    with pytest.raises(ConfigError, match=rf"compress\.{key}"):
        CompressConfig(plate_travel=0.1, **{key: bad}).validate()


def test_line_search_cp_reaches_petsc():
    cfg = resolve_auto(CompressConfig(plate_travel=0.1, line_search="cp"), bed=True)
    assert default_petsc_options(cfg)["snes_linesearch_type"] == "cp"

