"""Every command the README shows runs, as written (but the two set-up commands, ``make demo`` and
``make test``, which CI itself runs). Marked slow (a few minutes: a reproduction and two sweeps);
``.ci/run`` runs the slow tests after ``make test``. Shell blocks run line by line with bash in a scratch folder
(one per test worker; a command that uses a file an earlier one wrote runs after it, on its worker); Python
blocks run as scripts there."""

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


def _writes(cmd: str) -> set[str]:
    """The paths a shell command writes: its ``--out`` and a ``>`` redirection."""
    words = cmd.split("#")[0].split()
    return {words[i + 1] for i, w in enumerate(words[:-1]) if w in ("--out", ">")}


def _groups(commands: list[tuple[str, str]]) -> list[str | None]:
    """One xdist group per file a command writes and a later command reads (that pair runs on one
    worker, in order); None for a command that needs nothing another one wrote (any worker)."""
    groups: list[str | None] = [None] * len(commands)
    written: dict[str, int] = {}
    for i, (kind, cmd) in enumerate(commands):
        if kind == "sh":
            for word in cmd.split("#")[0].split():
                if word in written and word not in _writes(cmd):
                    groups[i] = groups[written[word]] = f"readme:{word}"
            for path in _writes(cmd):
                written[path] = i
    return groups


GROUPS = _groups(COMMANDS)


def test_readme_shows_commands():
    kinds = {k for k, _ in COMMANDS}
    assert kinds == {"sh", "python"} and len(COMMANDS) >= 10


def _venv() -> Path:
    """The virtual environment the tests run in (``make`` makes it ``.venv``): not resolved, a venv's
    python is a link to the base interpreter."""
    return Path(sys.executable).parent.parent


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "examples", d / "examples")
    # the README's `source .venv/bin/activate` and `.venv/bin/suspension` run as written: .venv here is
    # the environment the tests run in (the checkout's .venv under make)
    if (_venv() / "bin" / "activate").exists():
        (d / ".venv").symlink_to(_venv(), target_is_directory=True)
    return d


def test_a_command_that_reads_another_ones_file_runs_after_it_on_its_worker():
    cmds = [("sh", "suspension design --out design.json"), ("sh", "suspension modes"),
            ("sh", "suspension simulate --design design.json --out runs/x")]
    assert _groups(cmds) == ["readme:design.json", None, "readme:design.json"]
    by_cmd = dict(zip((c for _, c in COMMANDS), GROUPS, strict=True))
    assert by_cmd["suspension design --out design.json                 # the default design, certified"
                  " independently"] == "readme:design.json"


# A command that needs a file an earlier one wrote runs on that one's worker, after it (its group);
# the others run on any worker, each worker in its own copy of the scratch folder.
@pytest.mark.slow
@pytest.mark.parametrize("kind,cmd", [pytest.param(k, c, marks=[pytest.mark.xdist_group(g)] if g else [])
                                      for (k, c), g in zip(COMMANDS, GROUPS, strict=True)],
                         ids=[c.split("#")[0].strip()[:60] for _, c in COMMANDS])
def test_readme_command_runs_as_written(kind, cmd, workdir, tmp_path_factory):
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["SUSPENSION_CACHE"] = str(design_cache_dir(tmp_path_factory))
    if kind == "python":
        r = subprocess.run([sys.executable, "-c", cmd], cwd=workdir, env=env, capture_output=True, text=True)
    else:
        r = subprocess.run(["bash", "-c", cmd], cwd=workdir, env=env, capture_output=True, text=True)
    assert r.returncode == 0, f"{cmd}\nstdout:\n{r.stdout[-2000:]}\nstderr:\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr
    out = re.search(r"--out\s+(\S+)", cmd)
    if out:
        assert (workdir / out.group(1)).exists(), f"{cmd}: wrote no {out.group(1)}"


@pytest.mark.slow
def test_first_five_minutes_says_what_its_commands_print(tmp_path, capsys, monkeypatch, tmp_path_factory):
    """The numbers the README's first five minutes quote are what the commands print."""
    from suspension.cli import main

    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))
    text = " ".join((ROOT / "README.md").read_text().split("## Set up")[0].split())
    assert main(["modes"]) == 0
    out = capsys.readouterr().out
    freqs = [float(line.split()[1]) for line in out.splitlines()[1:]]
    assert f"heave {freqs[0]:.3f} Hz, pitch {freqs[1]:.3f} Hz, roll {freqs[2]:.3f} Hz" in text
    assert main(["simulate", "--controller", "fuzzy-hinf", "--inner", "arc", "--road", "mild", "--duration", "2",
                 "--out", str(tmp_path / "first")]) == 0
    out = capsys.readouterr().out
    peak = re.search(r"peak deflection ([0-9.]+) m", out).group(1)
    acc = re.search(r"RMS FR body accel ([0-9.]+) m/s\^2", out).group(1)
    assert f"peak deflection {float(peak):.3f} m" in text and f"RMS FR body acceleration {acc} m/s²" in text
    assert "bump-stop contacts 0" in out and "no bump-stop contact" in text
    assert main(["compare", "--controllers", "passive,lqr,fuzzy-hinf", "--road", "mild", "--duration", "2",
                 "--out", str(tmp_path / "cmp")]) == 0
    accs = re.findall(r"RMS FR body accel ([0-9.]+) m/s\^2", capsys.readouterr().out)
    assert f"RMS FR body acceleration {accs[0]}, {accs[1]} and {accs[2]} m/s²" in text
