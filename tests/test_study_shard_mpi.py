"""A share of a sweep under mpirun -n 2: every rank runs the share's compressions, and only those;
rank 0 alone writes the share's index; the merge then sees the whole sweep."""

from __future__ import annotations

from pathlib import Path

import pytest
from mpi4py import MPI

from fem_app.study.config import StudyConfig
from fem_app.study.sweep import Shard, merge_shares, plan, read_index, run_sweep
from test_study_sweep_mpi import CollectiveRunner


@pytest.mark.mpi(min_size=2)
def test_a_share_under_mpi(tmp_path_factory):
    comm = MPI.COMM_WORLD
    path = Path(comm.bcast(str(tmp_path_factory.mktemp("mpishard")) if comm.rank == 0 else None))
    cfg = StudyConfig(frictions=(0.0, 0.5, 1.0), shapes=("sphere",), seeds=(1, 2))
    calls = {}
    for k in (1, 2):
        runner = CollectiveRunner(comm)
        index = run_sweep({}, cfg, path, runner, comm=comm, log=lambda m: None, shard=Shard(k, 2))
        calls[k] = runner.calls
        assert comm.allgather(runner.calls) == [runner.calls] * comm.size      # every rank, the same runs
        assert runner.calls == [s.name for s in Shard(k, 2).select(plan(cfg))]  # only the share's
        assert sorted(index) == sorted(runner.calls)
    assert sorted(calls[1] + calls[2]) == sorted(s.name for s in plan(cfg))
    comm.barrier()
    if comm.rank == 0:
        assert sorted(p.name for p in path.glob("index*.csv")) == ["index-1-of-2.csv", "index-2-of-2.csv"]
        assert read_index(path, "index-1-of-2.csv").keys() == set(calls[1])
        merged = merge_shares(cfg, path)
        assert not merged.missing and not merged.failed and list(merged.index) == [s.name for s in plan(cfg)]
    comm.barrier()
