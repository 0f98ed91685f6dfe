"""Time ``suspension design`` of the default preset for a family of cars, and of the paper and physical
presets, for this checkout and a baseline commit in the same run.

Each design is ``suspension design [--config CAR | --preset P] --no-cache --out FILE`` in a fresh process;
the figures are the child's CPU seconds (user + sys: the machine may be shared, CPU does not depend on its
load) and wall seconds, whether it certified, and the comfort gain's mean Wk ratio to the passive car over
the design speeds and corners (the design record's ``synthesis.comfort.ratios.wk``). The baseline is another
commit's ``src`` exported to a temporary directory (git archive) and put first on ``PYTHONPATH``, as
``benchmarks/startup.py`` does. Targets (issues 18 and 19): every car <= 10 s, physical <= 10 s, paper with
its certificate <= 2 s, on 2 cores.

    .venv/bin/python benchmarks/design_family.py [--baseline REV | --no-baseline] [--only NAME,...] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "9211a51"

# the car family of tests/test_balanced.py, and Table 2's car with a symmetric track and a centimetre off it
VAN = {"sprung_mass_kg": 2900.0, "pitch_inertia_kgm2": 5500.0, "roll_inertia_kgm2": 1500.0, "a_m": 1.6, "b_m": 1.9,
       "c_m": 0.85, "d_m": 0.85, "spring_front_npm": 40000.0, "spring_rear_npm": 40000.0,
       "damper_front_nspm": 3500.0, "damper_rear_nspm": 4000.0, "unsprung_front_kg": 80.0,
       "unsprung_rear_kg": 90.0, "tyre_front_npm": 300000.0, "tyre_rear_npm": 300000.0, "rattle_limit_m": 0.12}
CASES: dict[str, tuple[str, object]] = {
    "compact": ("config", ROOT / "examples" / "compact-car.toml"),
    "suv": ("config", ROOT / "examples" / "suv.toml"),
    "van": ("config", VAN),
    "heavy": ("config", ROOT / "examples" / "heavy-car.toml"),
    "table2-symmetric-0.75": ("config", {"c_m": 0.75, "d_m": 0.75}),
    "table2-symmetric-0.70": ("config", {"c_m": 0.7, "d_m": 0.7}),
    "table2-0.70/0.71": ("config", {"c_m": 0.7, "d_m": 0.71}),
    "table2": ("config", None),
    "preset paper": ("preset", "paper"),
    "preset physical": ("preset", "physical"),
}


def config_file(name: str, vehicle: object, scratch: Path) -> Path | None:
    if vehicle is None or isinstance(vehicle, Path):
        return vehicle
    path = scratch / (name.replace("/", "_") + ".toml")
    path.write_text("[vehicle]\n" + "".join(f"{k} = {v!r}\n" for k, v in vehicle.items()))
    return path


def design(src: Path | None, name: str, scratch: Path) -> dict:
    kind, what = CASES[name]
    out = scratch / f"{name.replace('/', '_').replace(' ', '_')}-{time.monotonic_ns()}.json"
    args = ["--preset", str(what)] if kind == "preset" else []
    cfg = config_file(name, what, scratch) if kind == "config" else None
    if cfg is not None:
        args += ["--config", str(cfg)]
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["SUSPENSION_CACHE"] = str(scratch / "no-cache")
    env.setdefault("MPLBACKEND", "Agg")
    cmd = [sys.executable, "-m", "suspension.cli", "design", *args, "--no-cache", "--out", str(out)]
    # the child's own CPU (its rusage), not this process's children's sum, so parallel jobs do not mix
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=scratch, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, _, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.stdout.read(), proc.stderr.read()
    res = {"cpu_s": ru.ru_utime + ru.ru_stime, "wall_s": wall, "certified": "certified: yes" in stdout}
    if out.exists():
        data = json.loads(out.read_text())
        wk = (data.get("synthesis") or {}).get("comfort", {}).get("ratios", {}).get("wk")
        if wk is not None:
            res["wk_mean"] = sum(map(sum, wk)) / sum(map(len, wk))
    else:
        res["error"] = (stderr or stdout).strip().splitlines()[-1:] or ["failed"]
    return res


def export(rev: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "src"


def fmt(r: dict | None) -> str:
    if r is None:
        return f"{'-':>30}"
    wk = f"{r['wk_mean']:.4f}" if "wk_mean" in r else "-"
    cert = "yes" if r["certified"] else "NO"
    return f"{r['cpu_s']:7.1f} {r['wall_s']:7.1f} {cert:>4} {wk:>7}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"commit to compare with (default {DEFAULT_BASELINE})")
    ap.add_argument("--no-baseline", action="store_true", help="measure this checkout only")
    ap.add_argument("--only", help="comma-separated case names (default: all): " + ", ".join(CASES))
    ap.add_argument("--jobs", type=int, default=1, help="designs run at once (default 1)")
    args = ap.parse_args()
    names = list(CASES) if not args.only else [n.strip() for n in args.only.split(",")]
    unknown = [n for n in names if n not in CASES]
    if unknown:
        ap.error(f"--only: unknown case(s) {', '.join(unknown)}; choose from {', '.join(CASES)}")
    with tempfile.TemporaryDirectory(prefix="design-family-") as tmp:
        scratch = Path(tmp)
        trees = {"this checkout": None}
        if not args.no_baseline:
            (scratch / "base").mkdir()
            trees[f"baseline {args.baseline}"] = export(args.baseline, scratch / "base")
        jobs = [(label, src, name) for name in names for label, src in trees.items()]
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            results = list(pool.map(lambda j: design(j[1], j[2], scratch), jobs))
        table = {(label, name): r for (label, _, name), r in zip(jobs, results, strict=True)}
    labels = list(trees)
    head = "".join(f" | {lab:>30}" for lab in labels)
    print(f"suspension design --no-cache: CPU s, wall s, certified, comfort gain's mean Wk ratio\n{'case':<24}{head}")
    print(f"{'':<24}" + "".join(f" | {'CPU s':>7} {'wall s':>7} {'cert':>4} {'Wk':>7}" for _ in labels))
    for name in names:
        print(f"{name:<24}" + "".join(f" | {fmt(table.get((lab, name)))}" for lab in labels))
        for lab in labels:
            r = table.get((lab, name))
            if r and "error" in r:
                print(f"    {lab}: {r['error'][0]}")


if __name__ == "__main__":
    main()
