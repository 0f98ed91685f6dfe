"""A first run explains itself (issue 21, item 4): a first run's kernel compile is announced as such, and
each design solve says which of the command's designs it is."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

import suspension.simulation.engine as engine
from suspension.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("cached", [False, True])
def test_a_first_run_says_it_compiles_the_kernels(tmp_path, capsys, monkeypatch, cached):
    asked = []
    monkeypatch.setattr(engine, "kernels_cached", lambda paths, n=1: asked.append((list(paths), n)) or cached)
    assert main(["simulate", "--controller", "backstepping", "--inner", "arc", "--road", "mild", "--duration", "0.1",
                 "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert asked == [(["stepped"], 1)]  # backstepping runs on the stepped driver
    line = "compiling the simulation kernels (first run only: about 30 s of CPU"
    assert (line in err) is not cached
    assert "simulating" not in err


def test_the_compile_check_reads_numbas_cache(tmp_path):
    """Against a fresh numba cache: nothing is cached, so a first run is announced."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = "from suspension.simulation.engine import kernels_cached; print(kernels_cached(['fused', 'stepped']))"
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "False"
    with pytest.raises(Exception, match="must be 'fused' or 'stepped'"):
        engine.kernels_cached(["numpy"])


@pytest.mark.slow
def test_after_the_first_run_the_kernels_are_cached(tmp_path):
    """A real first run (about 30 CPU s of compile): announced, and after it the cache says so."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    r = subprocess.run([sys.executable, "-m", "suspension.cli", "simulate", "--road", "mild", "--duration", "0.05",
                        "--out", str(tmp_path / "run")], env=env, capture_output=True, text=True, check=True)
    assert "compiling the simulation kernels (first run only" in r.stderr
    code = "from suspension.simulation.engine import kernels_cached; print(kernels_cached(['fused']))"
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip() == "True"


def test_each_design_solve_says_which_of_the_commands_designs_it_is(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path / "cache"))  # empty: hinf's design is solved here
    # the heavy car: no design ships for it, so fuzzy-hinf's would be solved too; only hinf is listed
    assert main(["compare", "--controllers", "passive,hinf", "--preset", "paper", "--config",
                 str(ROOT / "examples" / "heavy-car.toml"), "--road", "mild", "--duration", "0.1",
                 "--out", str(tmp_path / "cmp")]) == 0
    err = capsys.readouterr().err
    assert "solving design 1 of 1 (paper-single, hinf; once: it is cached afterwards) ..." in err
    assert "computing the" not in err


def test_the_note_numbers_a_design_among_the_listed_ones():
    import argparse
    from types import SimpleNamespace

    from suspension.cli import _solve_note

    lines = []
    args = argparse.Namespace(quiet=False)
    import suspension.cli as cli

    old = cli._info
    cli._info = lambda a, text, err=False: lines.append(text)
    try:
        note = _solve_note(args, ["passive", "fuzzy-hinf", "lqr", "hinf"])
        note(SimpleNamespace(name="balanced-single", rules=[0]))
        note(SimpleNamespace(name="balanced", rules=list(range(16))))
    finally:
        cli._info = old
    assert lines == ["solving design 2 of 2 (balanced-single, hinf; once: it is cached afterwards) ...",
                     "solving design 1 of 2 (balanced, fuzzy-hinf; once: it is cached afterwards) ..."]


def test_a_sweeps_design_solves_are_numbered(tmp_path, monkeypatch):
    """The parent's design solves are logged as "solving design k of n" (the solve itself stood in for:
    a design for a car of its own takes a minute)."""
    import suspension.registry as registry
    from suspension.studies.study import parse_study
    from suspension.studies.sweep import run_study

    real = registry.design_for

    def design_for(name, cfg, **kw):
        if kw.get("on_solve") is not None:
            kw["on_solve"](SimpleNamespace(name=f"stand-in-{name}", rules=[0] * registry.DESIGN_RULES[name]))
        return real(name, cfg, **{k: v for k, v in kw.items() if k != "on_solve"})

    monkeypatch.setattr(registry, "design_for", design_for)
    s = parse_study({"study": {"duration_s": 0.02}, "parameters": {"controller": ["hinf", "fuzzy-hinf", "lqr"],
                                                                   "road.height_m": 0.02}})
    lines: list[str] = []
    run_study(s, tmp_path / "sw", executor="serial", progress=False, log=lines.append)
    assert ("solving design 1 of 2 (stand-in-fuzzy-hinf, fuzzy-hinf) for the study's design plant (once: it is cached"
            " afterwards) ...") in lines
    assert ("solving design 2 of 2 (stand-in-hinf, hinf) for the study's design plant (once: it is cached"
            " afterwards) ...") in lines
