"""Checkpoint and resume: the last converged step's displacement, stepping state and history.

``checkpoint.npz`` (written atomically by rank 0) holds the reference coordinates of
every displacement dof block with its displacement and last step increment (gathered
from all ranks), the stepping state (step, t, dt, last step, regularisation boost) and the history rows as
JSON. On resume every rank matches its own dofs
(owned and ghost) to the stored coordinates with a k-d tree, so the number of MPI ranks
may differ from the interrupted run. The mesh must be the same: every dof has to find a
stored dof at distance zero (to 1e-12 of the box size), else resuming is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputFileError
from ..fileio import atomic_path
from .stepping import StepState

NAME = "checkpoint.npz"


def save(outdir, problem, state: StepState, rows: list[dict]) -> None:
    V = problem.V
    nl = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:nl]
    vals = np.hstack([problem.u.x.array.reshape(-1, 3)[:nl], problem.du_last.x.array.reshape(-1, 3)[:nl]])
    xs = problem.comm.gather(x, root=0)
    vs = problem.comm.gather(vals, root=0)
    if problem.comm.rank == 0:
        with atomic_path(Path(outdir) / NAME) as tmp:
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    coords=np.concatenate(xs),
                    values=np.concatenate(vs),
                    state=np.array([state.step, state.t, state.dt, state.last_step, state.boost]),
                    history=np.array(json.dumps(rows)),
                )
    problem.comm.barrier()


def load(outdir, problem) -> tuple[StepState, list[dict]]:
    path = Path(outdir) / NAME
    if not path.exists():
        raise InputFileError(f"cannot resume: no {NAME} in '{outdir}'; run without --resume")
    if problem.comm.rank == 0:  # temporary files of a run killed while checkpointing
        for stale in Path(outdir).glob(".checkpoint.*.tmp.npz"):
            stale.unlink(missing_ok=True)
    with np.load(path) as data:
        coords, values, st, hist = data["coords"], data["values"], data["state"], str(data["history"])
    x = problem.V.tabulate_dof_coordinates()
    dist, idx = cKDTree(coords).query(x)
    tol = 1e-12 * float(np.max(problem.box))
    bad = problem.comm.allreduce(int(np.sum(dist > tol)))
    if bad:
        raise InputFileError(f"cannot resume: the checkpoint in '{outdir}' belongs to a different mesh; start a new run")
    problem.u.x.array[:] = values[idx, :3].ravel()
    problem.du_last.x.array[:] = values[idx, 3:].ravel()
    problem.u_prev.x.array[:] = problem.u.x.array
    state = StepState(step=int(st[0]), t=float(st[1]), dt=float(st[2]), last_step=float(st[3]), boost=float(st[4]))
    problem.reg_scale.value = state.boost
    problem.set_load(state.t, state.t)
    return state, json.loads(hist)
