"""Time what a user waits for when a design is already made: ``suspension design --out`` of a shipped
(or cached) design, loading a design file (re-certified on every load), and the certificate alone,
for this checkout and a baseline commit in the same run.

* ``design --preset P --out FILE`` with the default car, whose design of every preset is shipped: a
  fresh process each (best of 3), checked and re-certified, not solved (issue 19: <= 1 s);
* in one process: the first ``load_design`` of each shipped design and the next two loads of the same
  file (the certificate is recomputed once per file content and process), and ``certify`` alone.

Figures are the child's CPU seconds (user + sys: the machine may be shared) and wall seconds. The
baseline is another commit's ``src`` (with its own shipped designs) exported by git archive and put
first on ``PYTHONPATH``, as ``benchmarks/design_family.py`` does.

    .venv/bin/python benchmarks/design_load.py [--baseline REV | --no-baseline]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "210769e"
PRESETS = ("balanced", "paper", "physical")

# in a child process: per shipped design, CPU s of the first load, of two more loads, and of certify
LOADS = r"""
import json, time
from suspension.design.certificate import certify
from suspension.design.files import load_design
from suspension.design.shipped import SHIPPED_DIR
out = {}
for path in sorted(SHIPPED_DIR.glob("design-*.json")):
    t0 = time.process_time(); d = load_design(path, uncertified_ok=True); t1 = time.process_time()
    load_design(path, uncertified_ok=True); load_design(path, uncertified_ok=True); t2 = time.process_time()
    certify(d); t3 = time.process_time()
    out[d.spec.name + ("" if d.spec.common_lyapunov else " (per-rule Q)")] = (t1 - t0, t2 - t1, t3 - t2)
print(json.dumps(out))
"""


def child(cmd: list[str], src: Path | None, scratch: Path) -> tuple[float, float, str]:
    """Wall s, CPU s (the child's own rusage) and stdout of one command."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["SUSPENSION_CACHE"] = str(scratch / "empty-cache")  # nothing cached: the shipped designs are found
    env.setdefault("MPLBACKEND", "Agg")
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=scratch, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.stdout.read(), proc.stderr.read()
    if status != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{stderr[-2000:]}")
    return wall, ru.ru_utime + ru.ru_stime, stdout


def measure(src: Path | None, scratch: Path) -> dict[str, tuple[float, ...]]:
    out: dict[str, tuple[float, ...]] = {}
    for preset in PRESETS:
        runs = []
        for k in range(3):
            dest = scratch / f"{preset}-{time.monotonic_ns()}-{k}.json"
            cmd = [sys.executable, "-m", "suspension.cli", "design", "--preset", preset, "--out", str(dest), "-q"]
            runs.append(child(cmd, src, scratch)[:2])
        out[f"design --preset {preset} --out (shipped; best of 3)"] = min(runs, key=lambda r: r[1])
    _, _, stdout = child([sys.executable, "-c", LOADS], src, scratch)
    for name, (first, again, cert) in json.loads(stdout.strip().splitlines()[-1]).items():
        out[f"load {name}: first, two more, certify"] = (first, again, cert)
    return out


def export(rev: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "src"


def fmt(v: tuple[float, ...] | None) -> str:
    if v is None:
        return f"{'-':>26}"
    if len(v) == 2:
        return f"{v[1]:6.2f} CPU s {v[0]:6.2f} wall s".rjust(26)
    return f"{v[0]:6.2f} {v[1]:6.2f} {v[2]:6.2f} CPU s".rjust(26)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"commit to compare with (default {DEFAULT_BASELINE})")
    ap.add_argument("--no-baseline", action="store_true", help="measure this checkout only")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="design-load-") as tmp:
        scratch = Path(tmp)
        trees: dict[str, Path | None] = {"this checkout": None}
        if not args.no_baseline:
            (scratch / "base").mkdir()
            trees[f"baseline {args.baseline}"] = export(args.baseline, scratch / "base")
        table = {label: measure(src, scratch) for label, src in trees.items()}
    rows = list(dict.fromkeys(k for t in table.values() for k in t))
    print(f"{'':<58}" + "".join(f" | {label:>26}" for label in table))
    for row in rows:
        print(f"{row:<58}" + "".join(f" | {fmt(t.get(row))}" for t in table.values()))


if __name__ == "__main__":
    main()
