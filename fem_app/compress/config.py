"""The ``[compress]`` table of a run configuration: :class:`CompressConfig`.

Every field is a TOML key of ``[compress]``; command-line flags of
``fem-app compress`` override them one to one (see :mod:`fem_app.cli.compress`).
Defaults follow Table 3 of the paper (E = 1e3) with nu = 0.3.

The keys of :data:`AUTO_VALUES` (stabilisation, load stepping, contact passes, Newton) default
to "auto" (``None``, or ``"auto"`` for the string keys): :func:`resolve_auto` makes them concrete
for the problem at hand, one set of values for beds (particle contact on) and one for single
bodies (docs/compress.md, "Defaults"). A run records the resolved values (summary.json,
checkpoint).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from ..config import require


@dataclasses.dataclass(frozen=True)
class CompressConfig:
    # material (E, nu of particle cores; shells fall back to the core values)
    material: Literal["neo_hookean", "svk"] = "neo_hookean"
    youngs_modulus: float = 1.0e3
    poisson_ratio: float = 0.3
    shell_youngs_modulus: float | None = None
    shell_poisson_ratio: float | None = None
    degree: int = 1
    # plate motion: exactly one of plate_travel / final_volume_fraction
    plate_travel: float | None = None
    final_volume_fraction: float | None = None  # initial true particle volume / (Lx Ly H_final)
    plate_shear: tuple[float, float] = (0.0, 0.0)
    # contact with the rigid walls and plate (Nitsche, Coulomb)
    friction: float = 0.0
    side_wall_friction: float | None = None
    plate_friction: float | None = None
    nitsche_gamma0: float = 10.0
    nitsche_theta: int = 0
    contact_quadrature_degree: int = 4
    # particle-particle contact (fem_app.compress.contact): on by default for more than one particle
    particle_contact: bool | None = None
    particle_friction: float | None = None  # default: friction
    particle_gamma0: float | None = None  # Nitsche gamma0 of particle pairs (default: nitsche_gamma0)
    contact_margin: float = 0.5  # search radius in cell diameters
    contact_max_passes: int | None = None  # outer search/solve passes per load step (None: auto)
    contact_search_tol: float = 1.0e-3  # projections settled when they move less than this x min cell size
    contact_search_skin: float = 0.5  # candidate lists kept while nothing approached by > 0.9 of this x min cell size
    contact_pass_rtol: float | None = None  # stop passes once a pass starts below this x the step's first residual
    contact_pass_iterations: int | None = None  # Newton iterations per pass after the first at most (0: no limit)
    contact_first_pass_factor: float | None = None  # the first pass's Newton stops at this x contact_pass_rtol x R0 (None: auto)
    contact_first_pass_iterations: int = 0  # Newton iterations of the first pass at most (0: no limit; 1: search every iteration)
    # floating-body stabilisation: drag c (u - w), c = alpha E / L^2 (docs/stabilisation.md)
    regularisation: float | None = None  # alpha (None: auto, 1e-2 for beds, 1e-4 for single bodies)
    stabilisation_passes: int = 8  # anchors of the drag per load step at most (proximal-point passes; 1: w = u_prev)
    stabilisation_shrink: float = 1.0  # drag coefficient x this after a pass that did not halve the net drag (1: fixed)
    stabilisation_floor: float = 0.0625  # the coefficient stays >= this x the step's first-pass coefficient
    stabilisation_max_passes: int = 8  # passes go on past stabilisation_passes while each halves the net drag, up to this
    stabilisation_tol: float = 1.0e-3  # passes stop at net drag <= this x max(plate, bottom force)
    # load stepping (fractions of the total plate motion)
    steps: int | None = None  # initial number of steps (None: auto)
    min_step: float = 1.0e-4
    max_step: float | None = None  # (None: auto)
    grow_factor: float | None = None  # (None: auto)
    easy_iterations: int | None = None  # (None: auto)
    # nonlinear / linear solver
    linear_solver: Literal["auto", "gamg", "mumps", "particles"] = "auto"  # auto: particles for beds, else gamg
    factor_reuse: bool = False  # mumps/LU: keep a factorisation over Newton iterations (GMRES on it)
    line_search: Literal["auto", "l2", "bt", "basic", "cp"] = "auto"  # SNES line search (auto: bt for beds, else l2)
    snes_rtol: float | None = None  # (None: auto)
    snes_atol: float = 1.0e-10
    snes_max_it: int = 25
    snes_stagnation: int = 8  # give up when this many iterations did not halve the best residual (0: never)
    petsc_options: tuple[str, ...] = ()
    # outputs
    fields_every: int = 1
    checkpoint_every: int = 1

    def validate(self) -> None:
        s = "compress"
        require(self.youngs_modulus > 0, f"{s}.youngs_modulus", "must be > 0")
        require(-1.0 < self.poisson_ratio < 0.5, f"{s}.poisson_ratio", "must lie in (-1, 0.5)")
        if self.shell_youngs_modulus is not None:
            require(self.shell_youngs_modulus > 0, f"{s}.shell_youngs_modulus", "must be > 0")
        if self.shell_poisson_ratio is not None:
            require(-1.0 < self.shell_poisson_ratio < 0.5, f"{s}.shell_poisson_ratio", "must lie in (-1, 0.5)")
        require(self.degree in (1, 2), f"{s}.degree", "must be 1 or 2")
        require(
            self.plate_travel is None or self.final_volume_fraction is None,
            f"{s}.plate_travel",
            "give either plate_travel or final_volume_fraction, not both",
        )
        if self.plate_travel is not None:
            require(self.plate_travel >= 0, f"{s}.plate_travel", "must be >= 0 (downward plate motion)")
        if self.final_volume_fraction is not None:
            require(0 < self.final_volume_fraction < 1, f"{s}.final_volume_fraction", "must lie in (0, 1)")
        require(self.friction >= 0, f"{s}.friction", "must be >= 0 (0 = frictionless)")
        for key, val in (("side_wall_friction", self.side_wall_friction), ("plate_friction", self.plate_friction)):
            require(val is None or val >= 0, f"{s}.{key}", "must be >= 0")
        require(self.nitsche_gamma0 > 0, f"{s}.nitsche_gamma0", "must be > 0")
        require(self.nitsche_theta in (-1, 0, 1), f"{s}.nitsche_theta", "must be -1, 0 or 1")
        require(self.contact_quadrature_degree >= 1, f"{s}.contact_quadrature_degree", "must be >= 1")
        if self.particle_friction is not None:
            require(self.particle_friction >= 0, f"{s}.particle_friction", "must be >= 0 (0 = frictionless)")
        if self.particle_gamma0 is not None:
            require(self.particle_gamma0 > 0, f"{s}.particle_gamma0", "must be > 0")
        require(self.contact_margin > 0, f"{s}.contact_margin", "must be > 0")
        # keys left "auto" (None) are checked once resolved: resolve_auto gives valid values
        require(self.contact_max_passes is None or self.contact_max_passes >= 1, f"{s}.contact_max_passes",
                "must be >= 1")
        require(self.contact_search_tol > 0, f"{s}.contact_search_tol", "must be > 0")
        require(self.contact_search_skin >= 0, f"{s}.contact_search_skin", "must be >= 0 (0: a full search every time)")
        require(self.contact_pass_iterations is None or self.contact_pass_iterations >= 0,
                f"{s}.contact_pass_iterations", "must be >= 0 (0: no limit)")
        require(self.contact_pass_rtol is None or self.contact_pass_rtol >= 0, f"{s}.contact_pass_rtol",
                "must be >= 0 (0: only the search decides)")
        require(self.contact_first_pass_factor is None or self.contact_first_pass_factor > 0,
                f"{s}.contact_first_pass_factor",
                "must be > 0 (1: the first pass to contact_pass_rtol x R0)")
        require(self.contact_first_pass_iterations >= 0, f"{s}.contact_first_pass_iterations",
                "must be >= 0 (0: no limit)")
        require(self.regularisation is None or self.regularisation >= 0, f"{s}.regularisation", "must be >= 0")
        require(self.stabilisation_passes >= 1, f"{s}.stabilisation_passes", "must be >= 1 (1: no re-centring)")
        require(self.stabilisation_tol > 0, f"{s}.stabilisation_tol", "must be > 0")
        require(0 < self.stabilisation_shrink <= 1, f"{s}.stabilisation_shrink", "must lie in (0, 1] (1: fixed coefficient)")
        require(0 < self.stabilisation_floor <= 1, f"{s}.stabilisation_floor", "must lie in (0, 1]")
        require(self.stabilisation_max_passes >= 1, f"{s}.stabilisation_max_passes",
                "must be >= 1 (at most stabilisation_passes: no passes beyond those)")
        require(self.steps is None or self.steps >= 1, f"{s}.steps", "must be >= 1")
        max_step = 1.0 if self.max_step is None else self.max_step
        require(0 < self.min_step <= max_step <= 1, f"{s}.min_step", "need 0 < min_step <= max_step <= 1")
        require(self.grow_factor is None or self.grow_factor >= 1, f"{s}.grow_factor", "must be >= 1")
        require(self.easy_iterations is None or self.easy_iterations >= 0, f"{s}.easy_iterations", "must be >= 0")
        require(not self.factor_reuse or self.linear_solver == "mumps", f"{s}.factor_reuse",
                "keeps LU factorisations: set linear_solver = \"mumps\" or factor_reuse = false")
        require(self.snes_max_it >= 1, f"{s}.snes_max_it", "must be >= 1")
        require(self.snes_stagnation >= 0, f"{s}.snes_stagnation", "must be >= 0 (0 disables the test)")
        require(self.snes_rtol is None or self.snes_rtol > 0, f"{s}.snes_rtol", "must be > 0")
        require(self.snes_atol > 0, f"{s}.snes_atol", "must be > 0")
        for opt in self.petsc_options:
            require(
                len(opt.split()) in (1, 2) and not opt.startswith("-"),
                f"{s}.petsc_options",
                f"'{opt}': each entry is 'name value' or 'name' without the leading '-'",
            )
        require(self.fields_every >= 1, f"{s}.fields_every", "must be >= 1")
        require(self.checkpoint_every >= 1, f"{s}.checkpoint_every", "must be >= 1")

    @property
    def pair_friction(self) -> float:
        """Coulomb coefficient between particles."""
        return self.friction if self.particle_friction is None else self.particle_friction

    @property
    def wall_friction(self) -> float:
        """Friction coefficient of the side walls x = 0, Lx, y = 0, Ly."""
        return self.friction if self.side_wall_friction is None else self.side_wall_friction


# The values "auto" keys take (docs/compress.md, "Defaults"): (single body, bed). A bed is a run
# with particle contact (on by default for more than one particle). The single-body values keep
# the analytic single-body tests (patch, Hertz, von Mises convergence) on their paths; the bed
# values are those of the benchmarks (bench/README.md): with the single-body ones a 24-particle
# bed stops at min_step before jamming.
AUTO_VALUES: dict[str, tuple] = {
    "regularisation": (1.0e-4, 1.0e-2),  # alpha: Newton needs the drag while particles rearrange
    "steps": (20, 40),  # nominal step 1/steps: the drag's scale s = (1 / steps) / dt (eq. S2)
    "max_step": (0.2, 0.0125),  # beds: larger steps ended on another branch (+8 % force, 50 particles)
    "grow_factor": (1.5, 2.0),
    "easy_iterations": (5, 8),
    "line_search": ("l2", "bt"),  # beds: bt, far fewer failed (cycling) Newton solves than l2
    "linear_solver": ("gamg", "particles"),  # beds: per-particle two-level preconditioner
    "contact_pass_rtol": (1.0e-4, 1.0e-2),
    "contact_pass_iterations": (0, 1),  # beds: one Newton iteration per pass, then search again
    "contact_max_passes": (8, 12),
    # beds: the first pass only to 5e-2 of the step's first residual (the next search and re-centring
    # throw the residual back to 1e-1 to 2e-1 of it past jamming): 0.79x Newton iterations near the
    # onset, 0.95x deep, forces unchanged (bench/README.md, 2026-12-22)
    "contact_first_pass_factor": (0.1, 5.0),
    "snes_rtol": (1.0e-9, 1.0e-8),
}


def is_auto(cfg: CompressConfig, key: str) -> bool:
    """True when ``key`` of ``cfg`` is left to :func:`resolve_auto`."""
    return getattr(cfg, key) in (None, "auto")


def resolve_auto(cfg: CompressConfig, bed: bool) -> CompressConfig:
    """``cfg`` with every "auto" key of :data:`AUTO_VALUES` made concrete: the bed value when
    ``bed`` (the run has particle contact), else the single-body value. Explicit values stay."""
    pick = 1 if bed else 0
    values = {k: v[pick] for k, v in AUTO_VALUES.items() if is_auto(cfg, k)}
    if not values:
        return cfg
    resolved = dataclasses.replace(cfg, **values)
    resolved.validate()  # e.g. a min_step above the resolved max_step
    return resolved


def require_resolved(cfg: CompressConfig) -> None:
    """ValueError naming the keys of ``cfg`` still "auto" (a programming error: the problem, the
    solver and the stepping read concrete values; :func:`resolve_auto` gives them)."""
    left = [k for k in AUTO_VALUES if is_auto(cfg, k)]
    if left:
        raise ValueError(f"compress configuration has unresolved auto keys {', '.join(left)}: pass "
                         "fem_app.compress.config.resolve_auto(cfg, bed=...)")
