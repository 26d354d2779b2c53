"""Resume a copy of a reference checkpoint of ``bench/bench_run.py`` with one solver lever changed.

    .venv/bin/python bench/results/newton-levers-2026-12-22/lever_segment.py SNAPSHOT_DIR OUT_DIR -- \
        --counts 50 --max-steps 8 [bench_run flags of the lever]

SNAPSHOT_DIR is a copy of ``<output>/np1/N50`` of the reference run taken right after one of its
checkpoints; it is copied to ``OUT_DIR/np1/N50`` and ``bench_run.py --resume --output OUT_DIR``
continues from there. A resume refuses changed keys outside ``checkpoint.RESUME_MAY_CHANGE``; the
solver tolerances measured here (``contact_pass_rtol``, ``snes_rtol``, ``contact_first_pass_*``)
change how a step's equilibrium is reached, not the physical set-up, so this driver lets them
differ (every other key is still checked). ``--consistent`` (before ``--``) builds the particle
contact with ``ParticleContact(consistent=True)`` (the projection following the iterate with its
exact linearisation; not a configuration key).
"""

import resource
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # bench/

import bench_run  # noqa: E402

from fem_app.compress import checkpoint, runner  # noqa: E402

LEVER_KEYS = frozenset({"contact_pass_rtol", "snes_rtol", "contact_first_pass_factor",
                        "contact_first_pass_iterations"})


def main():
    args = sys.argv[1:]
    consistent = "--consistent" in args[:args.index("--")]
    if consistent:
        args.remove("--consistent")
    snap, out, rest = args[0], Path(args[1]), args[3:]
    assert args[2] == "--"
    if consistent:
        from fem_app.compress.contact.particle_contact import ParticleContact

        def build(problem, cfg, friction=None):
            gamma0 = cfg.nitsche_gamma0 if cfg.particle_gamma0 is None else cfg.particle_gamma0
            return ParticleContact.from_problem(
                problem, friction=cfg.pair_friction if friction is None else friction, law=cfg.material,
                gamma0=float(gamma0), theta=cfg.nitsche_theta, quadrature_degree=cfg.contact_quadrature_degree,
                margin=cfg.contact_margin, search_tol=cfg.contact_search_tol, search_skin=cfg.contact_search_skin,
                consistent=True)

        runner.build_particle_contact = build
    dst = out / "np1" / "N50"
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(snap, dst)
    original = checkpoint.config_differences

    def differences(old, new, table="compress", may_change=checkpoint.RESUME_MAY_CHANGE):
        return original(old, new, table, may_change | LEVER_KEYS)

    checkpoint.config_differences = differences
    sys.argv = ["bench_run.py", "--resume", "--output", str(out)] + rest
    try:
        bench_run.main()
    finally:
        use = resource.getrusage(resource.RUSAGE_SELF)
        print(f"cpu_s {use.ru_utime + use.ru_stime:.1f} (user + system of this process)", flush=True)


if __name__ == "__main__":
    main()
