"""The "auto" defaults of ``[compress]`` (docs/compress.md, "Defaults").

Unit checks of :func:`fem_app.compress.config.resolve_auto` (bed values with particle contact,
single-body values otherwise, explicit values kept, validated after resolution), of the
refusal of unresolved configurations by the problem, and of resuming a run whose config leaves
keys to "auto". The bed test that a loosely packed bed compresses past jamming with defaults
only is ``tests/test_compress_defaults_bed.py``.
"""

import dataclasses

import pytest
from mpi4py import MPI

from fem_app.compress.config import AUTO_VALUES, CompressConfig, is_auto, require_resolved, resolve_auto
from fem_app.config import from_mapping
from fem_app.errors import ConfigError


def test_every_auto_key_defaults_to_auto_and_resolves_to_its_table_value():
    cfg = CompressConfig(plate_travel=0.1)
    assert all(is_auto(cfg, k) for k in AUTO_VALUES)
    for bed, pick in ((False, 0), (True, 1)):
        r = resolve_auto(cfg, bed=bed)
        assert not any(is_auto(r, k) for k in AUTO_VALUES)
        for key, values in AUTO_VALUES.items():
            assert getattr(r, key) == values[pick], key
        require_resolved(r)  # no error
    # the bed values are those the benchmarks and the demos use (bench/bench_run.py, demos/main_demo.toml)
    bed = resolve_auto(cfg, bed=True)
    assert (bed.regularisation, bed.steps, bed.max_step, bed.line_search) == (1e-2, 40, 0.0125, "bt")
    assert (bed.contact_pass_rtol, bed.contact_pass_iterations, bed.contact_max_passes) == (1e-2, 1, 12)
    assert bed.contact_first_pass_factor == 5.0
    assert (bed.easy_iterations, bed.grow_factor, bed.snes_rtol, bed.linear_solver) == (8, 2.0, 1e-8, "particles")


def test_explicit_values_are_kept_whatever_the_problem():
    given = {"regularisation": 1e-3, "steps": 7, "max_step": 0.3, "grow_factor": 1.25, "easy_iterations": 3,
             "line_search": "basic", "linear_solver": "mumps", "contact_pass_rtol": 1e-5,
             "contact_pass_iterations": 2, "contact_max_passes": 5, "snes_rtol": 1e-7,
             "contact_first_pass_factor": 2.0}
    assert set(given) == set(AUTO_VALUES)
    cfg = from_mapping(CompressConfig, {"plate_travel": 0.1, **given}, "compress")
    for bed in (False, True):
        r = resolve_auto(cfg, bed=bed)
        assert {k: getattr(r, k) for k in given} == given


def test_resolved_values_are_validated_against_explicit_ones():
    """min_step must lie below the max_step the problem resolves to (beds: 0.0125)."""
    cfg = from_mapping(CompressConfig, {"plate_travel": 0.1, "min_step": 0.05}, "compress")
    assert resolve_auto(cfg, bed=False).max_step == 0.2
    with pytest.raises(ConfigError, match=r"compress\.min_step"):
        resolve_auto(cfg, bed=True)


def test_explicit_values_are_range_checked_and_auto_is_accepted():
    assert from_mapping(CompressConfig, {"line_search": "auto"}, "compress").line_search == "auto"
    for key, bad in (("regularisation", -1.0), ("steps", 0), ("grow_factor", 0.5),
                     ("easy_iterations", -1), ("contact_pass_rtol", -1.0), ("contact_pass_iterations", -1),
                     ("contact_max_passes", 0), ("snes_rtol", 0.0)):
        with pytest.raises(ConfigError, match=rf"compress\.{key}"):
            from_mapping(CompressConfig, {key: bad}, "compress")
    with pytest.raises(ConfigError, match=r"compress\.min_step': need 0 < min_step <= max_step <= 1"):
        from_mapping(CompressConfig, {"max_step": 2.0}, "compress")


def test_problem_and_solver_refuse_unresolved_configurations():
    from support import simple_meshes

    from fem_app.compress.problem import CompressionProblem
    from fem_app.compress.solver import NewtonSolver

    with pytest.raises(ValueError, match="unresolved auto keys regularisation"):
        require_resolved(CompressConfig(plate_travel=0.1))
    block = simple_meshes.blocks(MPI.COMM_SELF, [[0.25, 0.25, 0.0]], [[0.5, 0.5, 1.0]], 0.5)
    with pytest.raises(ValueError, match="resolve_auto"):
        CompressionProblem(*block, (1.0, 1.0, 1.0), CompressConfig(plate_travel=0.1))
    with CompressionProblem(*block, (1.0, 1.0, 1.0), resolve_auto(CompressConfig(plate_travel=0.1), bed=False)) as pb:
        with pytest.raises(ValueError, match="line_search"):
            NewtonSolver(pb, cfg=dataclasses.replace(pb.cfg, line_search="auto"))


def test_resume_check_accepts_auto_keys_and_refuses_changed_explicit_ones(tmp_path):
    """The command line compares the user's config (auto keys unresolved) with the checkpoint's
    resolved one: auto keys are left to run_compression (which resolves them from the mesh)."""
    import json

    import numpy as np

    from fem_app.compress.checkpoint import NAME, check_resume_config
    from fem_app.config import to_mapping

    user = CompressConfig(plate_travel=0.1, friction=0.1)
    stored = resolve_auto(user, bed=True)
    np.savez(tmp_path / NAME, config=np.array(json.dumps(to_mapping(stored))))
    check_resume_config(tmp_path, user)  # auto keys: accepted
    check_resume_config(tmp_path, stored)  # the resolved values themselves: accepted
    with pytest.raises(ConfigError, match=r"compress\.regularisation"):
        check_resume_config(tmp_path, dataclasses.replace(user, regularisation=1e-4))
    with pytest.raises(ConfigError, match=r"compress\.friction"):
        check_resume_config(tmp_path, dataclasses.replace(user, friction=0.2))
