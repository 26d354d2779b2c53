"""MPI helpers shared by the stages."""

from __future__ import annotations

import time

from .errors import FemAppError

IDLE_POLL_MAX_S = 0.05  # longest sleep between polls of a rank waiting for rank 0


def wait_for_root(comm) -> None:
    """Block every rank until rank 0 arrives here, the waiting ranks asleep.

    A blocking collective (bcast, barrier) busy-polls in OpenMPI, so the other ranks would
    burn a core each for as long as rank 0 works alone (e.g. minutes of DEM in ``fem-app run``
    under mpirun). They poll a non-blocking barrier instead, sleeping between polls with a
    back-off from 1 ms to ``IDLE_POLL_MAX_S``, so a short wait costs at most a few ms.
    """
    if comm.size == 1:
        return
    request = comm.Ibarrier()
    if comm.rank == 0:
        request.Wait()
        return
    pause = 1e-3
    while not request.Test():
        time.sleep(pause)
        pause = min(2 * pause, IDLE_POLL_MAX_S)


def on_root(comm, fn):
    """Run ``fn()`` on rank 0 only and return its result there (None elsewhere).

    A failure on rank 0 is broadcast, so every rank raises (user errors keep their
    class and message) instead of the other ranks waiting forever in the next
    collective call.
    """
    result, error = None, None
    if comm.rank == 0:
        try:
            result = fn()
        except Exception as e:  # re-raised below on every rank
            error = e
    wait_for_root(comm)
    kind, msg = comm.bcast(None if error is None else (type(error), str(error)), root=0) or (None, None)
    if comm.rank == 0 and error is not None:
        raise error
    if kind is not None:
        raise kind(msg) if issubclass(kind, FemAppError) else RuntimeError(f"rank 0 failed: {msg}")
    return result
