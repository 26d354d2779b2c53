"""Proximal stabilisation on small unstable beds (docs/stabilisation.md, "Measurements").

Cases (f = 0.1 on particles, bottom and plate, frictionless side walls, MUMPS, serial):

* ``stack``: two spheres of radius 0.25 stacked in a 0.70 x 0.70 x 1.05 box, the upper one
  offset by ``--offset`` in x (a column that buckles: the top sphere slides off), plate
  travel 0.1, 10 nominal steps;
* ``wedge``: the three-sphere wedge of tests/test_packed_box.py (the lower spheres slide
  apart against bottom friction until the side walls), plate travel 0.15, 20 nominal steps.

Prints, per step, volume fraction, plate and bottom force, stabilisation force, the
stabilisation / strain energy ratio, anchors and Newton iterations, then the totals::

    .venv/bin/python bench/bench_stabilisation_small.py stack --alpha 1e-2 --shrink 1 --max-passes 8
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from support import simple_meshes  # noqa: E402

from fem_app.compress.config import CompressConfig  # noqa: E402
from fem_app.compress.runner import run_compression  # noqa: E402
from fem_app.formats.history import HISTORY_COLUMNS, read_rows  # noqa: E402


def case(name: str, offset: float):
    if name == "stack":
        return [(0.35, 0.35, 0.26), (0.35 + offset, 0.35, 0.78)], (0.70, 0.70, 1.05), 0.1, 10
    return [(0.26, 0.26, 0.26), (0.78, 0.26, 0.26), (0.52, 0.26, 0.73)], (1.04, 0.52, 1.0), 0.15, 20


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=("stack", "wedge"))
    ap.add_argument("--alpha", type=float, default=1e-2)
    ap.add_argument("--shrink", type=float, default=CompressConfig.stabilisation_shrink)
    ap.add_argument("--max-passes", type=int, default=CompressConfig.stabilisation_max_passes)
    ap.add_argument("--element-size", type=float, default=0.15)
    ap.add_argument("--offset", type=float, default=0.03)
    ap.add_argument("--output", type=Path, default=Path("/tmp/fem_app_bench_stab_small"))
    args = ap.parse_args()
    centres, box, travel, steps = case(args.case, args.offset)
    cfg = CompressConfig(plate_travel=travel, friction=0.1, side_wall_friction=0.0, steps=steps,
                         linear_solver="mumps", regularisation=args.alpha, stabilisation_shrink=args.shrink,
                         stabilisation_max_passes=args.max_passes)
    msh, ct, ft = simple_meshes.spheres(MPI.COMM_SELF, centres, 0.25, args.element_size)
    try:
        s = run_compression(msh, ct, ft, box, cfg, args.output, progress=False)
        status = s["status"]
    except Exception as exc:  # StepTooSmall: the history up to the last converged step stands
        status = f"stopped: {exc}"
    h = {k: np.array([r[k] for r in read_rows(args.output / "history.csv")]) for k in HISTORY_COLUMNS}
    print(f"{args.case}: alpha {args.alpha:g}, shrink {args.shrink:g}, max passes {args.max_passes}: {status}")
    for r in range(1, len(h["step"])):
        print(f"  {int(h['step'][r]):3d} vf {h['volume_fraction'][r]:.4f} plate {h['plate_force'][r]:.4e} "
              f"bottom {h['bottom_force'][r]:.4e} f_s,z {h['stabilisation_force_z'][r]:+.2e} "
              f"ratio {h['stabilisation_ratio'][r]:.3g} anchors {int(h['stabilisation_passes'][r])} "
              f"Newton {int(h['newton_iterations'][r])}")
    print(f"steps {len(h['step']) - 1}, Newton {int(h['newton_iterations'].sum())}, final plate / bottom "
          f"{h['plate_force'][-1]:.4g} / {h['bottom_force'][-1]:.4g}, stabilisation / strain energy "
          f"{h['stabilisation_ratio'][-1]:.3g}")


if __name__ == "__main__":
    main()
