"""Studies end to end: simulated seconds per wall second, batched against one by one.

Each study runs twice, each time in a fresh process with a cold process pool (spawned workers
that import the package and load the compiled kernels from numba's cache):

``batched``   the CLI's own path, ``python -m suspension.cli sweep STUDY --out DIR``;
``one-by-one`` the same study through :func:`suspension.studies.sweep.run_study` with
               ``batched=False``: every scenario alone through the same drivers (the reference).

Both tables (``results.csv``) must be byte-identical. The wall time covers everything the user
waits for: interpreter start, parsing and validating the study, loading the designs, the pool,
the chunks, the table and the plot. CPU s is user + system time of every process of the run (on a
shared machine, simulated s per CPU s is the figure that does not depend on the load). Peak RSS
is the largest single process (parent or worker).

Run::

    SUSPENSION_CACHE=.design-cache .venv/bin/python benchmarks/sweep.py [--workers 2] [--skip-alone]
        [--alone-max 200] [--only montecarlo]

Studies: ``examples/bump-height.toml``, ``examples/montecarlo.toml`` as shipped, and the same
Monte Carlo study with 2000 samples. Targets (issue 10, 2 cores): >= 150 simulated s per wall s
for the shipped Monte Carlo study, >= 600 for 2000 samples, tables identical.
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

# A fresh interpreter per measurement: its children's peak RSS (the CLI and its pool workers) is
# read from the rusage of a wrapper that does nothing else.
_WRAP = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]).returncode;"
         " u = resource.getrusage(resource.RUSAGE_CHILDREN);"
         " print('MAXRSS', u.ru_maxrss, 'CPU', u.ru_utime + u.ru_stime, file=sys.stderr); sys.exit(r)")
_ALONE = ("import sys; from suspension.studies.study import load_study; from suspension.studies.sweep import run_study;"
          " run_study(load_study(sys.argv[1]), sys.argv[2], workers=int(sys.argv[3]), progress=False, batched=False)")


def _run(cmd: list[str]) -> tuple[float, float, float]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _WRAP, *cmd], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    m = re.search(r"MAXRSS (\d+) CPU ([0-9.]+)", r.stderr)
    return wall, int(m.group(1)) / 1024, float(m.group(2))


def _studies(tmp: Path) -> list[tuple[str, Path]]:
    mc = (ROOT / "examples/montecarlo.toml").read_text()
    big = tmp / "montecarlo-2000.toml"
    big.write_text(re.sub(r"(?m)^samples = \d+$", "samples = 2000", mc))
    return [("bump-height", ROOT / "examples/bump-height.toml"), ("montecarlo", ROOT / "examples/montecarlo.toml"),
            ("montecarlo-2000", big)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-alone", action="store_true", help="only the batched path")
    ap.add_argument("--alone-max", type=int, default=200,
                    help="run the one-by-one path only for studies of at most this many scenarios (default 200)")
    ap.add_argument("--only", help="run only the study of this name (bump-height, montecarlo, montecarlo-2000)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    from suspension.studies.study import load_study

    print(f"{'study':<16} {'path':<10} {'scenarios':>9} {'sim s':>8} {'wall s':>7} {'sim s/wall s':>12}"
          f" {'CPU s':>7} {'sim s/CPU s':>11} {'peak RSS MB':>11}  table")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for name, path in _studies(tmp):
            if args.only and name != args.only:
                continue
            study = load_study(path)
            sim_s = len(study.scenarios) * study.duration_s
            out_b, out_a = tmp / f"{name}-batched", tmp / f"{name}-alone"
            runs = [("batched", [sys.executable, "-m", "suspension.cli", "sweep", str(path), "--out", str(out_b),
                                 "--workers", str(args.workers), "--no-progress"])]
            if not args.skip_alone and len(study.scenarios) <= args.alone_max:
                runs.append(("one-by-one", [sys.executable, "-c", _ALONE, str(path), str(out_a), str(args.workers)]))
            for label, cmd in runs:
                wall, rss, cpu = _run(cmd)
                same = ""
                if label == "one-by-one":
                    same = "identical" if (out_a / "results.csv").read_bytes() == (out_b / "results.csv").read_bytes() \
                        else "DIFFERS"
                print(f"{name:<16} {label:<10} {len(study.scenarios):>9} {sim_s:>8.0f} {wall:>7.2f}"
                      f" {sim_s / wall:>12.0f} {cpu:>7.2f} {sim_s / cpu:>11.0f} {rss:>11.0f}  {same}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
