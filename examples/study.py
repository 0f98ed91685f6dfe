"""Run a small grid study through the library API: two controllers over three bump heights.

    python examples/study.py OUT_DIR

Writes OUT_DIR/results.csv (one row per scenario) and the run's bookkeeping (study.json, chunks/,
summary.png). The same study as a TOML file runs with ``suspension sweep FILE --out DIR``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from suspension.studies.study import parse_study
from suspension.studies.sweep import run_study

STUDY = {
    "study": {"name": "bump height (example)", "kind": "grid", "duration_s": 1.0, "chunk_size": 6},
    "parameters": {
        "controller": ["passive", "lqr"],
        "inner": "ideal",
        "road.kind": "bump",
        "road.height_m": [0.03, 0.06, 0.09],
    },
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder for the run (created; must be new or this study's)")
    args = ap.parse_args()

    study = parse_study(STUDY)  # every scenario is checked here, before anything runs
    print(f"{len(study.scenarios)} scenarios, swept: {', '.join(study.swept)}")
    table = run_study(study, args.out, executor="serial", progress=False, log=print)
    lines = table.read_text().splitlines()
    print(lines[0].split(",")[:6], "...")
    print(f"wrote {table} ({len(lines) - 1} rows)")


if __name__ == "__main__":
    main()
