"""Files of the precompact stage, all written atomically (temporary name, then rename).

* ``history.csv``: one row per relaxed increment, columns :data:`.protocol.HISTORY_COLUMNS`
  (pressures force / area; ``volume_fraction`` true particle volume over ``Lx Ly H``;
  ``kinetic_energy`` at the end of the relaxation, before the quench; ``unbalanced_force``
  mean |net force| / mean contact force; ``max_overlap`` over the smallest semi-axis;
  ``relax_end`` 0 free, 1 balanced, 2 step cap, 3 at rest; ``loaded`` the jamming criterion's test).
* ``summary.json``: the outcome (see :func:`fem_app.precompact.runner.run_precompact`).
* ``frames/frame_NNNNN.vtu`` + ``precompact.pvd``: particle surfaces every
  ``frames_every`` increments (ParaView time series, time = increment).
* ``checkpoint.npz``: the state for ``--resume`` (:mod:`.checkpoint`; removed when the stage completes).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..fileio import json_text, write_text_atomic
from ..pack.packing import Packing, write_packing_vtu
from .engine import State
from .protocol import HISTORY_COLUMNS

CHECKPOINT = "checkpoint.npz"
# everything the stage writes into its directory (removed by ``fem-app precompact --overwrite``)
RUN_FILES = ("packing.csv", "packing.vtu", "history.csv", "summary.json", "precompact.pvd", "frames", CHECKPOINT)


def write_history(path: Path, rows: list[dict]) -> None:
    out = io.StringIO()
    out.write(",".join(HISTORY_COLUMNS) + "\n")
    for r in rows:
        out.write(",".join(repr(r[c]) if isinstance(r[c], float) else str(r[c]) for c in HISTORY_COLUMNS) + "\n")
    write_text_atomic(path, out.getvalue())


def read_history(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True)
    data = np.atleast_1d(data)
    return {name: np.asarray(data[name], float) for name in data.dtype.names}


def write_summary(path: Path, summary: dict) -> None:
    write_text_atomic(path, json_text(summary))


def write_frame(directory: Path, packing: Packing, s: State, increment: int, frames: list) -> None:
    """One VTU of the current particle surfaces and the updated PVD listing every frame so far."""
    p = Packing(centres=s.x, quaternions=s.q, axes=packing.axes, box=s.box, shell=packing.shell)
    name = f"frames/frame_{increment:05d}.vtu"
    write_packing_vtu(p, directory / name, refine=1)
    frames.append((increment, name))
    body = "".join(f'    <DataSet timestep="{t}" part="0" file="{f}"/>\n' for t, f in frames)
    write_text_atomic(directory / "precompact.pvd",
                      '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                      f"{body}  </Collection>\n</VTKFile>\n")
