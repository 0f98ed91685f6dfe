"""Diverged runs are errors, never numbers; both engines validate a batch alike, before any work."""

import json

import numpy as np
import pytest

from suspension import cli
from suspension.actuators.base import IdealActuator
from suspension.actuators.hydraulic import HydraulicInnerLoop
from suspension.controllers.pdc import PDCController
from suspension.exceptions import DivergedError, ParameterError
from suspension.model.batch import CarBatch
from suspension.model.params import VehicleParams
from suspension.model.road import BumpRoad, preset
from suspension.model.stability import max_stable_dt
from suspension.simulation.engine import simulate, validate_batch
from suspension.simulation.fastpath import simulate_fast
from suspension.simulation.metrics import metrics

needs_numba = pytest.mark.numba  # numba is a core dependency: a label only
STIFF = {"tyre_front_npm": 1.9e9, "tyre_rear_npm": 1.9e9, "allow_implausible": True}  # research: 10^4 x a tyre


def _zero_pdc() -> PDCController:
    """A PDC controller that commands nothing (the sweep's 'passive' on the compiled path)."""
    return PDCController(np.zeros((1, 4, 14)), None, np.inf, rules=np.ones((1, 4)), name="zero")


class _RefusingRoad(BumpRoad):
    """A road that cannot cover any run (as a too-short measured profile would)."""

    def check_run(self, duration_s, dt_s, wheelbase_m):
        raise ParameterError(f"road: covers 1 m, the run needs {duration_s * self.speed_mps + wheelbase_m:g} m")

    def profile(self, x):  # pragma: no cover - must never be sampled
        raise AssertionError("a refused road was sampled")


def _engines(record=True):
    def numpy_engine(v, r, **kw):
        return simulate(v, r, _zero_pdc(), HydraulicInnerLoop(), **kw)

    def fast_engine(v, r, **kw):
        return simulate_fast(v, r, _zero_pdc(), HydraulicInnerLoop(), record=record, **kw)

    out = [pytest.param(numpy_engine, id="numpy")]
    out.append(pytest.param(fast_engine, id="numba", marks=needs_numba))
    return out


MILD = preset("mild")
BAD_BATCHES = [  # (id, vehicles, roads, keywords, what the one-line message must say)
    ("2 roads for 3 vehicles", [VehicleParams()] * 3, [MILD, MILD], {}, "2 road(s) for 3 vehicle(s)"),
    ("no vehicles", [], MILD, {}, "1 road(s) for 0 vehicle(s)"),
    ("road not a Road", VehicleParams(), ["mild"], {}, "road[0] = 'mild': must be a suspension.model.road.Road"),
    ("vehicle not a VehicleParams", [{"sprung_mass_kg": 1.0}], MILD, {}, "vehicle[0] = "),
    ("labels", VehicleParams(), MILD, {"labels": ["a", "b"]}, "labels: 2 given for 1 scenario(s)"),
    ("dt zero", VehicleParams(), MILD, {"dt_s": 0.0}, "dt = 0.0: must be a finite number"),
    ("dt nan", VehicleParams(), MILD, {"dt_s": float("nan")}, "dt = nan: must be a finite number"),
    ("duration bool", VehicleParams(), MILD, {"duration_s": True}, "duration = True: must be a finite"),
    ("dt above duration", VehicleParams(), MILD, {"dt_s": 0.5, "duration_s": 0.1}, "must not exceed duration"),
    ("block steps", VehicleParams(), MILD, {"block_steps": 0}, "block_steps = 0: must be a whole number >= 1"),
    ("duration 1e7 s", VehicleParams(), MILD, {"duration_s": 1e7},
     "duration = 10000000.0 s at dt = 0.001 s: recording 1e+10 samples"),
    ("dt 1e-9 s", VehicleParams(), MILD, {"dt_s": 1e-9}, "at dt = 1e-09 s: recording 3e+09 samples of 1"),
    ("road refuses the run", [VehicleParams()] * 2, [MILD, _RefusingRoad(0.05)], {},
     "scenario 1 (scenario1): road: covers 1 m"),
    ("stiff tyre at 1 ms", VehicleParams(**STIFF), MILD, {}, "above RK4's stability limit for the wheel-hop mode"),
]


@pytest.mark.parametrize("vehicles,roads,kw,needle", [b[1:] for b in BAD_BATCHES], ids=[b[0] for b in BAD_BATCHES])
def test_a_bad_batch_is_one_clear_error_in_both_engines(vehicles, roads, kw, needle):
    kw = {"duration_s": 3.0, "dt_s": 1e-3, **kw}
    errors = []
    engines = [("numpy", lambda: simulate(vehicles, roads, _zero_pdc(), HydraulicInnerLoop(), **kw))]
    engines.append(("numba", lambda: simulate_fast(vehicles, roads, _zero_pdc(), HydraulicInnerLoop(), **kw)))
    for _, run in engines:
        with pytest.raises(ParameterError) as exc:  # never MemoryError, ValueError: zip() or a run
            run()
        msg = str(exc.value)
        assert needle in msg and "\n" not in msg
        errors.append(msg)
    if "recording" in errors[0]:  # the memory figure is each engine's own; the rest is the same
        assert len({e.partition(" needs ")[0] for e in errors}) == 1
        assert "available" in errors[0] or "limit" in errors[0]
    else:
        assert len(set(errors)) == 1, errors


@needs_numba
@pytest.mark.parametrize("kw,needle", [({"duration_s": 1e7}, "1e+10 steps per scenario, above the limit"),
                                       ({"dt_s": 1e-9, "duration_s": 3.0}, "3e+09 steps per scenario")])
def test_a_streaming_run_too_long_is_refused_before_any_work(kw, needle):
    with pytest.raises(ParameterError, match="steps per scenario"):
        simulate_fast(VehicleParams(), MILD, _zero_pdc(), HydraulicInnerLoop(), record=False, **kw)
    with pytest.raises(ParameterError) as exc:
        simulate_fast(VehicleParams(), MILD, _zero_pdc(), HydraulicInnerLoop(), record=False, **kw)
    assert needle in str(exc.value)


def test_memory_figure_is_in_the_message():
    with pytest.raises(ParameterError) as exc:  # the unit both engines call, with a stated limit
        validate_batch([VehicleParams()] * 2, MILD, duration_s=100.0, dt_s=1e-3, bytes_per_sample=368,
                       memory_limit_bytes=10 ** 6)
    # 1e5 + 1 samples x (2 scenarios x 368 B + 8 B of time axis) = 74.4 MB
    assert str(exc.value) == ("duration = 100.0 s at dt = 0.001 s: recording 1e+05 samples of 2 scenario(s) needs"
                              " 74.4 MB, above 1 MB (the limit given); shorten duration_s, raise dt_s or run"
                              " fewer scenarios at once (a sweep records nothing)")


@pytest.mark.parametrize("engine", _engines())
def test_stiff_tyre_refused_and_default_car_passes(engine):
    with pytest.raises(ParameterError) as exc:
        engine(VehicleParams(**STIFF), MILD, duration_s=0.05, dt_s=1e-3)
    msg = str(exc.value)
    assert "dt = 0.001 s is above RK4's stability limit for the wheel-hop mode" in msg
    assert "5629 rad/s (tyre 1.9e+09 N/m" in msg and "use dt <= 4.5e-4 s" in msg
    engine(VehicleParams(), MILD, duration_s=0.05, dt_s=1e-3)  # the default car at 1 ms runs
    engine(VehicleParams(**STIFF), MILD, duration_s=0.045, dt_s=4.5e-4)  # the step it offers runs (100 steps)


def test_the_rk4_limit_holds_when_run():
    """Independent of the analysis: at 0.9x the computed step a stiff linear car stays bounded,
    at 1.3x it explodes (bump stops and lift-off off, so the modes are the linear ones)."""
    car = VehicleParams(bump_stops=False, tyre_liftoff=False, **STIFF)
    dt, mode = max_stable_dt(CarBatch(car))
    assert mode.name.startswith("wheel-hop") and 5600 < mode.rate_per_s < 5650
    bump = BumpRoad(0.05)  # starts at 0.1 s
    ok = simulate(car, bump, duration_s=_steps(0.3, 0.9 * dt), dt_s=0.9 * dt, check_stability=False)
    assert ok.status == ["ok"] and np.abs(ok["deflection"]).max() < 0.1
    bad = simulate(car, bump, duration_s=_steps(0.3, 1.3 * dt), dt_s=1.3 * dt, check_stability=False)
    assert bad.status[0].startswith("diverged at t = ") and 0.1 < bad.failures[0].time_s < 0.3
    with pytest.raises(ParameterError, match="stability limit"):
        simulate(car, bump, duration_s=_steps(0.3, 1.3 * dt), dt_s=1.3 * dt)


def _steps(duration_s: float, dt_s: float) -> float:
    """About ``duration_s``, a whole number of steps ``dt_s`` (a run ends at the time asked)."""
    return round(duration_s / dt_s) * dt_s


class _NaNAfter:
    """Skyhook that returns NaN for scenario ``which`` from ``t0`` on (a broken controller)."""

    name = "nan-after"

    def __init__(self, which, t0):
        self.which, self.t0 = which, t0

    def __call__(self, obs, car):
        # batched arithmetic must never see a stopped scenario's bad state
        assert np.isfinite(obs.x).all() and np.isfinite(obs.force_n).all()
        u = -2000.0 * np.einsum("nij,nj->ni", car.T, obs.x[:, 7:10])
        if obs.t >= self.t0 - 1e-12:
            u[self.which] = np.nan
        return u


def test_nan_controller_stops_its_scenario_only(tmp_path):
    roads = [preset("mild"), preset("malevolent"), preset("mild")]
    res = simulate(VehicleParams(), roads, _NaNAfter(1, 0.05), duration_s=0.3, labels=["a", "b", "c"])
    ref = simulate(VehicleParams(), roads, _NaNAfter(1, 1e9), duration_s=0.3)
    assert res.status[0] == res.status[2] == "ok"
    # the scenario stops at the controller's first non-finite force, and the reason names the controller
    assert res.status[1] == ("diverged at t = 0.051 s: controller 'nan-after' (_NaNAfter) returned a force that is"
                             " not finite (nan N at FR)")
    for k in ("deflection", "body_accel", "force", "tyre_load"):
        np.testing.assert_array_equal(res[k][:, [0, 2]], ref[k][:, [0, 2]])  # no NaN leaked into them
        np.testing.assert_array_equal(res[k][:50, 1], ref[k][:50, 1])  # good up to the broken command
        assert np.isnan(res[k][51:, 1]).all()  # no samples after it
    with pytest.raises(DivergedError) as exc:
        metrics(res, 1)
    e = exc.value
    assert (e.scenario, e.label, e.time_s) == (1, "b", pytest.approx(0.051))
    assert str(e).startswith("scenario 1 (b) diverged at t = 0.051 s: controller 'nan-after'")
    assert metrics(res, 0)["rms_body_accel_FR"] > 0
    with pytest.raises(DivergedError):
        res.to_csv(tmp_path / "b.csv", 1)
    assert not (tmp_path / "b.csv").exists()
    res.to_npz(tmp_path / "r.npz")  # the batch keeps its status
    from suspension.simulation.results import load_npz

    assert load_npz(tmp_path / "r.npz").status == res.status


def test_unstable_gain_explodes_and_is_stopped_at_the_bound():
    class NegativeDamper:  # u = +20 kN s/m x deflection rate: the closed loop is unstable
        name = "negative-damper"

        def __call__(self, obs, car):
            ysd = np.einsum("nij,nj->ni", car.T, obs.x[:, 7:10])
            return 20000.0 * (ysd - obs.x[:, 10:14])

    car = VehicleParams(bump_stops=False, tyre_liftoff=False)
    res = simulate(car, preset("mild"), NegativeDamper(), IdealActuator(), duration_s=2.0)
    f = res.failures[0]
    assert f is not None and 0.1 < f.time_s < 2.0
    assert "beyond the divergence bound" in f.reason
    finite = res["deflection"][:, 0][np.isfinite(res["deflection"][:, 0])]
    assert np.abs(finite).max() <= 10.0 + 1e-9  # nothing past the bound was ever recorded
    with pytest.raises(DivergedError):
        res.check()


@needs_numba
def test_compiled_path_stops_a_diverging_scenario_like_the_numpy_engine():
    stiff = VehicleParams(bump_stops=False, tyre_liftoff=False, **STIFF)
    dt, _ = max_stable_dt(CarBatch(stiff), HydraulicInnerLoop())
    vehicles, road = [VehicleParams(), stiff], BumpRoad(0.05)
    kw = {"duration_s": _steps(0.3, 1.3 * dt), "dt_s": 1.3 * dt, "check_stability": False}
    out = simulate_fast(vehicles, road, _zero_pdc(), HydraulicInnerLoop(), record=False, **kw)
    assert out["status"][0] == "ok" and out["status"][1].startswith("diverged at t = ")
    assert out["metrics"][1] is None and np.isfinite(out["x"]).all()  # frozen at the last good step
    solo = simulate_fast(vehicles[0], road, _zero_pdc(), HydraulicInnerLoop(), record=False, **kw)
    assert out["metrics"][0] == solo["metrics"][0]  # the diverged scenario leaked into nothing
    rec = simulate_fast(vehicles, road, _zero_pdc(), HydraulicInnerLoop(), **kw)
    ref = simulate(vehicles, road, _zero_pdc(), HydraulicInnerLoop(), **kw)
    assert rec.status == out["status"]
    assert rec.failures[1].time_s == ref.failures[1].time_s  # the same step in both engines
    with pytest.raises(DivergedError) as exc:
        rec.check(1)
    assert exc.value.scenario == 1
    k = int(round(rec.failures[1].time_s / kw["dt_s"]))
    assert np.isnan(rec["deflection"][k:, 1]).all() and np.isfinite(rec["deflection"][:k]).all()


@pytest.mark.parametrize("engine,record", [("numpy", True), pytest.param("numba", True, marks=needs_numba),
                                           pytest.param("numba", False, marks=needs_numba)])
def test_nan_gain_is_caught_in_both_engines(engine, record):
    ctrl = PDCController(np.full((1, 4, 14), np.nan), None, 5000.0, rules=np.ones((1, 4)), name="nan")
    kw = {"duration_s": 0.05, "dt_s": 1e-3}
    if engine == "numba":
        out = simulate_fast(VehicleParams(), MILD, ctrl, HydraulicInnerLoop(), record=record, **kw)
    else:
        out = simulate(VehicleParams(), MILD, ctrl, HydraulicInnerLoop(), **kw)
    status = out["status"] if isinstance(out, dict) else out.status
    assert status[0].startswith("diverged at t = 0.001 s: non-finite state")


def test_cli_simulate_of_a_diverging_run_exits_1_and_writes_nothing(tmp_path, monkeypatch, capsys):
    import suspension.registry as controllers

    monkeypatch.setattr(controllers, "make_controller", lambda *a, **k: _NaNAfter(0, 0.1))
    out = tmp_path / "out"
    rc = cli.main(["simulate", "--road", "mild", "--duration", "0.3", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and not out.exists()
    assert err[-1] == ("suspension: error: scenario 0 (passive) diverged at t = 0.101 s:"
                       " controller 'nan-after' (_NaNAfter) returned a force that is not finite (nan N at FR)")


def test_cli_simulate_refuses_a_step_too_large_for_the_tyres(tmp_path, capsys):
    cfg = tmp_path / "stiff.toml"
    cfg.write_text("[research]\nallow_implausible = true\n[vehicle]\ntyre_front_npm = 1.9e9\ntyre_rear_npm = 1.9e9\n")
    out = tmp_path / "out"
    rc = cli.main(["simulate", "--config", str(cfg), "--road", "mild", "--duration", "0.1", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not out.exists() and len(err) == 1
    assert "stability limit for the wheel-hop mode" in err[0] and "use dt <= 4.5e-4 s" in err[0]


SWEEP = """
[study]
name = "diverge"
kind = "grid"
duration_s = 0.4
chunk_size = 4

[parameters]
controller = "passive"
inner = ["ideal", "arc"]
"road.kind" = "bump"
"road.height_m" = [0.02, 0.05]
"""


def test_sweep_keeps_going_past_a_diverged_scenario(tmp_path, monkeypatch, capsys):
    import pyarrow.parquet as pq

    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path / "cache"))
    original = BumpRoad.profile

    def poisoned(self, x):  # a NaN in the road under the 5 cm bumps, from x = 3 m (t = 0.3 s)
        left, right = original(self, x)
        if self.height_m == 0.05:
            left = np.where(np.asarray(x) > 3.0, np.nan, left)
        return left, right

    monkeypatch.setattr(BumpRoad, "profile", poisoned)
    study = tmp_path / "s.toml"
    study.write_text(SWEEP)
    rc = cli.main(["sweep", str(study), "--out", str(tmp_path / "o"), "--workers", "1", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 0 and "note: 2 of 4 scenarios did not finish" in err
    rows = {}
    for k in range(1):
        for r in json.loads((tmp_path / "o" / "chunks" / f"chunk-{k:05d}.json").read_text())["rows"]:
            rows[(r["in.inner"], r["in.road.height_m"])] = r
    assert {r["engine"] for r in rows.values()} == {"kernels-fused"}  # one compiled call for the chunk
    for (_, h), r in rows.items():
        metric_cells = [v for key, v in r.items() if key.startswith(("rms_", "peak_", "wk_", "bumpstop"))]
        if h == 0.05:
            assert r["status"].startswith("diverged at t = 0.3"), r["status"]
            assert all(v is None for v in metric_cells) and r["peak_deflection_ratio_max"] is None
        else:  # every metric of its inner loop's metrics.json a number; another inner loop's (ARC's theta_hat) empty
            from suspension.simulation.names import inner_metric_names

            own = set(inner_metric_names(r["in.inner"]))
            assert r["status"] == "ok" and all(isinstance(r[k], (int, float)) for k in own)
            assert all(v is None for k, v in r.items() if k.startswith(("rms_", "peak_")) and k not in own
                       and k != "peak_deflection_ratio_max")
    table = pq.read_table(tmp_path / "o" / "results.parquet")
    col = table.column("rms_body_accel_FR").to_pylist()
    assert str(table.schema.field("rms_body_accel_FR").type) == "double" and col.count(None) == 2
    lines = (tmp_path / "o" / "results.csv").read_text().splitlines()
    assert "status" in lines[0].split(",") and len(lines) == 5


def test_inner_loop_studies_refuse_a_diverged_run(monkeypatch):
    from suspension import Config
    from suspension.analysis.innerloop import SineForce, frequency_response, tracking_study

    with pytest.raises(DivergedError, match="scenario 0 \\(backstepping\\) diverged at t = 0.051 s"):
        tracking_study(Config(), _NaNAfter(0, 0.05), duration_s=0.2)
    monkeypatch.setattr(SineForce, "command_signal", lambda self, t: (np.full((t.size, 1, 4), np.nan),) * 2)
    with pytest.raises(DivergedError, match="diverged at t = 0.001 s"):
        frequency_response(Config(), masses_kg=(1300.0,), freqs_hz=[5.0], settle_s=0.1, periods=1)


def test_the_radius_table_is_rk4_radius_direction_by_direction():
    # the table is computed for all directions at once; each entry must be rk4_radius's own
    from suspension.model import stability

    phi, table = stability._radius_table()
    assert phi.size == 361 and np.array_equal(table, [stability.rk4_radius(np.exp(1j * p)) for p in phi])
