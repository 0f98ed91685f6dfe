"""Every command the README shows runs, as written (but the two set-up commands, ``make demo`` and
``make test``, which CI itself runs). Marked slow (a few minutes: a reproduction and two sweeps);
``.ci/run`` runs the slow tests after ``make test``. Shell blocks run line by line with bash in one scratch folder
(so a command may use a file an earlier one wrote); Python blocks run as scripts there."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from shared import design_cache_dir

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```(\w*)\s*$")


def readme_blocks() -> list[tuple[str, str]]:
    """(language, text) of every fenced block of README.md, in order."""
    blocks, lang, buf = [], None, []
    for line in (ROOT / "README.md").read_text().splitlines():
        m = FENCE.match(line.strip())
        if m and lang is None:
            lang, buf = m.group(1) or "sh", []
        elif line.strip() == "```" and lang is not None:
            blocks.append((lang, "\n".join(buf)))
            lang = None
        elif lang is not None:
            buf.append(line)
    return blocks


def readme_commands() -> list[tuple[str, str]]:
    cmds = []
    for lang, text in readme_blocks():
        if lang == "python":
            cmds.append(("python", text))
        elif lang in ("sh", "bash", "shell", "console"):
            for line in text.splitlines():
                cmd = line.strip()
                if cmd and not cmd.startswith("#") and not cmd.startswith("make "):
                    cmds.append(("sh", cmd))
    return cmds


COMMANDS = readme_commands()


def test_readme_shows_commands():
    kinds = {k for k, _ in COMMANDS}
    assert kinds == {"sh", "python"} and len(COMMANDS) >= 10


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "examples", d / "examples")
    return d


@pytest.mark.slow
@pytest.mark.xdist_group("readme")  # one worker, in order: a command may use a file an earlier one wrote
@pytest.mark.parametrize("kind,cmd", COMMANDS, ids=[c.split("#")[0].strip()[:60] for _, c in COMMANDS])
def test_readme_command_runs_as_written(kind, cmd, workdir, tmp_path_factory):
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.setdefault("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))
    if kind == "python":
        r = subprocess.run([sys.executable, "-c", cmd], cwd=workdir, env=env, capture_output=True, text=True)
    else:
        r = subprocess.run(["bash", "-c", cmd], cwd=workdir, env=env, capture_output=True, text=True)
    assert r.returncode == 0, f"{cmd}\nstdout:\n{r.stdout[-2000:]}\nstderr:\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr
    out = re.search(r"--out\s+(\S+)", cmd)
    if out:
        assert (workdir / out.group(1)).exists(), f"{cmd}: wrote no {out.group(1)}"
