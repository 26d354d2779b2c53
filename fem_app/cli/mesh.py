"""``fem-app mesh PACKING.csv -o meshes/NAME.msh``: the multi-body tetrahedral mesh of a packing.

Every flag maps to a key of the ``[mesh]`` table (:class:`fem_app.mesh.config.MeshConfig`):
values given on the command line override the ``--config`` file, which overrides
the defaults. Writes NAME.msh, NAME.json (sidecar) and, unless ``--no-xdmf``,
NAME.xdmf + NAME.h5. Runs serial or under ``mpirun -n P`` (only rank 0 prints).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import config as _config

STAGES = ("pack", "afm", "mesh", "compress", "study")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "mesh",
        help="tetrahedral multi-body mesh of a packing (gmsh .msh + XDMF)",
        description="Mesh every particle of a packing as its own tagged body (tag = particle id).",
    )
    p.add_argument("packing", metavar="PACKING.csv", help="packing file written by 'fem-app pack'")
    p.add_argument("-o", "--output", metavar="NAME.msh",
                   help="output mesh (default meshes/<packing name>.msh); NAME.json and NAME.xdmf go next to it")
    p.add_argument("--config", metavar="FILE.toml", help="configuration file; its [mesh] table is used")
    p.add_argument("--element-size", type=float, metavar="H",
                   help="element size relative to each particle's smallest semi-axis (default 0.5: ~300 tets)")
    p.add_argument("--shape-tolerance", type=float, metavar="TOL",
                   help="particles whose shapes agree within TOL share one reference mesh (default 0.05)")
    p.add_argument("--algorithm", choices=("delaunay", "hxt"), help="gmsh 3D algorithm (default delaunay)")
    p.add_argument("--grading", choices=("none", "contacts"),
                   help="'contacts': refine each particle towards its wall/neighbour contacts (default none)")
    p.add_argument("--grading-size", type=float, metavar="HMIN", help="element size at contacts, relative")
    p.add_argument("--grading-radius", type=float, metavar="R",
                   help="distance over which the size grows back to H, relative")
    p.add_argument("--contact-gap", type=float, metavar="G",
                   help="surfaces closer than this scale factor (1 + G) count as contacts")
    p.add_argument("--shell-element-size", type=float, metavar="HS", help="element size in coatings, relative")
    p.add_argument("--overlap-tolerance", type=float, metavar="EPS",
                   help="overlaps/wall crossings below this relative amount are accepted as touching")
    p.add_argument("--xdmf", action=argparse.BooleanOptionalAction, default=None,
                   help="also write NAME.xdmf + NAME.h5 for ParaView (default yes)")
    p.set_defaults(func=run)


def resolve_config(args):
    """The MeshConfig from defaults, the --config file's [mesh] table and the flags, in that order."""
    from ..mesh.config import MeshConfig

    cfg = MeshConfig()
    if args.config:
        data = _config.load_toml(args.config)
        cfg = _config.from_mapping(MeshConfig, _config.section(data, "mesh", STAGES), "mesh")
    return _config.override(
        cfg, "mesh", element_size=args.element_size, shape_tolerance=args.shape_tolerance,
        algorithm=args.algorithm, grading=args.grading, grading_size=args.grading_size,
        grading_radius=args.grading_radius, contact_gap=args.contact_gap,
        shell_element_size=args.shell_element_size, overlap_tolerance=args.overlap_tolerance, xdmf=args.xdmf,
    )


def run(args) -> int:
    from mpi4py import MPI

    from ..errors import ConfigError
    from ..pack.packing import read_packing

    comm = MPI.COMM_WORLD
    cfg = resolve_config(args)
    output = Path(args.output) if args.output else Path("meshes") / (Path(args.packing).stem + ".msh")
    if output.suffix != ".msh":
        raise ConfigError(f"output '{output}' must end in .msh")
    packing = read_packing(args.packing)

    from ..mesh.pipeline import mesh_packing

    s = mesh_packing(packing, output, cfg, comm, source=str(args.packing))
    if comm.rank == 0:
        q, v, t = s["quality"], s["volume_error"], s["timings"]
        n = s["count"]
        print(f"{output}: {n} particles, {s['cells']} tets ({s['cells'] / n:.0f}/particle), "
              f"{s['nodes']} nodes ({s['nodes'] / n:.0f}/particle), {s['reference_meshes']} reference mesh(es)")
        print(f"  quality: dihedral angles {q['min_dihedral_deg']:.1f}-{q['max_dihedral_deg']:.1f} deg, "
              f"min volume {q['min_volume']:.3g}; particle volume error vs 4/3 pi abc "
              f"{100 * v['min']:.2f}% to {100 * v['max']:.2f}%")
        print(f"  time {sum(t.values()):.2f} s; files {output.name}, {output.with_suffix('.json').name}"
              + (f", {output.with_suffix('.xdmf').name} (+ .h5)" if cfg.xdmf else ""))
    return 0
