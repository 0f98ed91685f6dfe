"""One registry of names, one controller protocol, a library that never prints and whose errors
name its own parameters (the CLI adds its flags)."""

import ast
from pathlib import Path

import numpy as np
import pytest

from shared import design_cache_dir
from suspension.controllers.base import Observation
from suspension.design import DesignCache, preset_spec
from suspension.exceptions import ParameterError
from suspension.model.batch import CarBatch
from suspension.model.params import Config
from suspension.registry import CONTROLLERS, DESIGN_RULES, INNER, design_for, make_controller, make_inner

SRC = Path(__file__).resolve().parents[1] / "src" / "suspension"


def test_the_studies_use_the_registrys_names():
    from suspension.studies import study

    assert study.CONTROLLERS is CONTROLLERS and study.INNERS is INNER


def test_every_controller_satisfies_the_outer_controller_protocol(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))
    cfg = Config()
    car = CarBatch([cfg.vehicle, cfg.vehicle])
    rng = np.random.default_rng(0)
    obs = Observation(0.0, 1e-3 * rng.standard_normal((2, 14)), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    for name in CONTROLLERS:
        design = design_for(name, cfg, cache=DesignCache.from_environment()) if name in DESIGN_RULES else None
        ctrl = make_controller(name, cfg, design=design)
        assert isinstance(ctrl.name, str) and ctrl.name == name
        u = ctrl(obs, car)
        assert u.shape == (2, 4) and np.all(np.isfinite(u)), name
    for name in INNER:
        make_inner(name, cfg)


def _calls(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Name) and f.id == "print":
                yield "print("
            if isinstance(f, ast.Attribute) and f.attr == "write" and isinstance(f.value, ast.Attribute) \
                    and f.value.attr in ("stdout", "stderr"):
                yield f"sys.{f.value.attr}.write"


def test_the_library_never_prints():
    found = [f"{p.relative_to(SRC)}: {c}" for p in SRC.rglob("*.py") if p.name != "cli.py"
             for c in _calls(ast.parse(p.read_text(encoding="utf-8")))]
    assert found == []


@pytest.mark.parametrize("call, field", [
    (lambda: preset_spec("x"), "preset = 'x'"),
    (lambda: make_controller("nope", Config()), "controller = 'nope'"),
    (lambda: make_inner("nope", Config()), "inner = 'nope'"),
    (lambda: design_for("fuzzy-hinf", Config(), design_path="d.json", preset="paper"), "preset = 'paper'"),
])
def test_library_errors_name_library_parameters_not_cli_flags(call, field):
    with pytest.raises(ParameterError) as exc:
        call()
    assert str(exc.value).startswith(field) and "--" not in str(exc.value)
