"""Quasi-static compaction by compress-and-relax increments, and the jamming criterion.

One increment (uniaxial, strain controlled):

1. Affine remap. The plate moves from ``H`` to ``H' = H (1 - de)`` and every particle
   height is scaled with it, ``z <- z H'/H`` (x, y and orientations unchanged): the strain
   is applied uniformly through the column, so no compaction front travels down from the
   plate and the result does not depend on a wave speed (the remap is the uniaxial version
   of the homogeneous compression of the jamming literature, e.g. O'Hern et al., Phys.
   Rev. E 68, 011306, 2003).
2. Relaxation. Damped dynamics (:mod:`.engine`, plate and walls at rest) until one of:
   *free*, no contact force above the noise, ``f_n / (k_n d) < load_threshold`` (the bed is
   not jammed: the overlaps the remap made have been removed); *balanced*, mean |net force|
   (over the particles that touch something, :func:`.observables.unbalanced_force_ratio`) /
   mean contact force below ``relax_tolerance``; *at rest*, the motion still to come cannot
   change a contact force by more than ``rest_tolerance`` x the noise force (below); or the
   step cap ``max_relax_steps``, a safety net whose ends are counted (``relax_end`` 2 in the
   history, ``relaxations_at_cap`` and ``cap_relaxations_deciding_jamming`` in the summary),
   not a stopping rule. Then every velocity is set to zero (quench), so each recorded state
   is at rest and the damping forces, which vanish at rest, hold nothing.

   At rest. ``D_k`` is the largest surface displacement of a particle over the k-th window of
   ``rest_window`` steps, ``max_i |dx_i| + a_i theta_i`` (a_i the largest semi-axis, theta_i
   the rotation angle; :func:`surface_displacement`). If the last three windows decay,
   ``D_(k-2) > D_(k-1) > D_k``, with ``r`` the larger of the two ratios, a geometric decay moves
   every surface point by at most ``R_k = D_k r / (1 - r)`` more (:func:`remaining_motion`).
   A contact's overlap changes by at most twice that, so the state is at rest when
   ``max(D_k, R_k) < rest_tolerance x load_threshold x d / 2``: no contact force can change
   by more than ``rest_tolerance`` x the noise force ``load_threshold k_n d`` that decides
   *free* and *loaded*. A creep at a steady rate (contacts sliding at the Coulomb limit) has
   ``r = 1`` and never passes, however slow; a transient that decays into a steady creep has
   one ratio near 1 and does not pass either. Unbalanced force alone cannot tell these apart:
   near jamming the relaxations decay exponentially with mean |net force| / mean contact force
   of 0.03-0.1 throughout (measured, docs/precompact.md).

The increment ``de`` is adaptive: it grows by ``growth`` after every unloaded state up
to ``max_strain_increment``; a state that comes out loaded after an increment larger than
``strain_increment`` is discarded, the last unloaded state restored, and the bed is
compressed again with ``de = strain_increment``. So every loaded state is approached in
steps of ``strain_increment``, which is the protocol's rate parameter, together with
``relax_tolerance`` and ``rest_tolerance`` (quasi-static
when halving the three changes nothing: ``rate_check``, which also doubles the cap). A
relaxation stopped by the step cap is classified by its pressure like the others, and counted.

Loaded: the bottom pressure of the relaxed state exceeds the noise,
``p_bottom d / k_n > load_threshold`` (d the mean volume-equivalent diameter; an unjammed
bed relaxes to no contact at all, so its bottom pressure is exactly 0).

Jamming volume fraction: the bed first carries a load from plate to bottom that persists
for the rest of the compaction. With ``phi_u`` the last unloaded and ``phi_l`` the first
loaded state of the final loaded run, ``phi_J = (phi_u + phi_l) / 2 +- (phi_l - phi_u) / 2``.
Criterion variants (thresholds 10x lower and higher) give the criterion spread. Cross-check
(reported, not in the spread): the first state of the final run with a non-empty rigid
backbone (rattler fraction < 1). In states that end at the relaxation step cap the contact
network still carries the unrelaxed overlaps, so the backbone can appear well before the
bottom load (see docs/precompact.md, measured).

Isotropic protocol (``protocol = "isotropic"``; the jamming literature's, e.g. O'Hern et al.
2003 in a periodic cell, here in the walled box): the remap scales all three coordinates
and the box about the corner at the origin, ``x <- x (1 - de)^(1/3)``, ``L <- L (1 - de)^(1/3)``
(the six walls move in; ``de`` is the same volume strain as the plate protocol's), and a
state is loaded when the mean pressure on the six walls (:func:`.observables.mean_wall_pressure`)
exceeds the noise, ``p_wall d / k_n > load_threshold``. Everything else (relaxation,
adaptive increment, jamming estimate, stopping) is the same as for the plate.

Stopping: ``until = "jammed"`` stops at the first loaded state with ``phi >= phi_l +
past_jamming``; ``until = "volume_fraction"`` at ``final_volume_fraction`` (the last
increment is cut to hit it). A coarse increment that ends over the overlap limit is redone finely
like a loaded one. Both stop early, before an overlap exceeds ``overlap_limit`` of
the smallest semi-axis (the growth of the largest overlap over the last loaded increment
is extrapolated one increment ahead) (the rigid-particle model no longer holds: hand over to the FEM).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import numpy as np

from . import observables as obs
from .config import PrecompactConfig
from .engine import (LawParams, State, advance, kinetic_energy, quench, rebuild_neighbours, start_fire, stop_fire,
                     update_derived)

HISTORY_COLUMNS = (
    "increment", "step", "plate_height", "volume_fraction", "plate_pressure", "bottom_pressure",
    "side_wall_pressure", "mean_wall_pressure", "coordination_number", "mechanical_coordination_number", "rattler_fraction",
    "kinetic_energy", "unbalanced_force", "max_overlap", "strain_increment", "relax_steps", "relax_end", "loaded",
)
RELAX_ENDS = {"free": 0, "balanced": 1, "cap": 2, "rest": 3}


@dataclasses.dataclass
class ProtocolState:
    """Everything besides the particle State that a resumed compaction needs."""

    increment: int = 0
    de: float = 0.0
    rows: list = dataclasses.field(default_factory=list)
    snapshot: dict | None = None  # last unloaded relaxed state
    jam_snapshot: dict | None = None  # first loaded state of the current loaded run
    done: bool = False
    status: str = "running"
    stop_reason: str = ""


def snapshot(s: State) -> dict:
    """Copies of the arrays that define a state at rest."""
    return {"x": s.x.copy(), "q": s.q.copy(), "box": s.box.copy(), "pairs": s.pairs.copy(),
            "hist": s.hist.copy(), "whist": s.whist.copy(), "steps": s.steps}


def restore(s: State, snap: dict) -> None:
    s.x[:] = snap["x"]
    s.q[:] = snap["q"]
    s.box[:] = snap["box"]
    s.whist[:] = snap["whist"]
    s.pairs = snap["pairs"].copy()
    s.hist = snap["hist"].copy()
    quench(s)
    update_derived(s)
    rebuild_neighbours(s)


def remap(s: State, new_height: float) -> None:
    """Move the plate to new_height and scale every particle height with it (affine)."""
    s.x[:, 2] *= new_height / s.box[2]
    s.box[2] = new_height


def remap_isotropic(s: State, new_volume: float) -> None:
    """Scale the box and every centre about the origin so that the box volume becomes new_volume (affine)."""
    f = (new_volume / float(np.prod(s.box))) ** (1.0 / 3.0)
    s.x *= f
    s.box *= f


def load_key(cfg: PrecompactConfig) -> str:
    """History column whose value over k_n / d decides 'loaded': bottom (plate) or mean wall (isotropic) pressure."""
    return "mean_wall_pressure" if cfg.protocol == "isotropic" else "bottom_pressure"


def surface_displacement(x: np.ndarray, q: np.ndarray, x0: np.ndarray, q0: np.ndarray, amax: np.ndarray) -> float:
    """Bound on the largest displacement of a surface point between two states: max_i |x_i - x0_i| + a_i theta_i.

    ``theta_i`` is the angle of the rotation ``q_i q0_i^-1`` (taken from its vector part,
    ``sin(theta / 2)``, which keeps small angles exact) and ``a_i`` the largest semi-axis: a
    surface point at distance <= a_i from the centre moves by at most the chord a_i theta_i.
    """
    vec = q0[:, :1] * q[:, 1:] - q[:, :1] * q0[:, 1:] - np.cross(q[:, 1:], q0[:, 1:])
    angle = 2.0 * np.arcsin(np.clip(np.linalg.norm(vec, axis=1), 0.0, 1.0))
    return float(np.max(np.linalg.norm(x - x0, axis=1) + amax * angle))


def remaining_motion(displacements: list[float]) -> float:
    """Motion still to come if the window displacements ``D`` decay geometrically: ``D_k r / (1 - r)``.

    ``r`` is the larger of the last two ratios ``D_k / D_(k-1)`` and ``D_(k-1) / D_(k-2)``: two
    ratios, so that a transient decaying into a steady creep (one ratio below 1, the next 1) is
    not mistaken for a decay. Infinite with fewer than three windows, if the motion has not
    fallen over both windows (``r >= 1``; a steady creep has ``r = 1`` and never passes), or
    if the last window alone moved more than the bound; 0 if nothing moved in the last window.
    """
    if len(displacements) < 3:
        return math.inf
    d2, d1, d0 = displacements[-3:]
    if d0 == 0.0:
        return 0.0
    if not (d0 < d1 < d2):
        return math.inf
    r = max(d0 / d1, d1 / d2)
    return max(d0, d0 * r / (1.0 - r))


def relax(s: State, p: LawParams, cfg: PrecompactConfig, pressure_scale: float) -> tuple[int, str, float]:
    """Damped dynamics until free, balanced, at rest or the step cap (module docstring); then quench.

    Returns (time steps, how it ended, kinetic energy before the quench).
    """
    steps = 0
    end = "cap"
    d = p.kn / pressure_scale
    # free: every contact force below the noise, f_n / (k_n d) < load_threshold
    f_free = cfg.load_threshold * p.kn * d
    # at rest: the motion still to come cannot change a contact force by rest_tolerance x the noise force
    # (a contact's overlap changes by at most twice the largest surface displacement)
    rest_limit = 0.5 * cfg.rest_tolerance * cfg.load_threshold * d
    amax = s.axes.max(axis=1)
    ref_x, ref_q = s.x.copy(), s.q.copy()
    windows, next_window = [], cfg.rest_window
    if cfg.minimiser == "fire":
        start_fire(s, p)
    while steps < cfg.max_relax_steps:
        steps += advance(s, p, cfg.check_every)
        if s.fn_pair.max(initial=0.0) < f_free and s.fn_wall.max(initial=0.0) < f_free:
            end = "free"
            break
        if obs.unbalanced_force_ratio(s) < cfg.relax_tolerance:
            end = "balanced"
            break
        if steps >= next_window:
            windows.append(surface_displacement(s.x, s.q, ref_x, ref_q, amax))
            if remaining_motion(windows) < rest_limit:
                end = "rest"
                break
            ref_x, ref_q = s.x.copy(), s.q.copy()
            next_window = steps + cfg.rest_window
    ke = kinetic_energy(s)
    stop_fire(s)
    quench(s)
    return steps, end, ke


def measure(s: State, p: LawParams, cfg: PrecompactConfig, pressure_scale: float, c_min: float,
            ps: ProtocolState, de: float, relax_steps: int, end: str, ke: float) -> dict:
    """One history row of the relaxed state (the forces of its last time step)."""
    plate, bottom, side = obs.pressures(s)
    wall = obs.mean_wall_pressure(s)
    load = wall if cfg.protocol == "isotropic" else bottom
    z, zm, rattlers = obs.coordination(s)
    return {
        "increment": ps.increment, "step": s.steps, "plate_height": float(s.box[2]),
        "volume_fraction": obs.volume_fraction(s), "plate_pressure": plate, "bottom_pressure": bottom,
        "side_wall_pressure": side, "mean_wall_pressure": wall, "coordination_number": z, "mechanical_coordination_number": zm,
        "rattler_fraction": rattlers, "kinetic_energy": ke, "unbalanced_force": obs.unbalanced_force_ratio(s),
        "max_overlap": obs.max_overlap(s, p.kn) / c_min, "strain_increment": de, "relax_steps": relax_steps,
        "relax_end": RELAX_ENDS[end], "loaded": int(load / pressure_scale > cfg.load_threshold),
    }


def compact(s: State, p: LawParams, cfg: PrecompactConfig, pressure_scale: float,
            ps: ProtocolState | None = None,
            on_row: Callable[[State, ProtocolState, dict], None] | None = None,
            checkpoint: Callable[[State, ProtocolState], None] | None = None) -> ProtocolState:
    """Compress-and-relax until the stopping rule (module docstring); returns the protocol state.

    ``pressure_scale`` is ``k_n / d``. ``on_row`` is called after every kept increment
    (progress, frames), ``checkpoint`` every ``cfg.checkpoint_seconds``.
    """
    c_min = float(s.axes.min())
    particle_volume = float(np.sum(4.0 / 3.0 * np.pi * np.prod(s.axes, axis=1)))
    isotropic = cfg.protocol == "isotropic"
    # h: the plate height (plate protocol) or the box volume (isotropic); both scale by (1 - de)
    scale_of_h = 1.0 if isotropic else float(s.box[0] * s.box[1])
    target_h = None
    if cfg.mode == "volume_fraction":
        target_h = particle_volume / (scale_of_h * cfg.final_volume_fraction)
    if ps is None:
        ps = ProtocolState(de=cfg.strain_increment)
        steps, end, ke = relax(s, p, cfg, pressure_scale)  # the input packing at rest (it may carry small overlaps)
        row = measure(s, p, cfg, pressure_scale, c_min, ps, 0.0, steps, end, ke)
        ps.rows.append(row)
        if not row["loaded"]:
            ps.snapshot = snapshot(s)
        if on_row:
            on_row(s, ps, row)
    last_ck = time.perf_counter()
    while not ps.done:
        if ps.increment >= cfg.max_increments:
            ps.done, ps.status = True, "max_increments"
            break
        h = float(np.prod(s.box)) if isotropic else float(s.box[2])
        new_h = h * (1.0 - ps.de)
        if target_h is not None and new_h <= target_h * (1 + 1e-12):
            new_h = target_h
        de = 1.0 - new_h / h
        if isotropic:
            remap_isotropic(s, new_h)
        else:
            remap(s, new_h)
        steps, end, ke = relax(s, p, cfg, pressure_scale)
        ps.increment += 1
        row = measure(s, p, cfg, pressure_scale, c_min, ps, de, steps, end, ke)
        coarse = de > cfg.strain_increment * (1 + 1e-9)
        if coarse and ps.snapshot is not None and (row["loaded"] or row["max_overlap"] > cfg.overlap_limit):
            # loaded (or over the overlap limit) after a coarse increment: back to the last
            # unloaded state, approach finely
            restore(s, ps.snapshot)
            ps.de = cfg.strain_increment
            continue
        ps.rows.append(row)
        if row["loaded"]:
            if ps.jam_snapshot is None:
                ps.jam_snapshot = snapshot(s)
            ps.de = cfg.strain_increment
        else:
            ps.snapshot = snapshot(s)
            ps.jam_snapshot = None
            ps.de = min(cfg.max_strain_increment, ps.de * cfg.growth)
        if on_row:
            on_row(s, ps, row)
        phi = row["volume_fraction"]
        growth = 0.0  # overlap growth of the last loaded increment: stop before the next one exceeds the limit
        if row["loaded"] and len(ps.rows) >= 2 and ps.rows[-2]["loaded"]:
            growth = max(0.0, row["max_overlap"] - ps.rows[-2]["max_overlap"])
        if row["max_overlap"] + growth > cfg.overlap_limit:
            # jammed mode: a loaded bed at the overlap limit is jammed, the margin just not reached
            ok = cfg.mode == "jammed" and row["loaded"]
            ps.done, ps.status, ps.stop_reason = True, "completed" if ok else "overlap_limit", "overlap_limit"
        elif target_h is not None and new_h == target_h:
            ps.done, ps.status, ps.stop_reason = True, "completed", "final_volume_fraction"
        elif cfg.mode == "jammed" and row["loaded"]:
            start = jamming_run_start(ps.rows, "loaded")
            if start is not None and phi >= ps.rows[start]["volume_fraction"] + cfg.past_jamming - 1e-12:
                ps.done, ps.status, ps.stop_reason = True, "completed", "past_jamming"
        if checkpoint and (ps.done or time.perf_counter() - last_ck > cfg.checkpoint_seconds):
            checkpoint(s, ps)
            last_ck = time.perf_counter()
    return ps


def jamming_run_start(rows: list[dict], key: str = "loaded", test: Callable[[dict], bool] | None = None) -> int | None:
    """Index of the first row of the final run of rows passing ``test`` (default: row[key]); None if the last fails."""
    test = test or (lambda r: bool(r[key]))
    if not rows or not test(rows[-1]):
        return None
    k = len(rows) - 1
    while k > 0 and test(rows[k - 1]):
        k -= 1
    return k


def jamming_estimate(rows: list[dict], start: int | None) -> tuple[float, float]:
    """(phi_J, half width) from the run start (module docstring); nan if there is no run."""
    if start is None:
        return float("nan"), float("nan")
    phi_l = rows[start]["volume_fraction"]
    if start == 0:
        return phi_l, 0.0  # loaded from the start: jammed at or below the input's fraction
    phi_u = rows[start - 1]["volume_fraction"]
    return 0.5 * (phi_u + phi_l), 0.5 * (phi_l - phi_u)


def inertia_number_bound(row: dict, dt: float, d: float, density: float, key: str = "bottom_pressure") -> float:
    """Upper bound on the inertia number of one increment, ``I = eps_dot d sqrt(rho / P)`` (GDR MiDi, Eur. Phys. J. E 14, 341, 2004).

    The increment's strain ``de`` is applied by the remap and relaxed over ``relax_steps`` steps of at
    least ``dt`` each (FIRE adapts the step between dt and 5 dt), so the mean strain rate is at most
    ``de / (relax_steps dt)``; ``P`` is the row's load pressure (``key``). nan if P <= 0 or de = 0.
    """
    pressure, de, n = row[key], row["strain_increment"], row["relax_steps"]
    if not (pressure > 0 and de > 0 and n > 0):
        return float("nan")
    return de / (n * dt) * d * math.sqrt(density / pressure)


def jamming_analysis(rows: list[dict], cfg: PrecompactConfig, pressure_scale: float) -> dict[str, Any]:
    """phi_J with its resolution and criterion variants (module docstring)."""
    start = jamming_run_start(rows)
    phi, res = jamming_estimate(rows, start)
    variants = {}
    key = load_key(cfg)
    for name, factor in (("threshold_x0.1", 0.1), ("threshold_x10", 10.0)):
        thr = cfg.load_threshold * factor
        st = jamming_run_start(rows, test=lambda r, t=thr, k=key: r[k] / pressure_scale > t)
        variants[name] = jamming_estimate(rows, st)[0]
    spread = max((abs(v - phi) for v in variants.values() if math.isfinite(v)), default=0.0)
    # cross-check, not part of the spread: a rigid backbone (rattler fraction < 1) that persists
    st = jamming_run_start(rows, test=lambda r: r["rattler_fraction"] < 1.0)
    backbone = jamming_estimate(rows, st)[0]
    z_at = rows[start] if start is not None else None
    ends = [r["relax_end"] for r in rows]
    deciding = ends[max(0, start - 1):] if start is not None else []
    return {
        "jamming_volume_fraction": phi,
        "jamming_resolution": res,
        "jamming_criterion_spread": spread,
        "jamming_variants": variants,
        "backbone_volume_fraction": backbone,
        "jamming_row": start,
        "coordination_at_jamming": None if z_at is None else z_at["coordination_number"],
        "mechanical_coordination_at_jamming": None if z_at is None else z_at["mechanical_coordination_number"],
        "rattler_fraction_at_jamming": None if z_at is None else z_at["rattler_fraction"],
        # relaxations stopped by the step cap are not relaxed: how many, and how many of them among the
        # states that decide phi_J (the last unloaded one and the final loaded run)
        "relaxations": len(rows),
        "relaxations_at_cap": ends.count(RELAX_ENDS["cap"]),
        "relaxations_at_rest": ends.count(RELAX_ENDS["rest"]),
        "cap_relaxations_deciding_jamming": deciding.count(RELAX_ENDS["cap"]),
    }
