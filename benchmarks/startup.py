"""What a user waits for before the first number: the first run after install, every start-up, a
warm run, one compiled scenario, and the compile time of each compiled driver.

Each figure is measured in fresh processes, for this checkout and, in the same run, for a baseline:
the same commands on the source of another commit (default: ``01c3cd5``, the commit before the
speed work of issue 19), exported to a temporary directory and put first on ``PYTHONPATH`` (same
interpreter, same packages). Times are wall and CPU seconds (user + sys of the child process: the
machine may be shared; CPU does not depend on its load).

* first run: ``simulate --road mild --duration 2 --inner arc`` (passive, the default controller,
  and again with ``--controller fuzzy-hinf``, whose design is shipped now and was solved before)
  with an empty numba cache (``NUMBA_CACHE_DIR``) and an empty design cache (``SUSPENSION_CACHE``),
  as right after install;
* ``suspension --version`` (best of 5);
* warm ``simulate --controller passive --road mild --duration 1`` (best of 3, after one run that
  fills the caches);
* one compiled scenario: fuzzy-hinf + ARC on the malevolent bump, 2 s simulated, metrics streamed
  (``simulate_fast(record=False)``), warm, best of 10: simulated s per wall s;
* ``--reproduce``: also ``reproduce`` cold (empty caches; minutes);
* per driver: the CPU s of its first call (compile) minus its second, each driver in its own
  process with an empty numba cache (so every kernel it calls is compiled with it): a fused run of
  one scenario and of two (this checkout: ``run_fused_serial`` and ``run_fused``; the baseline:
  ``run_fused`` both times), ``step_batch`` (a Python controller), ``accumulate_signals`` (the
  metrics of a recorded run) and ``plant_rhs_batch`` (a batch wrapper).

    .venv/bin/python benchmarks/startup.py [--baseline REV | --no-baseline] [--reproduce]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "01c3cd5"

# what each probe compiles: the driver a run of that kind calls (this checkout: run_fused_serial for one
# scenario, run_fused for two; before issue 19 every fused run called run_fused, the parallel driver)
DRIVERS = ("fused, 1 scenario", "fused, 2 scenarios", "step_batch", "accumulate_signals", "plant_rhs_batch")

# the per-driver compile measurement, run in a child process: prints {driver: cpu s of the first call
# minus the second}
DRIVER_PROBE = r"""
import json, sys, time
import numpy as np
def cpu():
    t = __import__("os").times(); return t.user + t.system
from suspension import Config, preset
from suspension.registry import make_inner
cfg = Config()
road = preset("mild")
arc = make_inner("arc", cfg)
def fused(n):
    from suspension.simulation.run import simulate_fused
    return lambda: simulate_fused([cfg.vehicle] * n, road, None, arc, duration_s=0.002, record=False)
def stepped():
    from suspension.controllers.backstepping import BacksteppingController
    from suspension.simulation.run import simulate_stepped
    ctrl = BacksteppingController(cfg.vehicle)
    return lambda: simulate_stepped(cfg.vehicle, road, ctrl, arc, duration_s=0.002)
def metrics():
    from suspension.simulation.metrics import metrics_from_signals
    sig = {"body_accel": np.zeros((20, 1, 4)), "deflection": np.zeros((20, 1, 4)), "heave_accel": np.zeros((20, 1))}
    return lambda: metrics_from_signals(sig, 1e-3, np.array([0.08]), np.full((1, 4), 3000.0))
def forces():
    from suspension.model.batch import CarBatch
    car = CarBatch([cfg.vehicle])
    z = np.zeros((1, 14)); u = np.zeros((1, 4))
    return lambda: car.forces(z, u, u)
PROBES = {"fused, 1 scenario": lambda: fused(1), "fused, 2 scenarios": lambda: fused(2),
          "step_batch": stepped, "accumulate_signals": metrics, "plant_rhs_batch": forces}
name = sys.argv[1]
run = PROBES[name]()
t0 = cpu(); run(); t1 = cpu(); run(); t2 = cpu()
print(json.dumps({"compile_cpu_s": (t1 - t0) - (t2 - t1)}))
"""

# one compiled scenario, warm: simulated s per wall s and per CPU s (best of 10)
ONE_SCENARIO = r"""
import json, os, time
from suspension import Config, preset
from suspension.design import DesignCache
from suspension.registry import design_for, make_controller, make_inner
from suspension.simulation.fastpath import simulate_fast
cfg = Config()
ctrl = make_controller("fuzzy-hinf", cfg, design=design_for("fuzzy-hinf", cfg, cache=DesignCache.from_environment()))
inner = make_inner("arc", cfg)
road = preset("malevolent")
simulate_fast(cfg.vehicle, road, ctrl, inner, duration_s=2.0, record=False)
walls, cpus = [], []
for _ in range(10):
    w, c = time.perf_counter(), time.process_time()
    simulate_fast(cfg.vehicle, road, ctrl, inner, duration_s=2.0, record=False)
    walls.append(time.perf_counter() - w); cpus.append(time.process_time() - c)
print(json.dumps({"wall_s": min(walls), "cpu_s": min(cpus)}))
"""


def run(cmd: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall and CPU seconds (user + sys of the child) of one command."""
    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = os.times()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return wall, (after.children_user - before.children_user) + (after.children_system - before.children_system), proc


class Tree:
    """A source tree to measure: this checkout, or a commit's ``src`` exported to a temp dir."""

    def __init__(self, label: str, src: Path, scratch: Path) -> None:
        self.label, self.src, self.scratch = label, src, scratch

    def env(self, numba_cache: Path | None = None, design_cache: Path | None = None) -> dict[str, str]:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(self.src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        env["NUMBA_CACHE_DIR"] = str(numba_cache or self.scratch / "numba-warm")
        env["SUSPENSION_CACHE"] = str(design_cache or self.scratch / "designs-warm")
        env.setdefault("MPLBACKEND", "Agg")
        return env

    def cli(self, *args: str) -> list[str]:
        return [sys.executable, "-m", "suspension.cli", *args]

    def fresh(self, name: str) -> Path:
        d = self.scratch / f"{name}-{time.monotonic_ns()}"
        d.mkdir(parents=True)
        return d


def measure(tree: Tree, reproduce: bool) -> dict[str, tuple[float, float] | float]:
    out: dict[str, tuple[float, float] | float] = {}
    first = ("simulate", "--road", "mild", "--duration", "2", "--inner", "arc", "--quiet")
    env = tree.env(tree.fresh("numba-cold"), tree.fresh("designs-cold"))
    out["first run: simulate --road mild --duration 2 --inner arc (cold caches)"] = run(
        tree.cli(*first, "--out", str(tree.fresh("out"))), env, tree.scratch)[:2]
    env = tree.env(tree.fresh("numba-cold"), tree.fresh("designs-cold"))
    out["first run: the same with --controller fuzzy-hinf (cold caches)"] = run(
        tree.cli(*first, "--controller", "fuzzy-hinf", "--out", str(tree.fresh("out"))), env, tree.scratch)[:2]
    walls = [run(tree.cli("--version"), tree.env(), tree.scratch)[:2] for _ in range(5)]
    out["suspension --version (best of 5)"] = min(walls)
    warm = ("simulate", "--controller", "passive", "--road", "mild", "--duration", "1", "--quiet")
    run(tree.cli(*warm, "--out", str(tree.fresh("out"))), tree.env(), tree.scratch)  # fills the caches
    out["warm simulate --controller passive --road mild --duration 1 (best of 3)"] = min(
        run(tree.cli(*warm, "--out", str(tree.fresh("out"))), tree.env(), tree.scratch)[:2] for _ in range(3))
    _, _, proc = run([sys.executable, "-c", ONE_SCENARIO], tree.env(), tree.scratch)
    one = json.loads(proc.stdout.strip().splitlines()[-1])
    out["one compiled scenario, fuzzy-hinf + ARC, 2 s: simulated s per wall s (per CPU s)"] = (
        2.0 / one["wall_s"], 2.0 / one["cpu_s"])
    if reproduce:
        env = tree.env(tree.fresh("numba-cold"), tree.fresh("designs-cold"))
        out["reproduce (cold caches)"] = run(tree.cli("reproduce", "--quiet", "--out", str(tree.fresh("out"))),
                                             env, tree.scratch)[:2]
    return out


def driver_compile(tree: Tree) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for name in DRIVERS:
        env = tree.env(tree.fresh("numba-cold"), tree.fresh("designs-cold"))
        proc = subprocess.run([sys.executable, "-c", DRIVER_PROBE, name], env=env, cwd=tree.scratch,
                              capture_output=True, text=True)
        out[name] = json.loads(proc.stdout.strip().splitlines()[-1])["compile_cpu_s"] if proc.returncode == 0 \
            else None
    return out


def export(rev: str, dest: Path) -> Path | None:
    """``rev``'s ``src`` in ``dest`` (git archive), or None when the checkout does not have it."""
    ok = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
                        capture_output=True).returncode == 0
    if not ok:
        return None
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "src"


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, tuple):
        return f"{v[0]:8.2f} s wall {v[1]:7.2f} s CPU"
    return f"{v:8.2f} s CPU"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"commit to compare with (default {DEFAULT_BASELINE})")
    ap.add_argument("--no-baseline", action="store_true", help="measure this checkout only")
    ap.add_argument("--reproduce", action="store_true", help="also time reproduce with cold caches (minutes)")
    args = ap.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="suspension-startup-"))
    try:
        trees = [Tree("this checkout", ROOT / "src", scratch / "this")]
        if not args.no_baseline:
            base = export(args.baseline, Path(tempfile.mkdtemp(dir=scratch)))
            if base is None:
                print(f"baseline {args.baseline}: not in this checkout's history; measuring this checkout only")
            else:
                trees.append(Tree(f"baseline {args.baseline}", base, scratch / "base"))
        print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start;"
              " wall times on a shared machine vary, CPU times much less")
        results = {t.label: measure(t, args.reproduce) for t in trees}
        compiles = {t.label: driver_compile(t) for t in trees}
        labels = [t.label for t in trees]
        print(f"\n{'':84s}" + "".join(f"{label:>34s}" for label in labels))
        for key in results[labels[0]]:
            row = []
            for label in labels:
                v = results[label].get(key)
                if isinstance(v, tuple) and key.startswith("one compiled"):
                    row.append(f"{v[0]:10.0f} sim s/wall s ({v[1]:.0f}/CPU s)")
                else:
                    row.append(fmt(v))
            print(f"{key:84s}" + "".join(f"{r:>34s}" for r in row))
        print("\ncompile time of each driver (first call minus second, empty numba cache, own process):")
        for key in compiles[labels[0]]:
            print(f"  {key:82s}" + "".join(f"{fmt(compiles[label].get(key)):>34s}" for label in labels))
        print(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
