"""Every script in examples/ runs as a newcomer would run it, exits 0 and writes what it says."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# script -> the files it promises to write under its output folder
WRITES = {
    "simulate.py": ["panels.png"],
    "design_and_certify.py": ["design.json"],
    "custom_controller.py": ["metrics.json"],
    "study.py": ["results.csv", "study.json"],
}


def test_every_example_is_listed():
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(WRITES)


@pytest.mark.parametrize("script", sorted(WRITES))
def test_example_runs(script, tmp_path, monkeypatch):
    out = tmp_path / "out"
    env = {**os.environ, "SUSPENSION_CACHE": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), str(out)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in WRITES[script]:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert "wrote" in proc.stdout
    # nothing written outside the folder given on the command line (the cache aside)
    assert sorted(p.name for p in tmp_path.iterdir()) in (["out"], ["cache", "out"])
    if script == "custom_controller.py":
        table = json.loads((out / "metrics.json").read_text())
        assert table["skyhook"]["rms_body_accel_FR"] < table["passive"]["rms_body_accel_FR"]
