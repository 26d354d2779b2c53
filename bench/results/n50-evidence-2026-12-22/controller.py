"""Keep the two least advanced of three compressions running (one paused), so that all three
reach about the same volume fraction by the deadline. Pausing = SIGTERM (the run writes its
summary and resumes from its checkpoint with --resume). Log: controller.log."""
import csv, os, signal, subprocess, sys, time
from datetime import datetime, timezone
R = "/work/runs/stab-evidence"
WT = "/work/wt/stab-evidence"
ARGS = {
    "default": [],
    "halfstep": ["--steps", "80", "--max-step", "0.00625"],
    "alpha4": ["--regularisation", "2.5e-3"],
}
HYST = 0.008
STOP_AT = datetime(2026, 12, 22, 4, 20, tzinfo=timezone.utc)
env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_ess_singleton_isolated="1", OMP_NUM_THREADS="1", MPLBACKEND="Agg")

def log(msg):
    with open(f"{R}/controller.log", "a") as f:
        f.write(f"{datetime.now(timezone.utc):%H:%M:%S} {msg}\n")

def vf(name):
    p = f"{R}/{name}/np1/N50/history.csv"
    if not os.path.exists(p):
        return 0.55
    rows = list(csv.DictReader(open(p)))
    return float(rows[-1]["volume_fraction"]) if rows else 0.55

def pid(name):
    p = f"{R}/{name}.pid"
    if not os.path.exists(p):
        return None
    q = int(open(p).read())
    try:
        os.kill(q, 0)
    except ProcessLookupError:
        return None
    # a finished run leaves a zombie-free exit; check it is ours
    try:
        cmd = open(f"/proc/{q}/cmdline").read()
    except FileNotFoundError:
        return None
    return q if "bench_run.py" in cmd and f"{R}/{name}" in cmd else None

def done(name):
    p = f"{R}/{name}/np1/N50/summary.json"
    return os.path.exists(p) and '"completed"' in open(p).read()

def start(name):
    resume = os.path.exists(f"{R}/{name}/np1/N50/checkpoint.npz")
    cmd = [".venv/bin/python", "bench/bench_run.py", "--counts", "50", *ARGS[name], "--progress",
           "--output", f"{R}/{name}"] + (["--resume"] if resume else [])
    f = open(f"{R}/{name}.log", "a")
    f.write(f"### {datetime.now(timezone.utc):%H:%M:%S} {' '.join(cmd)}\n"); f.flush()
    p = subprocess.Popen(cmd, cwd=WT, env=env, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
    open(f"{R}/{name}.pid", "w").write(str(p.pid))
    log(f"start {name} (resume {resume}) pid {p.pid} at vf {vf(name):.4f}")
    return p

def stop(name):
    q = pid(name)
    if q is None:
        return
    os.kill(q, signal.SIGTERM)
    for _ in range(600):
        time.sleep(1)
        try:
            os.waitpid(q, os.WNOHANG)
        except ChildProcessError:
            pass
        if pid(name) is None:
            break
    log(f"stopped {name} at vf {vf(name):.4f}")

children = []
while True:
    for c in children:
        c.poll()
    now = datetime.now(timezone.utc)
    names = [n for n in ARGS if not done(n)]
    running = [n for n in names if pid(n) is not None]
    if now >= STOP_AT:
        for n in running:
            stop(n)
        log("deadline: all stopped; " + ", ".join(f"{n} {vf(n):.4f}" for n in ARGS))
        break
    if not names:
        log("all completed"); break
    order = sorted(names, key=vf)
    want = order[:2]
    for n in running:
        if n not in want:
            # pause only if clearly ahead of a waiting run (hysteresis)
            waiting = [m for m in want if m not in running]
            if waiting and vf(n) - min(vf(m) for m in waiting) > HYST:
                stop(n)
    running = [n for n in names if pid(n) is not None]
    for n in want:
        if n not in running and len(running) < 2:
            children.append(start(n)); running.append(n)
    time.sleep(30)
