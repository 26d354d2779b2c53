"""The DEM's jamming fraction against the FEM's own onset, for whole-protocol runs (pack -> precompact -> mesh -> compress).

For every run directory given (a ``fem-app run`` / ``study sweep`` run directory, or its copy in
docs/results: the DEM summary as ``precompact/summary.json`` or ``precompact_summary.json``,
``mesh.json``, ``config.json`` and ``history.csv``, or ``history_partial.csv`` of a run still going)
prints one markdown row:

* the DEM's jamming fraction +- its uncertainty and the hand-over fraction (summary.json of the
  precompact stage; docs/precompact.md);
* the mesh's particle volumes against the ellipsoids' (mean and most negative relative error of
  ``mesh.json`` ``particle_volumes``, and how many particles the clearance to a neighbour or wall
  kept from reaching their true volume; docs/volume.md);
* the FEM's first persistent bottom load: the midpoint of the last step without bottom force and
  the next one (after which the bottom force stays > 0 to the end of the history) +- half their
  distance;
* the FEM's jamming fraction by the study's criterion (``fem_app.study.jamming.run_jamming``: the
  power-law onset of the bottom pressure), and FEM - DEM with the combined uncertainty.

All volume fractions are in true particle volume. Usage::

    .venv/bin/python scripts/handover_table.py docs/results/curves_200/ellipsoid-f0.1-s1 ...
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from fem_app.study.history import read_run
from fem_app.study.jamming import JammingNotFound, first_persistent_load, run_jamming

HEADER = ("| run | particles | friction | DEM phi_J +- u | hand-over | mesh volume error: mean, min, limited | "
          "FEM first persistent bottom load | FEM phi_J (bottom-force criterion) | FEM - DEM +- combined u |\n"
          "|---|---|---|---|---|---|---|---|---|")


class HandoverInputError(ValueError):
    """A run directory without the files this table is made from."""


def _json(directory: Path, *names: str) -> dict:
    for name in names:
        if (directory / name).is_file():
            return json.loads((directory / name).read_text())
    raise HandoverInputError(f"'{directory}' has none of {', '.join(names)}")


def _history(directory: Path) -> Path:
    for name in ("history.csv", "history_partial.csv"):
        if (directory / name).is_file():
            return directory / name
    raise HandoverInputError(f"'{directory}' has no history.csv or history_partial.csv")


def row(directory: Path) -> str:
    dem = _json(directory, "precompact/summary.json", "precompact_summary.json")
    mesh = _json(directory, "mesh.json")
    compress = _json(directory, "config.json")["compress"]
    run = read_run(_history(directory), box=tuple(mesh["box"]), youngs_modulus=float(compress["youngs_modulus"]),
                   friction=float(compress["friction"]))
    first, half = first_persistent_load(np.asarray(run.history["volume_fraction"], float),
                                        np.asarray(run.history["bottom_force"], float))
    try:
        fem = run_jamming(run)
        fem_phi, fem_u = fem.fraction, fem.uncertainty
    except JammingNotFound:
        fem_phi, fem_u = math.nan, math.nan
    phi_d, u_d = dem["jamming_volume_fraction"], dem["jamming_uncertainty"]
    volumes = mesh["particle_volumes"]
    err = np.asarray(volumes["mesh"], float) / np.asarray(volumes["true"], float) - 1.0
    return (f"| {directory.parent.name}/{directory.name} | {dem['count']} | {float(compress['friction']):g} | {phi_d:.4f} +- {u_d:.4f} | "
            f"{dem['handover_volume_fraction']:.4f} | {100 * err.mean():+.1f} %, {100 * err.min():+.1f} %, "
            f"{volumes['limited']} of {len(err)} | {first:.4f} +- {half:.4f} | {fem_phi:.4f} +- {fem_u:.4f} | "
            f"{fem_phi - phi_d:+.4f} +- {math.hypot(u_d, fem_u):.4f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="run directories")
    a = ap.parse_args(argv)
    try:
        rows = [row(d) for d in a.runs]
    except (HandoverInputError, KeyError, OSError) as e:
        print(f"fem-app: error: {e}", file=sys.stderr)
        return 2
    print(HEADER)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
