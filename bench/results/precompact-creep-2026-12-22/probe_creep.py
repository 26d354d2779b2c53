"""What a creeping relaxation looks like: 500 Table-2 ellipsoids, mu = 1 (side walls 0), seed 1.

Compacts with the default settings to PHI0, applies one more increment (1e-3) and relaxes with FIRE for
NSTEPS steps, printing per window of W steps: the largest surface displacement of a particle over the
window (centre + a_max x rotation angle), over the load-noise overlap load_threshold * d, the unbalanced
force ratio, the bottom pressure over the threshold, kinetic energy, and the sliding-contact count.

    .venv/bin/python bench/results/precompact-creep-2026-12-22/probe_creep.py PHI0 [NSTEPS] [W] [MU] [SEED]
"""
import math, sys
import numpy as np
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.precompact.config import PrecompactConfig
from fem_app.precompact import observables as obs
from fem_app.precompact.engine import advance, kinetic_energy, start_fire
from fem_app.precompact.protocol import remap
from fem_app.precompact.runner import compaction, mean_diameter

phi0 = float(sys.argv[1]); nsteps = int(sys.argv[2]) if len(sys.argv) > 2 else 64000
W = int(sys.argv[3]) if len(sys.argv) > 3 else 500
mu = float(sys.argv[4]) if len(sys.argv) > 4 else 1.0
seed = int(sys.argv[5]) if len(sys.argv) > 5 else 1
packing, _ = generate_packing(PackConfig(count=500, shape="ellipsoid", volume_fraction=0.25, box=(1.0, 1.0, 2.0), seed=seed))
cfg = PrecompactConfig(friction=mu, side_wall_friction=0.0, plate_friction=mu, frames_every=0,
                       final_volume_fraction=phi0)
s, ps, p, scale = compaction(packing, cfg)
d = mean_diameter(packing.outer_axes)
noise = cfg.load_threshold * d
amax = s.axes.max(axis=1)
print(f"at phi {obs.volume_fraction(s):.4f}, last rows:", [(r['volume_fraction'], r['relax_end'], r['loaded']) for r in ps.rows[-3:]])
remap(s, s.box[2] * (1 - 1e-3))
start_fire(s, p)
x0, q0 = s.x.copy(), s.q.copy()
t = 0
while t < nsteps:
    advance(s, p, W)
    t += W
    dots = np.abs(np.sum(s.q * q0, axis=1)).clip(0, 1)
    ang = 2 * np.arccos(dots)
    disp = np.linalg.norm(s.x - x0, axis=1) + amax * ang
    x0, q0 = s.x.copy(), s.q.copy()
    _, bottom, _ = obs.pressures(s)
    fp = s.fn_pair > 0
    print(f"{t:6d} dmax/noise {disp.max() / noise:9.3g} dmean/noise {disp.mean() / noise:9.3g} unbal {obs.unbalanced_force_ratio(s):.4f} "
          f"p_b/thr {bottom / scale / cfg.load_threshold:8.3f} ke {kinetic_energy(s):.3e} contacts {fp.sum()} "
          f"fmax/noise {max(s.fn_pair.max(initial=0), s.fn_wall.max(initial=0)) / (cfg.load_threshold * p.kn * d):.3g}", flush=True)
