"""A sweep's memory against the length of its runs: peak RSS flat in the number of steps.

One scenario (passive car, a 0.02 m bump, ideal actuator) swept serially (``--workers 1``, so
the one process does everything) for each duration, in a fresh process each time; the peak RSS
of that process is read from the rusage of a wrapper that does nothing else. The shortest run is
the baseline: the figure is the growth over it, per million steps. A sweep holds per scenario
only its state, its streamed metrics and one block of road samples (plus road tables up to
``ROAD_TABLE_BYTES`` per chunk), so the growth must be near zero; before issue 20 the road table,
the sample times and the tabulation grid took about 270 bytes a step (1e8 steps: 27 GB).

Run::

    .venv/bin/python benchmarks/sweep_memory.py [--durations 10,1000,4000,10000] [--dt 0.001]

Target: growth below 5 MB per million steps (10 MB over the longest run).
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
         " print('MAXRSS', u.ru_maxrss, 'CPU', u.ru_utime + u.ru_stime, file=sys.stderr); sys.exit(r)")
STUDY = """[study]
name = "long"
duration_s = {duration}
dt_s = {dt}
[parameters]
"road.kind" = "bump"
"road.height_m" = 0.02
"""


def _run(study: Path, out: Path) -> tuple[float, float, float]:
    cmd = [sys.executable, "-m", "suspension.cli", "sweep", str(study), "--out", str(out), "--workers", "1",
           "--no-progress", "--quiet"]
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _WRAP, *cmd], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    m = re.search(r"MAXRSS (\d+) CPU ([0-9.]+)", r.stderr)
    return wall, int(m.group(1)) / 1024, float(m.group(2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", default="10,1000,4000,10000", help="simulated seconds, comma-separated")
    ap.add_argument("--dt", type=float, default=0.001, help="RK4 step, s")
    args = ap.parse_args()
    durations = [float(d) for d in args.durations.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, d in enumerate(durations):
            study = Path(tmp) / f"long-{i}.toml"
            study.write_text(STUDY.format(duration=d, dt=args.dt))
            wall, rss_mb, cpu = _run(study, Path(tmp) / f"out-{i}")
            rows.append((d, round(d / args.dt), wall, cpu, rss_mb))
    base_steps, base_rss = rows[0][1], rows[0][4]
    print("| duration s | steps | wall s | CPU s | peak RSS MB | growth over the first, MB per 1e6 steps |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for d, steps, wall, cpu, rss in rows:
        growth = (rss - base_rss) / max(steps - base_steps, 1) * 1e6 if steps > base_steps else 0.0
        worst = max(worst, growth)
        print(f"| {d:g} | {steps:.3g} | {wall:.1f} | {cpu:.1f} | {rss:.0f} | {growth:+.2f} |")
    print(f"worst growth {worst:+.2f} MB per 1e6 steps (target < 5; before the fix about +270)")


if __name__ == "__main__":
    main()
