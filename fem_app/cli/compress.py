"""``fem-app compress MESH --config run.toml -o results/NAME``: quasi-static compression.

Every key of the ``[compress]`` table (:class:`fem_app.compress.config.CompressConfig`)
has a flag (``--friction F``, ``--youngs-modulus E``, ``--poisson-ratio NU``,
``--plate-travel D`` or ``--final-volume-fraction VF``, ``--steps N``, ...); flags
override the config file, which overrides the defaults. ``--resume`` continues a
stopped or killed run from its last checkpoint. Runs serial or under ``mpirun -n P``
(only rank 0 prints and writes the small files).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import CONFIG_TABLES
from ._config_flags import add_config_flags, config_from_args


HELP = {
    "material": "constitutive law: compressible Neo-Hookean or Saint Venant-Kirchhoff",
    "youngs_modulus": "Young's modulus E of the particles (cores), in the stress unit of the run",
    "poisson_ratio": "Poisson's ratio nu of the particles (cores), in (-1, 0.5)",
    "shell_youngs_modulus": "Young's modulus of the coatings, stress unit as E (default: the core value)",
    "shell_poisson_ratio": "Poisson's ratio of the coatings (default: the core value)",
    "degree": "polynomial degree of the displacement (1 or 2)",
    "plate_travel": "total downward plate displacement D, in the length unit of the mesh",
    "final_volume_fraction": "move the plate until the initial true particle volume / (Lx Ly H) reaches VF",
    "plate_shear": "total tangential plate displacement SX SY, length unit of the mesh (shear tests)",
    "friction": "Coulomb coefficient f of particles against the bottom, plate and walls (0: frictionless)",
    "side_wall_friction": "Coulomb coefficient on the side walls (default: --friction)",
    "plate_friction": "Coulomb coefficient on the plate (default: --friction)",
    "nitsche_gamma0": "Nitsche parameter gamma = gamma0 E / h (dimensionless)",
    "nitsche_theta": "Nitsche variant: 1 symmetric, 0 incomplete, -1 skew-symmetric",
    "contact_quadrature_degree": "quadrature degree on the contact surfaces",
    "particle_contact": "contact between particles (default: on when the mesh holds more than one particle)",
    "particle_friction": "Coulomb coefficient between particles (default: --friction)",
    "particle_gamma0": "Nitsche gamma0 of particle pairs (default: --nitsche-gamma0)",
    "contact_margin": "particle contact search radius in cell diameters",
    "contact_max_passes": "outer passes (search, solve) per load step for large sliding",
    "contact_search_tol": "contact projections are settled when they move less than this x the smallest cell",
    "contact_search_skin": "keep the contact candidate lists while no two bodies approach each other by more than 0.9 of this x the smallest cell (0: full searches)",
    "contact_pass_rtol": "stop the outer passes once a pass starts below this x the step's first Newton residual",
    "contact_pass_iterations": "Newton iterations of each pass after the first at most (0: no limit)",
    "contact_first_pass_factor": "solve the first pass of a step to this x --contact-pass-rtol x its first Newton residual",
    "contact_first_pass_iterations": "Newton iterations of the first pass at most (0: no limit; 1: search after every iteration)",
    "regularisation": "alpha of the floating-body stabilisation drag c = alpha E / L^2 (dimensionless; docs/stabilisation.md)",
    "stabilisation_passes": "anchors of the drag per load step at most: proximal-point passes re-centre it on the last iterate (1: anchored at the last step)",
    "stabilisation_shrink": "multiply the drag coefficient by this after a proximal pass that did not halve the net drag (1: fixed coefficient)",
    "stabilisation_floor": "the drag coefficient stays at least this x the step's first-pass coefficient",
    "stabilisation_max_passes": "proximal passes go on past --stabilisation-passes while each halves the net drag, up to this many",
    "stabilisation_tol": "stop the proximal passes when the net drag per particle, summed, is below this x the plate/bottom force",
    "steps": "initial number of load steps (the step size then adapts)",
    "min_step": "stop when the step (fraction of the total plate motion) falls below this",
    "max_step": "largest load step (fraction of the total plate motion)",
    "grow_factor": "step growth after an easy step",
    "easy_iterations": "a step needing at most this many Newton iterations is easy",
    "linear_solver": "auto (particles with particle contact, else gamg), gamg (Krylov + AMG with rigid-body modes), mumps (direct LU) or particles (GMRES, per-particle two-level preconditioner)",
    "factor_reuse": "with mumps: keep an LU factorisation over Newton iterations as GMRES preconditioner",
    "line_search": "SNES line search: auto, l2, bt (backtracking; 10x fewer failed, cycling Newton solves on the 50-particle benchmark bed), basic or cp",
    "snes_rtol": "Newton relative residual tolerance",
    "snes_atol": "Newton absolute residual tolerance, in units of E L^2",
    "snes_max_it": "Newton iterations before the step is cut",
    "snes_stagnation": "stop a Newton solve after this many iterations without halving the best residual (0: never)",
    "petsc_options": "extra PETSc options 'name value' (without '-'), e.g. 'ksp_type gmres'",
    "fields_every": "write fields.xdmf every N steps (and the last)",
    "checkpoint_every": "write the checkpoint every N steps (and the last)",
}


UNITS = ("Units: fem-app has none of its own; use one consistent set throughout (e.g. lengths in mm and moduli "
         "in MPa, so forces come out in N and stresses in MPa). Lengths are in the unit of the mesh's box; "
         "friction coefficients, Poisson's ratios and the relative tolerances are dimensionless.")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "compress",
        help="quasi-static compression of a meshed packing between the container and the plate",
        description="Finite-strain compression of every particle of a mesh against the rigid container walls "
        "and a rigid plate moving down (Nitsche contact with Coulomb friction, PETSc SNES, adaptive load steps). "
        + UNITS,
    )
    p.add_argument("mesh", metavar="MESH", help="mesh written by 'fem-app mesh' (NAME.msh or NAME.xdmf + NAME.json)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="results directory")
    p.add_argument("--config", type=Path, metavar="FILE.toml", help="configuration file; its [compress] table is used")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in DIR from its last checkpoint (refused if a setting other than step "
                        "control, solver choice or output cadence differs from the checkpoint's)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run in DIR (by default an existing run or a non-empty DIR is refused)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on the terminal (the log is still written)")
    add_config_flags(p, _config_class(), _helps_with_auto(), {"plate_shear": ("SX", "SY"), "petsc_options": "OPTION"})
    p.set_defaults(func=run)


def _helps_with_auto() -> dict[str, str]:
    """HELP with the two values of every "auto" key (docs/compress.md, "Defaults")."""
    from ..compress.config import AUTO_VALUES

    helps = dict(HELP)
    for key, (single, bed) in AUTO_VALUES.items():
        if "auto (" in helps[key]:
            continue  # the help explains auto itself
        helps[key] += f" [auto: {bed:g} with particle contact, else {single:g}]" if not isinstance(single, str) \
            else f" (auto: {bed} with particle contact, else {single})"
    return helps


def _config_class():
    from ..compress.config import CompressConfig

    return CompressConfig


def check_mesh_input(path: Path) -> None:
    """The mesh file, its sidecar and (for XDMF) its HDF5 file exist as files (InputFileError)."""
    from ..errors import InputFileError
    from ..formats.mesh_sidecar import sidecar_path

    hint = "create it with 'fem-app mesh PACKING.csv -o NAME.msh'"
    needed = [path, sidecar_path(path)] + ([path.with_suffix(".h5")] if path.suffix == ".xdmf" else [])
    for p in needed:
        if p.is_dir():
            raise InputFileError(f"mesh file '{p}' is a directory, expected a file; {hint}")
        if not p.is_file():
            what = {".json": "mesh sidecar", ".h5": "HDF5 data file of the XDMF mesh"}.get(p.suffix, "mesh file")
            raise InputFileError(f"{what} '{p}' not found; {hint}")


def run(args: argparse.Namespace) -> int:
    from ..compress.runner import run_compression
    from ..mesh.io import load_mesh

    cfg = config_from_args(_config_class(), "compress", args, CONFIG_TABLES)
    if cfg.plate_travel is None and cfg.final_volume_fraction is None:
        from ..errors import ConfigError

        raise ConfigError("no plate motion: give --plate-travel D or --final-volume-fraction VF (or set it in [compress])")
    from mpi4py import MPI

    from ..compress.checkpoint import NAME, check_resume_config, prepare_results_dir
    from ..compress.solver_options import check_petsc_options
    from ..errors import InputFileError
    from ..formats.mesh_sidecar import sidecar_path

    comm = MPI.COMM_WORLD
    check_mesh_input(Path(args.mesh))
    prepare_results_dir(args.output, args.resume, args.overwrite, comm,
                        inputs=(args.mesh, sidecar_path(Path(args.mesh)), args.config))
    if args.resume:
        if not (args.output / NAME).is_file():
            raise InputFileError(f"cannot resume: no {NAME} in '{args.output}'; run without --resume")
        check_resume_config(args.output, cfg)
    check_petsc_options(cfg, comm.size)
    loaded = load_mesh(args.mesh)
    run_compression(
        loaded.mesh,
        loaded.cell_tags,
        loaded.facet_tags,
        loaded.box,
        cfg,
        args.output,
        resume=args.resume,
        shell_offset=loaded.shell_offset,
        progress=not args.quiet,
        true_volumes=loaded.true_volumes,
    )
    return 0
