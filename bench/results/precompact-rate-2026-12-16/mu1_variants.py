"""mu = 1 rate convergence, 500 Table-2 ellipsoids, seed 1, frictionless side walls: which parameter matters."""
import json, sys, time
from pathlib import Path
from fem_app.pack.config import PackConfig
from fem_app.pack.generate import generate_packing
from fem_app.precompact.config import PrecompactConfig
from fem_app.precompact.runner import run_precompact

variant = sys.argv[1]
settings = {"cap16000": dict(max_relax_steps=16000),
            "cap32000": dict(max_relax_steps=32000),
            "quarter": dict(strain_increment=2.5e-4, relax_tolerance=2.5e-3, max_relax_steps=32000)}[variant]
packing, _ = generate_packing(PackConfig(count=500, shape="ellipsoid", volume_fraction=0.25, box=(1.0, 1.0, 2.0), seed=1))
cfg = PrecompactConfig(friction=1.0, side_wall_friction=0.0, plate_friction=1.0, frames_every=0, **settings)
cpu = time.process_time()
s = run_precompact(packing, cfg, Path(f"/work/runs/mu1_{variant}"), progress=False)
cpu = time.process_time() - cpu
print(json.dumps(dict(variant=variant, settings=settings, jamming_volume_fraction=s["jamming_volume_fraction"],
                      jamming_uncertainty=s["jamming_uncertainty"], variants=s["jamming_variants"], steps=s["steps"],
                      core=s.get("core_jamming_volume_fraction"), cpu_time_s=cpu)), flush=True)
