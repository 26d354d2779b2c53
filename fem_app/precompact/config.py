"""The ``[precompact]`` table: :class:`PrecompactConfig`.

Every key is also a ``fem-app precompact`` flag (``strain_increment`` <->
``--strain-increment``).

Friction. The Coulomb coefficients are the keys of ``[compress]``: ``friction``
(particle-particle and bottom), ``side_wall_friction`` (x and y walls, default
``friction``) and ``plate_friction`` (default ``friction``), so one TOML file drives both
stages. ``fem-app precompact --config FILE`` reads them from the ``[compress]`` table of
FILE; the same keys in ``[precompact]`` or the flags ``--friction``,
``--side-wall-friction``, ``--plate-friction`` override them (precedence: flag, then
``[precompact]``, then ``[compress]``, then frictionless). :func:`resolve_friction`
does this merge.

Units. Particle density ``density`` and normal stiffness ``normal_stiffness`` fix the
units of mass and force; in the rigid-particle (quasi-static) limit the results depend
only on the dimensionless pressure ``p* = p d / k_n`` (``d`` the mean volume-equivalent
diameter), which is about the mean overlap over ``d``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal, Mapping

from ..config import require


@dataclasses.dataclass(frozen=True)
class PrecompactConfig:
    # stopping: until jammed (plus past_jamming in volume fraction) or to final_volume_fraction
    until: Literal["jammed", "volume_fraction"] | None = None  # None: volume_fraction if given, else jammed
    final_volume_fraction: float | None = None
    past_jamming: float = 0.001
    # friction (see the module docstring: defaults from [compress])
    friction: float | None = None
    side_wall_friction: float | None = None
    plate_friction: float | None = None
    rolling_friction: float = 0.0
    # contact law and integrator
    density: float = 1.0
    normal_stiffness: float = 1.0
    stiffness_ratio: float = 0.5  # k_t / k_n
    restitution: float = 0.5  # normal dashpot
    local_damping: float = 0.0  # Cundall's local non-viscous damping alpha
    minimiser: Literal["fire", "damped"] = "fire"  # relaxation: FIRE velocity rules, or damped dynamics only
    viscous_damping: float = 0.0  # background viscous damping ratio (1: critical for one contact)
    time_step_factor: float = 0.1  # dt = factor sqrt(m_min / k_n)
    # compress-and-relax protocol: "plate" (the paper's: the plate moves, heights remapped, loaded =
    # bottom pressure) or "isotropic" (the literature's: all six walls move, all coordinates remapped,
    # loaded = mean pressure on the six walls); see .protocol
    protocol: Literal["plate", "isotropic"] = "plate"
    # rate parameters (docs/results.md, "Rate check", 500 ellipsoids): from twice these values to these
    # phi_J moves by +0.002 at mu 0.1-0.3 and +0.005-0.010 at mu 0, 0.5, 1 (5 seeds); from these to half of
    # them by +0.001 at mu 0.5 and -0.0004 / +0.0071 at mu 1 (the two seeds that had moved most)
    strain_increment: float = 5.0e-4  # volume strain per increment near and after jamming
    max_strain_increment: float = 0.02  # while the bed is not loaded
    growth: float = 1.5  # increment growth factor after an unloaded relaxed state
    relax_tolerance: float = 5.0e-3  # relaxed when mean |net force| / mean contact force is below this
    max_relax_steps: int = 100000  # a safety cap: relaxations end free, balanced or at rest (cap ends are counted)
    # at rest (relaxed although unbalanced): the displacements over successive windows of rest_window steps,
    # extrapolated geometrically, bound the motion still to come below rest_tolerance x half the noise overlap
    rest_window: int = 1000
    rest_tolerance: float = 0.5
    check_every: int = 25  # time steps between relaxation checks
    load_threshold: float = 1.0e-5  # loaded bottom: p_bottom d / k_n above this
    overlap_limit: float = 0.0025  # stop before an overlap exceeds this fraction of the smallest semi-axis
    max_increments: int = 100000
    rate_check: bool = False  # repeat with halved strain_increment and relax_tolerance, report the difference
    core_margin: float = 2.0  # core region for the core volume fraction: this many mean diameters from every wall
    # handover and outputs
    gap: float = 1.0e-3  # the pack stage's gap: particles scaled by 1 + gap do not overlap
    frames_every: int = 20  # increments between ParaView frames (0: none)
    checkpoint_seconds: float = 30.0

    def validate(self) -> None:
        s = "precompact"
        if self.until == "volume_fraction":
            require(self.final_volume_fraction is not None, f"{s}.until",
                    "'volume_fraction' needs final_volume_fraction (--final-volume-fraction X)")
        if self.until == "jammed":
            require(self.final_volume_fraction is None, f"{s}.until",
                    "give either until = 'jammed' or final_volume_fraction, not both")
        if self.final_volume_fraction is not None:
            require(0 < self.final_volume_fraction < 1, f"{s}.final_volume_fraction", "must lie in (0, 1)")
        require(self.past_jamming >= 0, f"{s}.past_jamming", "must be >= 0 (volume fraction past jamming)")
        for key in ("friction", "side_wall_friction", "plate_friction"):
            val = getattr(self, key)
            require(val is None or val >= 0, f"{s}.{key}", "must be >= 0 (0 = frictionless)")
        require(self.rolling_friction >= 0, f"{s}.rolling_friction", "must be >= 0")
        require(self.density > 0, f"{s}.density", "must be > 0")
        require(self.normal_stiffness > 0, f"{s}.normal_stiffness", "must be > 0")
        require(self.stiffness_ratio > 0, f"{s}.stiffness_ratio", "must be > 0")
        require(0 < self.restitution <= 1, f"{s}.restitution", "must lie in (0, 1]")
        require(0 <= self.local_damping < 1, f"{s}.local_damping", "must lie in [0, 1)")
        require(self.viscous_damping >= 0, f"{s}.viscous_damping", "must be >= 0")
        require(0 < self.time_step_factor <= 0.5, f"{s}.time_step_factor", "must lie in (0, 0.5]")
        require(0 < self.strain_increment <= self.max_strain_increment < 0.5, f"{s}.strain_increment",
                "need 0 < strain_increment <= max_strain_increment < 0.5")
        require(self.protocol in ("plate", "isotropic"), f"{s}.protocol",
                f"must be 'plate' or 'isotropic', got {self.protocol!r}")
        require(self.core_margin >= 0, f"{s}.core_margin", "must be >= 0 (mean diameters from every wall)")
        require(self.growth >= 1, f"{s}.growth", "must be >= 1")
        require(self.relax_tolerance > 0, f"{s}.relax_tolerance", "must be > 0")
        require(self.max_relax_steps >= 1, f"{s}.max_relax_steps", "must be >= 1")
        require(self.rest_window >= 1, f"{s}.rest_window", "must be >= 1 (time steps)")
        require(self.rest_tolerance >= 0, f"{s}.rest_tolerance", "must be >= 0 (0: no rest test)")
        require(self.check_every >= 1, f"{s}.check_every", "must be >= 1")
        require(self.load_threshold > 0, f"{s}.load_threshold", "must be > 0")
        require(0 < self.overlap_limit < 0.1, f"{s}.overlap_limit", "must lie in (0, 0.1)")
        require(self.max_increments >= 1, f"{s}.max_increments", "must be >= 1")
        require(0 <= self.gap < 0.5, f"{s}.gap", "must lie in [0, 0.5)")
        require(self.frames_every >= 0, f"{s}.frames_every", "must be >= 0 (0: no frames)")
        require(self.checkpoint_seconds > 0, f"{s}.checkpoint_seconds", "must be > 0")

    @property
    def mode(self) -> str:
        """'volume_fraction' or 'jammed' (the resolved ``until``)."""
        if self.until is not None:
            return self.until
        return "volume_fraction" if self.final_volume_fraction is not None else "jammed"


def resolve_friction(cfg: PrecompactConfig, compress_table: Mapping[str, Any] | None) -> PrecompactConfig:
    """Fill friction keys left unset from a ``[compress]`` table (module docstring); 0 if absent there too.

    Returns a config with ``friction``, ``side_wall_friction`` and ``plate_friction`` all set.
    """
    from ..config import from_mapping
    from ..compress.config import CompressConfig

    comp = from_mapping(CompressConfig, compress_table or {}, "compress")
    friction = comp.friction if cfg.friction is None else cfg.friction
    side = cfg.side_wall_friction
    if side is None:
        side = comp.side_wall_friction if comp.side_wall_friction is not None else friction
    plate = cfg.plate_friction
    if plate is None:
        plate = comp.plate_friction if comp.plate_friction is not None else friction
    return dataclasses.replace(cfg, friction=friction, side_wall_friction=side, plate_friction=plate)
