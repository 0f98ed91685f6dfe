"""The compiled closed loop agrees with the numpy engine."""

import numpy as np
import pytest

from suspension import Config, VehicleParams, preset
from suspension.model.road import ISO8608Road
from suspension.registry import make_controller, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.fastpath import RECORDED, simulate_fast


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path_factory.getbasetemp() / "design-cache"))


@pytest.mark.parametrize("law", ["arc", "backstepping"])
def test_fast_path_matches_numpy_engine(law):
    cfg = Config()
    ctrl = make_controller("fuzzy-hinf", cfg)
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
    ctrl, inner = make_controller("fuzzy-hinf", cfg), make_inner("arc", cfg)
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
