"""The designs shipped as package data (suspension.design.shipped): one for every spec the default
config asks for, found by the cache's key before any solve, checked like any design file, written by
``design --out`` without a solve, and (slow) the same gains as a fresh solve."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from suspension.cli import main
from suspension.design import DesignCache, load_design, preset_spec, spec_hash
from suspension.design import shipped as shipped_mod
from suspension.design.presets import PRESETS
from suspension.design.shipped import SHIPPED_DIR, missing_and_stale, shipped_name, shipped_specs
from suspension.exceptions import NotCertifiedError
from suspension.model.params import Config
from suspension.registry import DESIGN_RULES, design_spec


def _no_solve(monkeypatch):
    monkeypatch.setattr("suspension.design.solve.synthesize", lambda *a, **k: pytest.fail("solved"))


def test_every_shipped_spec_has_its_file_and_no_file_is_stale():
    missing, stale = missing_and_stale()
    assert (missing, stale) == ([], []), ("regenerate with: python scripts/ship_designs.py --write", missing, stale)
    script = Path(__file__).resolve().parents[1] / "scripts" / "ship_designs.py"
    proc = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert proc.returncode == 0 and "every shipped design is in" in proc.stdout, proc.stdout + proc.stderr


def test_the_shipped_keys_are_the_ones_the_registry_and_the_tradeoff_ask_for():
    cfg = Config()
    shipped = {spec_hash(cfg.vehicle, s) for s in shipped_specs()}
    asked = {spec_hash(cfg.vehicle, design_spec(name, cfg, p)) for name in DESIGN_RULES for p in PRESETS}
    paper = design_spec("fuzzy-hinf", cfg, "paper")
    asked.add(spec_hash(cfg.vehicle, replace(paper, common_lyapunov=False)))  # the trade-off's per-rule form
    assert asked == shipped
    assert len(list(SHIPPED_DIR.glob("design-*.json"))) == len(shipped) == 9


def test_a_cache_uses_the_shipped_design_checked_and_writes_nothing(tmp_path, monkeypatch):
    _no_solve(monkeypatch)
    cache = DesignCache(tmp_path / "cache")
    cfg = Config()
    for name in DESIGN_RULES:
        for p in PRESETS:
            spec = design_spec(name, cfg, p)
            d = cache.get_or_solve(cfg.vehicle, spec)
            assert d.certified and d.n_rules == DESIGN_RULES[name]
            assert Path(d.source_path) == SHIPPED_DIR / shipped_name(cfg.vehicle, spec)
    per_rule = replace(design_spec("fuzzy-hinf", cfg, "paper"), common_lyapunov=False)
    assert not cache.get_or_solve(cfg.vehicle, per_rule, uncertified_ok=True).certified
    with pytest.raises(NotCertifiedError, match="never used"):  # shipped, re-certified, uncertified: not solved again
        cache.get_or_solve(cfg.vehicle, per_rule)
    assert not (tmp_path / "cache").exists()


def test_no_shipped_design_for_another_car_or_with_shipped_off(tmp_path):
    cfg = Config.from_dict({"vehicle": {"sprung_mass_kg": 1500.0}})
    spec = design_spec("fuzzy-hinf", cfg, "paper")
    assert DesignCache(tmp_path).shipped_path_for(cfg.vehicle, spec) is None
    assert DesignCache(tmp_path).lookup(cfg.vehicle, spec) is None
    default = Config()
    assert DesignCache(tmp_path, shipped=False).lookup(default.vehicle, preset_spec("paper")) is None


def test_a_tampered_shipped_design_is_never_used(tmp_path, monkeypatch):
    cfg = Config()
    spec = preset_spec("paper")
    raw = json.loads((SHIPPED_DIR / shipped_name(cfg.vehicle, spec)).read_text())
    raw["gains"] = (-50 * np.array(raw["gains"])).tolist()
    fake_dir = tmp_path / "shipped"
    fake_dir.mkdir()
    (fake_dir / shipped_name(cfg.vehicle, spec)).write_text(json.dumps(raw))
    monkeypatch.setattr(shipped_mod, "SHIPPED_DIR", fake_dir)

    class Solved(Exception):
        pass

    def fake_synthesize(*args, **kwargs):
        raise Solved

    monkeypatch.setattr("suspension.design.solve.synthesize", fake_synthesize)
    assert DesignCache(tmp_path / "cache").lookup(cfg.vehicle, spec) is None
    with pytest.raises(Solved):  # refused on load (re-certified), so it is solved instead
        DesignCache(tmp_path / "cache").get_or_solve(cfg.vehicle, spec)


def test_design_out_writes_the_shipped_design_without_solving(tmp_path, monkeypatch, capsys):
    _no_solve(monkeypatch)
    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "paper.json"
    assert main(["design", "--preset", "paper", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "shipped with the package" in cap.err and "not solved again" in cap.err
    assert "certified: yes" in cap.out and "when it was solved" in cap.out
    spec = design_spec("fuzzy-hinf", Config(), "paper")
    assert out.read_bytes() == (SHIPPED_DIR / shipped_name(Config().vehicle, spec)).read_bytes()
    assert load_design(out, Config().vehicle).certified


def test_design_out_writes_a_cached_design_without_solving(tmp_path, monkeypatch, capsys):
    # a design in the cache (here: a copy of a shipped file under the cache's name) is used first
    cfg = Config()
    spec = design_spec("fuzzy-hinf", cfg, "physical")
    cache = DesignCache(tmp_path / "cache")
    cache.path.mkdir()
    shutil.copyfile(SHIPPED_DIR / shipped_name(cfg.vehicle, spec), cache.path_for(cfg.vehicle, spec))
    monkeypatch.setenv("SUSPENSION_CACHE", str(cache.path))
    _no_solve(monkeypatch)
    out = tmp_path / "physical.json"
    assert main(["design", "--preset", "physical", "--out", str(out)]) == 0
    assert "from the cache" in capsys.readouterr().err
    assert out.read_bytes() == cache.path_for(cfg.vehicle, spec).read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("spec", shipped_specs(), ids=lambda s: f"{s.name}{'' if s.common_lyapunov else '-per-rule'}")
def test_a_fresh_solve_gives_the_shipped_gains(spec):
    from suspension.design import synthesize

    cfg = Config()
    fresh = synthesize(cfg.vehicle, spec)
    shipped = load_design(SHIPPED_DIR / shipped_name(cfg.vehicle, spec), cfg.vehicle, uncertified_ok=True)
    assert fresh.certified == shipped.certified
    scale = np.abs(shipped.gains).max()
    np.testing.assert_allclose(fresh.gains, shipped.gains, rtol=0, atol=1e-6 * scale)
    assert fresh.gamma == pytest.approx(shipped.gamma, rel=1e-6)
