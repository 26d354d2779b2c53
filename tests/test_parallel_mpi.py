"""Ranks waiting for rank 0 (fem_app.parallel) sleep instead of busy-polling a collective.

Under plain ``mpirun`` a rank blocked in a bcast spins (its CPU time equals the wall time on an
idle core); with ``--oversubscribe`` OpenMPI yields the core while it spins, so there the test
holds for the old code too and guards only the new behaviour.
"""

from __future__ import annotations

import time

import pytest
from mpi4py import MPI

from fem_app.errors import InputFileError
from fem_app.parallel import on_root


def _root_works(seconds):
    def work():
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:  # rank 0 busy, as a DEM run is
            pass
        return "done"
    return work


@pytest.mark.mpi(min_size=2)
def test_waiting_ranks_use_little_cpu_and_get_the_error_of_rank_0():
    comm = MPI.COMM_WORLD
    cpu, wall = time.process_time(), time.perf_counter()
    result = on_root(comm, _root_works(1.5))
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    assert (result == "done") == (comm.rank == 0)
    assert wall >= 1.4
    if comm.rank > 0:
        assert cpu < 0.05 * wall, (cpu, wall)   # a blocking bcast spins: cpu ~ wall alone, ~wall / load shared

    def fail():
        raise InputFileError("packing.csv: no particles")
    with pytest.raises(InputFileError, match="no particles"):
        on_root(comm, fail)


def test_serial_on_root_returns_the_result():
    assert on_root(MPI.COMM_WORLD, lambda: 42) == (42 if MPI.COMM_WORLD.rank == 0 else None)
