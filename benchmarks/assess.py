"""CPU time of the whole assess battery (issue 18: two controllers in about a minute on 2 cores).

Runs ``suspension assess --controllers passive,fuzzy-hinf --inner arc --out DIR`` (the full battery,
or ``--quick``) in a fresh process, twice: the first run may load the compiled kernels from numba's
cache (or compile them once), the second is the steady figure. Prints, per run, the wall time and
the CPU seconds (user + system of the process and its children: the figure that does not depend
on the machine's load), the simulated seconds of the battery and simulated seconds per CPU second,
and, as the baseline in the same run, ``suspension compare`` of the same controllers on one
condition of the battery (ISO C at 20 m/s) run for 2 s and for 22 s: the difference is its CPU
cost per simulated second (start-up and design loading cancel), and the battery one ``compare``
at a time would cost about one 2 s run per condition plus that cost times the simulated time.

Run::

    SUSPENSION_CACHE=/path/to/cache .venv/bin/python benchmarks/assess.py [--quick] [--controllers LIST]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_WRAP = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]).returncode;"
         " u = resource.getrusage(resource.RUSAGE_CHILDREN);"
         " print('CPU', u.ru_utime + u.ru_stime, file=sys.stderr); sys.exit(r)")


def _run(cmd: list[str]) -> tuple[float, float]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _WRAP, *cmd], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return wall, float(re.search(r"CPU ([0-9.]+)", r.stderr).group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the quick battery instead of the full one")
    ap.add_argument("--controllers", default="passive,fuzzy-hinf")
    ap.add_argument("--inner", default="arc")
    args = ap.parse_args()
    from suspension.studies.assess import battery

    conds = battery(args.quick)
    n_ctrl = len(set(args.controllers.split(",")) | {"passive"})
    sim_s = n_ctrl * sum(c.duration_s for c in conds)
    cli = [sys.executable, "-m", "suspension.cli", "--quiet"]
    print(f"battery: {len(conds)} conditions x {n_ctrl} controllers, {sim_s:.0f} simulated s, inner {args.inner}")
    with tempfile.TemporaryDirectory() as tmp:
        for k in (1, 2):
            out = Path(tmp) / f"run{k}"
            cmd = [*cli, "assess", "--controllers", args.controllers, "--inner", args.inner, "--out", str(out)]
            wall, cpu = _run(cmd + (["--quick"] if args.quick else []))
            print(f"assess run {k}: wall {wall:6.1f} s, CPU {cpu:6.1f} s (user+sys), {sim_s / cpu:6.1f} simulated s"
                  " per CPU s")
        # the baseline: compare (engine.simulate, every signal recorded) at two lengths, so the
        # interpreter's start-up and the design's loading cancel: CPU s per simulated s of a run
        cpu = {}
        for one in (2.0, 22.0):
            cmd = [*cli, "compare", "--controllers", args.controllers, "--inner", args.inner, "--road", "iso8608:C",
                   "--speed", "20", "--duration", f"{one:g}", "--out", str(Path(tmp) / f"cmp{one:g}")]
            cpu[one] = _run(cmd)[1]
        per = max(cpu[22.0] - cpu[2.0], 0.0) / (n_ctrl * 20.0)  # CPU s per simulated s, start-up cancelled
        print(f"baseline, compare on ISO C at 20 m/s: CPU {cpu[2.0]:.1f} s (2 s run), {cpu[22.0]:.1f} s (22 s run);"
              f" the battery one compare a condition: about {cpu[2.0] * len(conds) + per * sim_s:.0f} CPU s")

if __name__ == "__main__":
    main()
