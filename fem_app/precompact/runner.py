"""The precompact stage in one call: packing in, compaction, hand-over packing and files out.

:func:`run_precompact` builds the DEM state from a :class:`~fem_app.pack.packing.Packing`
(outer surfaces), compacts it (:mod:`.protocol`), removes the overlaps (:mod:`.handover`)
and writes ``packing.csv`` (+ ``packing.vtu``), ``history.csv``, ``summary.json`` and the
ParaView series into the output directory (:mod:`.outputs`).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..config import to_mapping
from ..errors import InfeasibleError, InputFileError
from ..geometry.ellipsoid import quat_to_matrix, shape_matrices
from ..pack.packing import Packing, write_packing, write_packing_vtu
from . import observables as obs
from .config import PrecompactConfig
from .contact import damping_ratio
from .engine import HIST_WIDTH, LawParams, State, make_state, rebuild_neighbours, update_derived
from .handover import handover_packing
from .checkpoint import load_checkpoint, save_checkpoint
from .core_fraction import core_box, sphere_core_fraction
from .outputs import CHECKPOINT, write_frame, write_history, write_summary
from .protocol import ProtocolState, compact, inertia_number_bound, jamming_analysis, load_key

HANDOVER_TOLERANCE = 0.005  # largest volume-fraction change the overlap removal may cause


def law_params(cfg: PrecompactConfig, state: State) -> LawParams:
    """Contact law and time step of a configuration (frictions must be resolved)."""
    if cfg.friction is None or cfg.side_wall_friction is None or cfg.plate_friction is None:
        raise ValueError("resolve the friction keys first (precompact.config.resolve_friction)")
    side, bottom, plate = cfg.side_wall_friction, cfg.friction, cfg.plate_friction
    return LawParams(
        kn=cfg.normal_stiffness, kt=cfg.stiffness_ratio * cfg.normal_stiffness, zeta=damping_ratio(cfg.restitution),
        mu=cfg.friction, wall_mu=(side, side, bottom, side, side, plate), mu_roll=cfg.rolling_friction,
        dt=cfg.time_step_factor * math.sqrt(float(state.mass.min()) / cfg.normal_stiffness),
        damping=cfg.local_damping, viscous=cfg.viscous_damping,
        wall_inset=cfg.overlap_limit * float(state.axes.min()))


def mean_diameter(axes) -> float:
    """Mean volume-equivalent diameter 2 (abc)^(1/3)."""
    return float(np.mean(2.0 * np.cbrt(np.prod(np.asarray(axes, float), axis=1))))


def _state_of(packing: Packing, cfg: PrecompactConfig) -> State:
    return make_state(packing.centres, packing.quaternions, packing.outer_axes, packing.box, cfg.density)


def _restore_state(packing: Packing, cfg: PrecompactConfig, arrays: dict) -> State:
    s = make_state(arrays["x"], arrays["q"], packing.outer_axes, arrays["box"], cfg.density)
    s.whist[:] = arrays["whist"]
    s.pairs = np.ascontiguousarray(arrays["pairs"].astype(np.int64))
    hist = np.zeros((len(s.pairs), HIST_WIDTH))
    hist[:, :arrays["hist"].shape[1]] = arrays["hist"]  # a 3-column checkpoint has no PW starts: 0 = none
    s.hist = hist
    s.steps = int(arrays["steps"])
    update_derived(s)
    rebuild_neighbours(s)
    return s


def core_volume_fraction(x, Q, axes, box, margin: float) -> dict:
    """Volume fraction in the core ``margin`` from every wall (:mod:`.core_fraction`): exact for spheres,
    on a grid of spacing c_min/3 for ellipsoids (with its sampling-error bound)."""
    axes = np.asarray(axes, float)
    lo, hi = core_box(box, margin)
    if np.allclose(axes, axes[:, :1], rtol=1e-12, atol=0.0):
        return {"core_jamming_volume_fraction": sphere_core_fraction(x, axes[:, 0], lo, hi),
                "core_method": "exact (spheres)", "core_sampling_error": 0.0}
    phi, points = obs.bulk_volume_fraction(x, Q, axes.max(axis=1), box, margin, float(axes.min()) / 3.0)
    err = math.sqrt(phi * (1.0 - phi) / points) if points else float("nan")
    return {"core_jamming_volume_fraction": phi, "core_method": "grid", "core_sampling_error": err}


class _Progress:
    """Progress lines on stderr every few seconds, with an ETA from the volume-fraction progress."""

    def __init__(self, enabled: bool, phi0: float, phi_goal: float, goal_text: str):
        self.enabled, self.phi0, self.goal, self.text = enabled, phi0, phi_goal, goal_text
        self.t0 = time.perf_counter()
        self.last = -1e9

    def __call__(self, row: dict) -> None:
        now = time.perf_counter()
        if not self.enabled or now - self.last < 3.0:
            return
        self.last = now
        phi = row["volume_fraction"]
        frac = (math.log(phi) - math.log(self.phi0)) / max(math.log(self.goal) - math.log(self.phi0), 1e-12)
        elapsed = now - self.t0
        eta = f"{elapsed * (1 - frac) / frac:.0f} s" if 0.02 < frac < 1 else "?"
        print(f"  precompact: increment {row['increment']}, step {row['step']}, volume fraction {phi:.4f}, "
              f"bottom pressure {row['bottom_pressure']:.3g}, Z {row['coordination_number']:.2f}, "
              f"{elapsed:.0f} s, ETA {eta} ({self.text})", file=sys.stderr, flush=True)


def check_input(packing: Packing, cfg: PrecompactConfig) -> None:
    """User errors before anything is written."""
    phi = packing.volume_fraction
    if cfg.mode == "volume_fraction" and cfg.final_volume_fraction <= phi:
        raise InfeasibleError(f"final volume fraction {cfg.final_volume_fraction:g} is not above the packing's "
                              f"{phi:.4f}; give a larger --final-volume-fraction")
    if packing.count < 1:
        raise InputFileError("the packing has no particles")


def compaction(packing: Packing, cfg: PrecompactConfig, *, state_arrays=None, ps: ProtocolState | None = None,
               on_row=None, checkpoint=None) -> tuple[State, ProtocolState, LawParams, float]:
    """Run the protocol from the packing (or a checkpoint); returns (state, protocol state, law, k_n / d)."""
    s = _state_of(packing, cfg) if state_arrays is None else _restore_state(packing, cfg, state_arrays)
    p = law_params(cfg, s)
    scale = cfg.normal_stiffness / mean_diameter(packing.outer_axes)
    ps = compact(s, p, cfg, scale, ps=ps, on_row=on_row, checkpoint=checkpoint)
    return s, ps, p, scale


# keys a resumed run may change: the stopping criteria and the output cadence
RESUME_MAY_CHANGE = frozenset({"until", "final_volume_fraction", "past_jamming", "max_increments", "frames_every",
                               "checkpoint_seconds"})


def _check_resume_config(path: Path, old: dict, cfg: PrecompactConfig) -> None:
    """ConfigError naming the first key in which ``cfg`` differs from the checkpoint's configuration."""
    import json

    from ..compress.checkpoint import config_differences
    from ..errors import ConfigError
    from ..fileio import json_text

    diff = config_differences(old, json.loads(json_text(to_mapping(cfg))), "precompact", RESUME_MAY_CHANGE)
    if diff:
        more = f" (and {len(diff) - 1} more)" if len(diff) > 1 else ""
        raise ConfigError(f"cannot resume from '{path}': {diff[0]}{more} differs from its checkpoint; a resumed "
                          f"run may change only {', '.join(sorted(RESUME_MAY_CHANGE))}: restore the value, or "
                          "start a new run with --overwrite or another -o")


def run_precompact(packing: Packing, cfg: PrecompactConfig, directory: Path, *, resume: bool = False,
                   progress: bool = True, source: str = "") -> dict:
    """Compact ``packing`` as configured and write the stage's files into ``directory``; returns the summary.

    Summary keys: ``status`` (``completed``; ``overlap_limit`` if the target could not be
    reached with overlaps below the limit; ``max_increments``), ``jamming_volume_fraction``
    and ``jamming_uncertainty`` (max of the increment resolution, the criterion spread and,
    with ``rate_check``, the change under halved increment and tolerance), the variants,
    ``bulk_jamming_volume_fraction`` (window one mean diameter from every wall),
    ``core_jamming_volume_fraction`` (core ``core_margin`` mean diameters from every wall,
    spheres clipped exactly; :mod:`.core_fraction`), ``protocol``,
    ``final_volume_fraction`` (DEM state) and ``handover_volume_fraction`` (after the
    overlap removal), ``friction`` (particle, side walls, bottom, plate), ``count``,
    ``seed``, ``steps``, ``increments``, ``wall_time_s``.
    """
    t0 = time.perf_counter()
    directory = Path(directory)
    check_input(packing, cfg)
    ck_path = directory / CHECKPOINT
    state_arrays, ps, frames, elapsed_before = None, None, [], 0.0
    if resume:
        if not ck_path.is_file():
            raise InputFileError(f"no checkpoint '{ck_path}' to resume from; run without --resume")
        state_arrays, ps, frames, meta = load_checkpoint(ck_path)
        _check_resume_config(ck_path, meta["config"], cfg)
        elapsed_before = float(meta["wall_time_s"])
    directory.mkdir(parents=True, exist_ok=True)
    goal = cfg.final_volume_fraction if cfg.mode == "volume_fraction" else 0.60
    prog = _Progress(progress, packing.volume_fraction, goal,
                     "to the target" if cfg.mode == "volume_fraction" else "assuming jamming near 0.60")

    def on_row(s, pstate, row):
        prog(row)
        if cfg.frames_every and pstate.increment % cfg.frames_every == 0:
            write_frame(directory, packing, s, pstate.increment, frames)

    def checkpoint(s, pstate):
        save_checkpoint(ck_path, s, pstate, frames, {"wall_time_s": elapsed_before + time.perf_counter() - t0,
                                                     "config": to_mapping(cfg)})

    s, ps, p, scale = compaction(packing, cfg, state_arrays=state_arrays, ps=ps, on_row=on_row,
                                 checkpoint=checkpoint)
    if not frames or frames[-1][0] != ps.increment:
        write_frame(directory, packing, s, ps.increment, frames)
    jam = jamming_analysis(ps.rows, cfg, scale)
    bulk = float("nan")
    core = {"core_jamming_volume_fraction": float("nan"), "core_margin_diameters": cfg.core_margin,
            "core_method": None, "core_sampling_error": None}
    if ps.jam_snapshot is not None:
        js = ps.jam_snapshot
        d = mean_diameter(packing.outer_axes)
        Q = shape_matrices(packing.outer_axes, quat_to_matrix(js["q"]))
        bulk, _ = obs.bulk_volume_fraction(js["x"], Q, packing.outer_axes.max(axis=1), js["box"], d,
                                           float(packing.outer_axes.min()) / 3.0)
        core.update(core_volume_fraction(js["x"], Q, packing.outer_axes, js["box"], cfg.core_margin * d))
    rate = None
    if cfg.rate_check:
        fine = dataclasses.replace(cfg, strain_increment=0.5 * cfg.strain_increment,
                                   relax_tolerance=0.5 * cfg.relax_tolerance,
                                   rest_tolerance=0.5 * cfg.rest_tolerance,
                                   max_relax_steps=2 * cfg.max_relax_steps, frames_every=0)
        _s2, ps2, _, _ = compaction(packing, fine)
        jam2 = jamming_analysis(ps2.rows, fine, scale)
        rate = {"strain_increment": fine.strain_increment, "relax_tolerance": fine.relax_tolerance,
                "max_relax_steps": fine.max_relax_steps, "steps": int(_s2.steps),
                "jamming_volume_fraction": jam2["jamming_volume_fraction"],
                "relaxations_at_cap": jam2["relaxations_at_cap"],
                "cap_relaxations_deciding_jamming": jam2["cap_relaxations_deciding_jamming"],
                "difference": jam2["jamming_volume_fraction"] - jam["jamming_volume_fraction"]}
    parts = [jam["jamming_resolution"], jam["jamming_criterion_spread"]]
    if rate is not None:
        parts.append(abs(rate["difference"]))
    uncertainty = max((v for v in parts if math.isfinite(v)), default=float("nan"))
    inertia = float("nan")
    if jam["jamming_row"] is not None:
        inertia = inertia_number_bound(ps.rows[jam["jamming_row"]], p.dt, mean_diameter(packing.outer_axes),
                                       cfg.density, load_key(cfg))

    final_phi = obs.volume_fraction(s)
    out, shrink = handover_packing(packing, s.x, s.q, s.box, cfg.gap)
    out.metadata.update({"precompact_from": source or "packing", "precompact_friction": f"{cfg.friction:g}",
                         "precompact_shrink": repr(shrink)})
    write_packing(out, directory / "packing.csv")
    write_packing_vtu(out, directory / "packing.vtu")
    write_history(directory / "history.csv", ps.rows)
    last = ps.rows[-1]
    summary = {
        "status": ps.status,
        "stop_reason": ps.stop_reason,
        "mode": cfg.mode,
        **jam,
        "jamming_uncertainty": uncertainty,
        "rate_check": rate,
        "inertia_number_at_jamming": inertia,
        "bulk_jamming_volume_fraction": bulk,
        **core,
        "protocol": cfg.protocol,
        "final_volume_fraction": final_phi,
        "handover_volume_fraction": out.volume_fraction,
        "handover_shrink_factor": shrink,
        "handover_within_tolerance": bool(final_phi - out.volume_fraction <= HANDOVER_TOLERANCE),
        "final_max_overlap": last["max_overlap"],
        "final_plate_pressure": last["plate_pressure"],
        "pressure_scale": scale,
        "friction": {"particle": cfg.friction, "side_wall": cfg.side_wall_friction, "bottom": cfg.friction,
                     "plate": cfg.plate_friction},
        "count": packing.count,
        "seed": packing.seed,
        "input_volume_fraction": packing.volume_fraction,
        "box": [float(v) for v in s.box],
        "steps": int(s.steps),
        "increments": ps.increment,
        "time_step": p.dt,
        "wall_time_s": elapsed_before + time.perf_counter() - t0,
        "config": to_mapping(cfg),
    }
    write_summary(directory / "summary.json", summary)
    ck_path.unlink(missing_ok=True)
    return summary
