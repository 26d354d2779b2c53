"""The sweep under mpirun -n 2: every rank runs the same compressions, rank 0 alone writes the books."""

from __future__ import annotations

from pathlib import Path

import pytest
from mpi4py import MPI

from fem_app.study.config import StudyConfig
from fem_app.study.sweep import read_index, run_sweep
from test_study_synthetic import synthetic_history, write_run


class CollectiveRunner:
    """Like a compression: collective (allreduce), files written by rank 0 only."""

    def __init__(self, comm):
        self.comm = comm
        self.calls = []

    def __call__(self, config, directory, resume):
        self.calls.append(directory.name)
        total = self.comm.allreduce(1)
        assert total == self.comm.size
        if self.comm.rank == 0:
            write_run(directory, synthetic_history(seed=config["pack"]["seed"]), friction=config["compress"]["friction"])
        self.comm.barrier()


@pytest.mark.mpi(min_size=2)
def test_sweep_under_mpi(tmp_path_factory):
    comm = MPI.COMM_WORLD
    path = Path(comm.bcast(str(tmp_path_factory.mktemp("mpisweep")) if comm.rank == 0 else None))
    cfg = StudyConfig(frictions=(0.0, 0.5), shapes=("sphere",), seeds=(1, 2))
    runner = CollectiveRunner(comm)
    logs = []
    index = run_sweep({}, cfg, path, runner, comm=comm, log=logs.append)
    assert len(runner.calls) == 4
    assert comm.allgather(runner.calls) == [runner.calls] * comm.size
    assert all(r["status"] == "completed" for r in index.values())
    assert (len(logs) > 0) == (comm.rank == 0)          # rank 0 alone reports
    comm.barrier()
    assert read_index(path).keys() == index.keys()
    again = CollectiveRunner(comm)
    run_sweep({}, cfg, path, again, comm=comm, log=lambda m: None)
    assert again.calls == []
