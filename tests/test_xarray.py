"""Results.to_xarray (issue 21, item 5): the labelled-array form, dimensions scenario, time and corner,
units as attributes; a clear error naming `pip install xarray` when xarray is absent."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from suspension.exceptions import MissingDependencyError
from suspension.model.params import CORNERS, Config
from suspension.model.road import parse_road
from suspension.registry import make_controller, make_inner
from suspension.simulation.engine import simulate
from suspension.simulation.results import SIGNAL_UNITS, Failure, Results

xr = pytest.importorskip("xarray")


@pytest.fixture(scope="module")
def batch():
    cfg = Config()
    roads = [parse_road("mild", duration_s=0.3), parse_road("bump:height_m=0.05", duration_s=0.3)]
    return simulate(cfg.vehicle, roads, make_controller("lqr", cfg), make_inner("arc", cfg), duration_s=0.3,
                    labels=["mild", "bump 5 cm"])


def test_a_batch_as_a_dataset_with_scenario_time_and_corner(batch):
    ds = batch.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert dict(ds.sizes) == {"scenario": 2, "time": batch.time_s.size, "corner": 4}
    assert ds["scenario"].values.tolist() == ["mild", "bump 5 cm"] and ds["corner"].values.tolist() == list(CORNERS)
    np.testing.assert_array_equal(ds["time"].values, batch.time_s)
    assert ds["time"].attrs["units"] == "s" and ds["status"].values.tolist() == ["ok", "ok"]
    assert set(ds.data_vars) == set(batch.signals)
    for name, v in batch.signals.items():
        var = ds[name]
        assert var.attrs["units"] == SIGNAL_UNITS[name] and var.attrs["long_name"]
        if v.ndim == 3:
            assert var.dims == ("scenario", "time", "corner")
            for k, c in enumerate(CORNERS):  # by label, against the recorded array by index
                np.testing.assert_array_equal(var.sel(scenario="bump 5 cm", corner=c).values, v[:, 1, k])
        else:
            assert var.dims == ("scenario", "time")
            np.testing.assert_array_equal(var.sel(scenario="mild").values, v[:, 0])
    assert ds["theta_hat"].attrs["units"] == "N/m^5" and ds["force"].attrs["units"] == "N"
    assert ds.attrs["engine"] == batch.meta["engine"]
    # a labelled reduction a user would write: the RMS FR body acceleration of each scenario
    rms = np.sqrt((ds["body_accel"].sel(corner="FR") ** 2).mean("time"))
    np.testing.assert_allclose(rms.values, np.sqrt(np.mean(batch["body_accel"][:, :, 0] ** 2, axis=0)))


def test_a_stopped_scenario_says_so():
    res = Results(np.array([0.0, 0.5]), {"heave": np.array([[0.1, 0.3], [0.2, np.nan]])}, {"heave": "m"},
                  ["a", "b"], failures=[None, Failure(0.5, "non-finite state")])
    ds = res.to_xarray()
    assert ds["status"].values.tolist() == ["ok", "diverged at t = 0.5 s: non-finite state"]
    assert "corner" not in ds.dims


def test_without_xarray_one_clear_error(monkeypatch, batch):
    monkeypatch.setitem(sys.modules, "xarray", None)  # import xarray raises ImportError
    with pytest.raises(MissingDependencyError, match="pip install xarray"):
        batch.to_xarray()
