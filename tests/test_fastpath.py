"""The compiled closed loop agrees with the numpy engine."""

import numpy as np
import pytest

from shared import design_cache_dir
from suspension import Config, VehicleParams, preset
from suspension.design import DesignCache
from suspension.exceptions import ParameterError
from suspension.model.road import ISO8608Road
from suspension.registry import design_for, make_controller, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.fastpath import RECORDED, simulate_fast


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(design_cache_dir(tmp_path_factory)))


@pytest.mark.parametrize("law", ["arc", "backstepping"])
def test_fast_path_matches_numpy_engine(law):
    cfg = Config()
    design = design_for("fuzzy-hinf", cfg, cache=DesignCache.from_environment())
    ctrl = make_controller("fuzzy-hinf", cfg, design=design)
    inner = make_inner(law, cfg)
    roads = [preset("mild"), preset("malevolent"), ISO8608Road("D", seed=2, length_m=100)]
    vehicles = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0), VehicleParams(rattle_limit_m=0.05)]
    ref = simulate(vehicles, roads, ctrl, inner, duration_s=2.0)
    fast = simulate_fast(vehicles, roads, ctrl, inner, duration_s=2.0)
    assert (np.abs(ref["deflection"]) > 0.05).any()  # bump stops in play
    for name in RECORDED:
        err = np.abs(fast[name] - ref[name]).max() / np.abs(ref[name]).max()
        assert err < 1e-9, (name, err)


def test_streaming_metrics_equal_metrics_of_the_recorded_run():
    from suspension.simulation.metrics import metrics

    cfg = Config()
    # the paper preset: it hits the stops on the malevolent bump, so the contact count is exercised
    design = design_for("fuzzy-hinf", cfg, preset="paper", cache=DesignCache.from_environment())
    ctrl, inner = make_controller("fuzzy-hinf", cfg, design=design), make_inner("arc", cfg)
    roads = [preset("mild"), preset("malevolent")]
    out = simulate_fast(VehicleParams(), roads, ctrl, inner, duration_s=2.0, record=False)
    assert set(out) == {"x", "s", "metrics", "status"} and out["x"].shape == (2, 14)
    assert out["status"] == ["ok", "ok"]
    ref = simulate(VehicleParams(), roads, ctrl, inner, duration_s=2.0)
    for i in range(2):
        want = metrics(ref, i)
        for key, value in out["metrics"][i].items():
            assert value == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    assert out["metrics"][1]["bumpstop_contacts_total"] > 0


def test_fused_path_takes_per_scenario_controllers_and_every_inner_loop():
    """Valve lag, the ideal actuator, passive, and one controller / inner loop per scenario: what
    the old compiled path refused, now fused, and equal to the engine run scenario by scenario."""
    from dataclasses import replace

    from suspension.actuators.base import IdealActuator
    from suspension.actuators.hydraulic import HydraulicInnerLoop
    from suspension.simulation.metrics import metrics

    cfg = Config()
    design = design_for("fuzzy-hinf", cfg, cache=DesignCache.from_environment())
    ctrl = make_controller("fuzzy-hinf", cfg, design=design)
    lag = HydraulicInnerLoop(replace(cfg.actuator, valve_time_constant_s=2e-3), cfg.arc, "arc")
    ctrls = [ctrl, None, ctrl]  # None: passive in the fused driver (engine.simulate takes the name)
    inners = [lag, make_inner("backstepping", cfg), IdealActuator(cfg.actuator.force_limit_n)]
    vehicles = [VehicleParams(), VehicleParams(sprung_mass_kg=1500.0), VehicleParams()]
    roads = [preset("malevolent"), preset("mild"), preset("malevolent")]
    fast = simulate_fast(vehicles, roads, ctrls, inners, duration_s=0.5)
    streamed = simulate_fast(vehicles, roads, ctrls, inners, duration_s=0.5, record=False)
    assert fast.status == streamed["status"] == ["ok"] * 3
    for i in range(3):
        ref = simulate(vehicles[i], roads[i], ctrls[i] or "passive", inners[i], duration_s=0.5)
        for name in ref.signals:
            np.testing.assert_allclose(fast[name][:, i], ref[name][:, 0], rtol=1e-9, atol=1e-9, err_msg=name)
        want = metrics(ref, 0)
        for key, value in want.items():
            assert streamed["metrics"][i][key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    with pytest.raises(ParameterError, match="controller\\[0\\] = object"):
        simulate_fast(VehicleParams(), preset("mild"), object(), None, duration_s=0.1)
