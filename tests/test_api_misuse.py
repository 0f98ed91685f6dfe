"""Issue 20.11: every public entry point refuses a misused argument with the library's own exception
(:mod:`suspension.exceptions`), naming the parameter, never an AttributeError, TypeError, IndexError,
KeyError, BadZipFile or a numba error from deep inside.

One table: (call, the text the message must contain). Each call is cheap (no LMI solve, runs of
0.05 s at most); the few that need a run share one, made once per module.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from suspension import exceptions as E
from suspension.actuators.base import IdealActuator
from suspension.analysis import closedloop, frequency
from suspension.controllers.base import PassiveController
from suspension.design import (
    DesignCache,
    HinfSpec,
    certify,
    check_design_vehicle,
    diagnose,
    hinf_norm,
    load_design,
    preset_spec,
    save_design,
    spec_hash,
    synthesize,
)
from suspension.model import params, plant, road
from suspension.model.params import ActuatorParams, ArcParams, Config, VehicleParams
from suspension.model.road import preset
from suspension.registry import (
    check_design_for,
    controller_from_design,
    design_for,
    design_spec,
    make_controller,
    make_inner,
)
from suspension.simulation import engine, metrics, results, run
from suspension.studies import compare, study, sweep

MILD = preset("mild")
V = VehicleParams()


@pytest.fixture(scope="module")
def res():
    return engine.simulate(V, MILD, duration_s=0.05)


@pytest.fixture(scope="module")
def batch():
    return engine.simulate([V, V], MILD, duration_s=0.05)


@pytest.fixture(scope="module")
def cmp():
    return compare.compare(Config(), ["passive"], MILD, duration_s=0.05)


@pytest.fixture(scope="module")
def st():
    return study.parse_study({"study": {"duration_s": 0.05}, "parameters": {"road.height_m": 0.02}})


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("files")
    np.savez(d / "foreign.npz", x=np.zeros(3))  # an NPZ, but not ours
    (d / "text.npz").write_text("not a zip")
    (d / "foreign.json").write_text(json.dumps({"a": 1}))
    (d / "big.json").write_text('{"format": ' + "9" * 5000 + "}")
    (d / "dir").mkdir()
    return d


class _Ctrl:
    name = "mine"

    def __call__(self, obs, car):
        return np.zeros((obs.x.shape[0], 4))


K4 = np.zeros((4, 14))
G16 = np.zeros((16, 4, 18))

# (id, call(fixtures), needle): the call must raise a SuspensionError whose message contains needle.
CASES = [
    # --- suspension / model.params
    ("Config.from_dict list", lambda f: Config.from_dict([]), "config"),
    ("Config.from_dict str", lambda f: Config.from_dict("x"), "config"),
    ("Config.from_dict None", lambda f: Config.from_dict(None), "config"),
    ("Config.from_dict table not a dict", lambda f: Config.from_dict({"vehicle": 5}), "[vehicle]"),
    ("Config.from_dict unknown section", lambda f: Config.from_dict({"bogus": {}}), "[bogus]"),
    ("Config.from_dict unknown key", lambda f: Config.from_dict({"vehicle": {"mass": 1}}), "vehicle.mass"),
    ("Config.from_dict research not bool", lambda f: Config.from_dict({"research": {"allow_implausible": 1}}),
     "research.allow_implausible"),
    ("Config vehicle str", lambda f: Config(vehicle="car"), "Config.vehicle"),
    ("Config actuator wrong record", lambda f: Config(actuator=V), "Config.actuator"),
    ("Config research dict", lambda f: Config(research={"allow_implausible": True}), "Config.research"),
    ("VehicleParams str mass", lambda f: VehicleParams(sprung_mass_kg="1300"), "vehicle.sprung_mass_kg"),
    ("VehicleParams None mass", lambda f: VehicleParams(sprung_mass_kg=None), "vehicle.sprung_mass_kg"),
    ("VehicleParams list mass", lambda f: VehicleParams(sprung_mass_kg=[1300]), "vehicle.sprung_mass_kg"),
    ("VehicleParams array mass", lambda f: VehicleParams(sprung_mass_kg=np.array([1300.0])), "vehicle.sprung_mass_kg"),
    ("VehicleParams complex", lambda f: VehicleParams(a_m=1 + 0j), "vehicle.a_m"),
    ("VehicleParams bool field int", lambda f: VehicleParams(bump_stops=1), "vehicle.bump_stops"),
    ("VehicleParams unknown keyword", lambda f: VehicleParams(mass=1300.0), "mass"),
    ("VehicleParams too many positional", lambda f: VehicleParams(*([1.0] * 30)), "VehicleParams"),
    ("VehicleParams allow not bool", lambda f: VehicleParams(allow_implausible="yes"), "allow_implausible"),
    ("VehicleParams implausible", lambda f: VehicleParams(sprung_mass_kg=1e30), "vehicle.sprung_mass_kg"),
    ("VehicleParams 400 digits", lambda f: VehicleParams(sprung_mass_kg=10 ** 400), "vehicle.sprung_mass_kg"),
    ("VehicleParams denormal", lambda f: VehicleParams(damper_front_nspm=1e-320), "vehicle.damper_front_nspm"),
    ("VehicleParams np.bool_", lambda f: VehicleParams(a_m=np.bool_(True)), "vehicle.a_m"),
    ("VehicleParams.from_dict list", lambda f: VehicleParams.from_dict([1]), "[vehicle]"),
    ("VehicleParams.replace unknown", lambda f: V.replace(mass=1.0), "mass"),
    ("ActuatorParams theta order", lambda f: ActuatorParams(theta_min=6e11), "actuator.theta_min"),
    ("ActuatorParams str", lambda f: ActuatorParams(q1_m4="x"), "actuator.q1_m4"),
    ("ActuatorParams command_path", lambda f: ActuatorParams(command_path="fast"), "actuator.command_path"),
    ("ArcParams negative", lambda f: ArcParams(c1=-1.0), "arc.c1"),
    ("LqrParams tiny force_ref", lambda f: params.LqrParams(force_ref_n=1e-300), "lqr.force_ref_n"),
    ("BacksteppingParams str", lambda f: params.BacksteppingParams(c1="fast"), "backstepping.c1"),
    ("DesignOverrides list", lambda f: params.DesignOverrides.from_dict([]), "[design]"),
    ("load_config int", lambda f: params.load_config(5), "path"),
    ("load_config None", lambda f: params.load_config(None), "path"),
    ("load_config missing", lambda f: params.load_config("/nonexistent.toml"), "/nonexistent.toml"),
    ("load_config directory", lambda f: params.load_config(f["files"] / "dir"), "dir"),
    ("save_config not a Config", lambda f: params.save_config("cfg", f["files"] / "x.toml"), "config"),
    ("save_config bad path", lambda f: params.save_config(Config(), 5), "path"),
    ("config_toml not a Config", lambda f: params.config_toml({}), "config"),
    ("toml_value object", lambda f: params.toml_value(object()), "value"),
    ("toml_key int", lambda f: params.toml_key(5), "key"),
    # --- model.plant
    ("FullCar str", lambda f: plant.FullCar("car"), "params"),
    ("FullCar Config", lambda f: plant.FullCar(Config()), "params"),
    ("modes str", lambda f: plant.modes("car"), "params"),
    ("mode_label car str", lambda f: plant.mode_label("car", np.ones(14)), "car"),
    ("mode_label shape", lambda f: plant.mode_label(plant.FullCar(), np.ones(3)), "shape"),
    ("pbh A not square", lambda f: plant.pbh_uncontrollable_modes(np.ones((2, 3)), np.ones((2, 1))), "A"),
    ("pbh B rows", lambda f: plant.pbh_uncontrollable_modes(np.eye(2), np.ones((3, 1))), "B"),
    ("pbh str", lambda f: plant.pbh_uncontrollable_modes("A", "B"), "A"),
    # --- model.road
    ("parse_road int", lambda f: road.parse_road(5), "road"),
    ("parse_road speed str", lambda f: road.parse_road("bump:height_m=0.1", speed_mps="fast"), "road.speed_mps"),
    ("parse_road seed negative", lambda f: road.parse_road("iso8608:C", seed=-1), "road.seed"),
    ("parse_road seed str", lambda f: road.parse_road("iso8608:C", seed="1"), "road.seed"),
    ("parse_road seed float", lambda f: road.parse_road("iso8608:C", seed=1.5), "road.seed"),
    ("parse_road duration str", lambda f: road.parse_road("iso8608:C", duration_s="2"), "duration"),
    ("parse_road underscore", lambda f: road.parse_road("bump:height_m=1_0"), "height_m"),
    ("parse_road hex", lambda f: road.parse_road("bump:height_m=0x1"), "height_m"),
    ("parse_road beyond float", lambda f: road.parse_road("bump:height_m=1e400"), "height_m"),
    ("parse_road ramp absurd", lambda f: road.parse_road("iso8608:C,ramp_m=1e9", duration_s=2.0), "ramp_m"),
    ("parse_road ramp beyond road", lambda f: road.parse_road("iso8608:C,length_m=100,ramp_m=500"), "ramp_m"),
    ("parse_road allow not bool", lambda f: road.parse_road("mild", allow_implausible="yes"), "allow_implausible"),
    ("preset unknown", lambda f: road.preset("huge"), "road"),
    ("preset None", lambda f: road.preset(None), "road"),
    ("preset speed str", lambda f: road.preset("mild", speed_mps="x"), "road.speed_mps"),
    ("BumpRoad height str", lambda f: road.BumpRoad("high"), "road.height_m"),
    ("BumpRoad implausible", lambda f: road.BumpRoad(5.0), "road.height_m"),
    ("SineRoad side", lambda f: road.SineRoad(0.01, side="top"), "road.side"),
    ("StepRoad ramp", lambda f: road.StepRoad(0.05, ramp_m=0.0), "road.ramp_m"),
    ("ISO8608Road class", lambda f: road.ISO8608Road("Z"), "road.road_class"),
    ("ISO8608Road seed bool", lambda f: road.ISO8608Road("C", seed=True), "road.seed"),
    ("ProfileRoad rows", lambda f: road.ProfileRoad(np.zeros(1), np.zeros(1), np.zeros(1)), "road profile"),
    ("ProfileRoad str arrays", lambda f: road.ProfileRoad("x", "l", "r"), "x_m"),
    ("ProfileRoad.from_csv int", lambda f: road.ProfileRoad.from_csv(5), "path"),
    ("check_run dt str", lambda f: MILD.check_run(1.0, "fast", 2.6), "dt"),
    ("check_run not whole steps", lambda f: MILD.check_run(0.3, 0.0007, 2.6), "duration"),
    ("corner_inputs wheelbase str", lambda f: MILD.corner_inputs(np.zeros(3), "long"), "wheelbase_m"),
    ("corner_inputs t str", lambda f: MILD.corner_inputs("t", 2.6), "t"),
    # --- simulation.engine
    ("simulate Config as vehicle", lambda f: engine.simulate(Config(), MILD), "vehicle"),
    ("simulate dict as vehicle", lambda f: engine.simulate({"sprung_mass_kg": 1300}, MILD), "vehicle"),
    ("simulate road str", lambda f: engine.simulate(V, "mild"), "road"),
    ("simulate controller None", lambda f: engine.simulate(V, MILD, None, duration_s=0.01), "controller"),
    ("simulate controller name", lambda f: engine.simulate(V, MILD, "lqr", duration_s=0.01), "controller"),
    ("simulate controller int", lambda f: engine.simulate(V, MILD, 5, duration_s=0.01), "controller"),
    ("simulate inner str", lambda f: engine.simulate(V, MILD, inner="arc", duration_s=0.01), "inner"),
    ("simulate inner Config", lambda f: engine.simulate(V, MILD, inner=Config(), duration_s=0.01), "inner"),
    ("simulate duration str", lambda f: engine.simulate(V, MILD, duration_s="1"), "duration"),
    ("simulate dt zero", lambda f: engine.simulate(V, MILD, dt_s=0.0), "dt"),
    ("simulate dt None", lambda f: engine.simulate(V, MILD, dt_s=None), "dt"),
    ("simulate not whole steps", lambda f: engine.simulate(V, MILD, duration_s=0.3, dt_s=0.0007), "duration"),
    ("simulate labels count", lambda f: engine.simulate(V, MILD, duration_s=0.01, labels=["a", "b"]), "labels"),
    ("simulate labels str", lambda f: engine.simulate(V, MILD, duration_s=0.01, labels="ab"), "labels"),
    ("simulate block_steps", lambda f: engine.simulate(V, MILD, duration_s=0.01, block_steps=0), "block_steps"),
    ("simulate block_steps float", lambda f: engine.simulate(V, MILD, duration_s=0.01, block_steps=2.5),
     "block_steps"),
    ("simulate on_block int", lambda f: engine.simulate(V, MILD, duration_s=0.01, on_block=5), "on_block"),
    ("simulate check_stability str", lambda f: engine.simulate(V, MILD, duration_s=0.01, check_stability="no"),
     "check_stability"),
    ("simulate no vehicles", lambda f: engine.simulate([], MILD, duration_s=0.01), "vehicle"),
    ("simulate counts", lambda f: engine.simulate([V] * 3, [MILD] * 2, duration_s=0.01), "road"),
    ("simulate controller (1, 3)", lambda f: engine.simulate(V, MILD, lambda o, c: np.zeros((1, 3)), duration_s=0.01),
     "shape (1, 3)"),
    ("simulate controller scalar", lambda f: engine.simulate(V, MILD, lambda o, c: 0.0, duration_s=0.01), "shape ()"),
    ("simulate controller (2, 4) for 1", lambda f: engine.simulate(V, MILD, lambda o, c: np.zeros((2, 4)),
                                                                    duration_s=0.01), "shape (2, 4)"),
    ("simulate controller str", lambda f: engine.simulate(V, MILD, lambda o, c: [["a"] * 4], duration_s=0.01),
     "dtype"),
    ("simulate controller arc (4,)", lambda f: engine.simulate(V, MILD, lambda o, c: np.zeros(4),
                                                                make_inner("arc", Config()), duration_s=0.01),
     "shape (4,)"),
    ("validate_batch dt str", lambda f: engine.validate_batch(V, MILD, duration_s=1.0, dt_s="x"), "dt"),
    ("validate_batch memory limit", lambda f: engine.validate_batch(V, MILD, duration_s=1.0, dt_s=1e-3,
                                                                     memory_limit_bytes="x"), "memory_limit_bytes"),
    ("command_path fused str", lambda f: engine.command_path(IdealActuator(), "yes"), "fused"),
    ("kernel_failures dt", lambda f: engine.kernel_failures(np.array([-1]), np.zeros((1, 50)), -1.0, None, [None]),
     "dt_s"),
    # --- simulation.run
    ("make_batch vehicle str", lambda f: run.make_batch("car", MILD, IdealActuator()), "vehicle"),
    ("make_batch road str", lambda f: run.make_batch(V, "mild", IdealActuator()), "road"),
    ("simulate_stepped controller None", lambda f: run.simulate_stepped(V, MILD, None, IdealActuator(),
                                                                        duration_s=0.01), "controller"),
    ("simulate_stepped not whole steps", lambda f: run.simulate_stepped(V, MILD, _Ctrl(), IdealActuator(),
                                                                        duration_s=0.3, dt_s=0.0007), "duration_s"),
    ("simulate_stepped (1, 1)", lambda f: run.simulate_stepped(V, MILD, lambda o, c: np.zeros((1, 1)),
                                                               IdealActuator(), duration_s=0.01), "shape (1, 1)"),
    ("simulate_fused controller name", lambda f: run.simulate_fused(V, MILD, "lqr", IdealActuator(),
                                                                    duration_s=0.01), "controller"),
    ("simulate_fused controller callable", lambda f: run.simulate_fused(V, MILD, _Ctrl(), IdealActuator(),
                                                                        duration_s=0.01), "controller"),
    ("simulate_fused channels", lambda f: run.simulate_fused(V, MILD, None, IdealActuator(), duration_s=0.01,
                                                             channels=["nope"]), "channels"),
    ("simulate_fused inner str", lambda f: run.simulate_fused(V, MILD, None, "arc", duration_s=0.01), "inner"),
    ("simulate_fused dt", lambda f: run.simulate_fused(V, MILD, None, IdealActuator(), duration_s=0.01, dt_s=-1.0),
     "dt_s"),
    ("sample_roads t str", lambda f: run.sample_roads([MILD], np.array([2.6]), "t", 1e-3), "t"),
    ("sample_roads roads", lambda f: run.sample_roads(["mild"], np.array([2.6]), np.zeros(2), 1e-3), "road"),
    # --- simulation.metrics
    ("metrics index out of range", lambda f: metrics.metrics(f["res"], 5), "i = 5"),
    ("metrics index negative", lambda f: metrics.metrics(f["res"], -1), "i = -1"),
    ("metrics index str", lambda f: metrics.metrics(f["res"], "0"), "i"),
    ("metrics index bool", lambda f: metrics.metrics(f["res"], True), "i"),
    ("metrics batch without index", lambda f: metrics.metrics(f["batch"]), "i"),
    ("metrics not Results", lambda f: metrics.metrics("res"), "res"),
    ("rms str", lambda f: metrics.rms("abc"), "x"),
    ("rms axis", lambda f: metrics.rms(np.zeros(3), axis=5), "axis"),
    ("peak empty", lambda f: metrics.peak(np.zeros(0)), "x"),
    ("wk_sos zero", lambda f: metrics.wk_sos(0.0), "dt_s"),
    ("wk_sos str", lambda f: metrics.wk_sos("x"), "dt_s"),
    ("wk_weighted dt", lambda f: metrics.wk_weighted(np.zeros(10), -1.0), "dt_s"),
    ("wk_weighted str", lambda f: metrics.wk_weighted("abc", 1e-3), "accel"),
    ("ride_metrics coarse dt", lambda f: metrics.ride_metrics(np.zeros(10), 0.1), "dt"),
    ("check_sample_rate str", lambda f: metrics.check_sample_rate("x"), "dt"),
    ("metrics_from_signals dt", lambda f: metrics.metrics_from_signals({"deflection": np.zeros((3, 1, 4))}, 0.0,
                                                                       np.ones(1), np.ones((1, 4))), "dt"),
    ("metrics_from_signals signals", lambda f: metrics.metrics_from_signals("x", 1e-3, np.ones(1), np.ones((1, 4))),
     "signals"),
    ("metrics_of_results str", lambda f: metrics.metrics_of_results("res"), "res"),
    ("metric_dicts dt", lambda f: metrics.metric_dicts(np.zeros(3), -1.0, np.ones(1), np.ones((1, 4)), [()]), "dt"),
    # --- simulation.results
    ("load_npz int", lambda f: results.load_npz(5), "path"),
    ("load_npz missing", lambda f: results.load_npz("/nonexistent.npz"), "/nonexistent.npz"),
    ("load_npz foreign", lambda f: results.load_npz(f["files"] / "foreign.npz"), "foreign.npz"),
    ("load_npz not a zip", lambda f: results.load_npz(f["files"] / "text.npz"), "text.npz"),
    ("load_npz directory", lambda f: results.load_npz(f["files"] / "dir"), "dir"),
    ("Results.scenario", lambda f: f["res"].scenario(5), "i = 5"),
    ("Results.columns", lambda f: f["res"].columns(3), "i = 3"),
    ("Results.csv_text", lambda f: f["res"].csv_text(-1), "i = -1"),
    ("Results.failure", lambda f: f["res"].failure(9), "i = 9"),
    ("Results.check", lambda f: f["res"].check(9), "i = 9"),
    ("Results.decimated zero", lambda f: f["res"].decimated(0), "decimate"),
    ("Results.decimated str", lambda f: f["res"].decimated("2"), "decimate"),
    ("Results.write format", lambda f: f["res"].write(f["files"] / "x.xlsx", "xlsx"), "fmt"),
    ("Results.to_csv index", lambda f: f["res"].to_csv(f["files"] / "x.csv", 9), "i = 9"),
    ("Results.to_npz path", lambda f: f["res"].to_npz(5), "path"),
    ("Results getitem", lambda f: f["res"]["nope"], "nope"),
    ("Results getitem int", lambda f: f["res"][0], "0"),
    ("Results time not 1-D", lambda f: results.Results(np.zeros((2, 2)), {}, {}, ["a"]), "time_s"),
    ("Results signals length", lambda f: results.Results(np.zeros(3), {"heave": np.zeros((2, 1))}, {"heave": "m"},
                                                         ["a"]), "heave"),
    ("Results labels", lambda f: results.Results(np.zeros(3), {}, {}, "a"), "labels"),
    ("Results signals dict", lambda f: results.Results(np.zeros(3), [], {}, ["a"]), "signals"),
    ("Failure time str", lambda f: results.Failure("now", "x"), "time_s"),
    ("check_timeseries_format int", lambda f: results.check_timeseries_format(5), "--format"),
    # --- registry
    ("make_controller unknown", lambda f: make_controller("skyhook", Config()), "controller"),
    ("make_controller int name", lambda f: make_controller(5, Config()), "controller"),
    ("make_controller cfg str", lambda f: make_controller("lqr", "cfg"), "cfg"),
    ("make_controller cfg None", lambda f: make_controller("passive", None), "cfg"),
    ("make_controller design for passive", lambda f: make_controller("passive", Config(), design="x"), "design"),
    ("make_controller fuzzy no design", lambda f: make_controller("fuzzy-hinf", Config()), "design"),
    ("make_inner unknown", lambda f: make_inner("hydraulic", Config()), "inner"),
    ("make_inner None name", lambda f: make_inner(None, Config()), "inner"),
    ("make_inner cfg None", lambda f: make_inner("arc", None), "cfg"),
    ("design_for lqr", lambda f: design_for("lqr", Config()), "controller"),
    ("design_for no cache", lambda f: design_for("fuzzy-hinf", Config()), "cache"),
    ("design_for path int", lambda f: design_for("fuzzy-hinf", Config(), design_path=5), "design_path"),
    ("design_for cfg str", lambda f: design_for("fuzzy-hinf", "cfg"), "cfg"),
    ("design_for cache str", lambda f: design_for("hinf", Config(), cache="dir"), "cache"),
    ("design_spec preset", lambda f: design_spec("hinf", Config(), preset="nope"), "preset"),
    ("design_spec lqr", lambda f: design_spec("lqr", Config()), "controller"),
    ("design_spec cfg dict", lambda f: design_spec("hinf", {}), "cfg"),
    ("check_design_for None", lambda f: check_design_for("hinf", Config(), None), "design"),
    ("check_design_for name", lambda f: check_design_for("lqr", Config(), None), "controller"),
    ("controller_from_design str", lambda f: controller_from_design(Config(), "d"), "design"),
    # --- design
    ("synthesize vehicle str", lambda f: synthesize("car"), "vehicle"),
    ("synthesize Config", lambda f: synthesize(Config()), "vehicle"),
    ("synthesize spec str", lambda f: synthesize(V, "paper"), "spec"),
    ("synthesize realization str", lambda f: synthesize(V, preset_spec("paper"), "r"), "realization"),
    ("synthesize membership beyond rattle", lambda f: synthesize(
        VehicleParams(rattle_limit_m=0.03), preset_spec("paper")), "membership"),
    ("certify str", lambda f: certify("d"), "design"),
    ("load_design int", lambda f: load_design(5), "path"),
    ("load_design missing", lambda f: load_design("/nonexistent.json"), "/nonexistent.json"),
    ("load_design foreign", lambda f: load_design(f["files"] / "foreign.json"), "foreign.json"),
    ("load_design 5000 digits", lambda f: load_design(f["files"] / "big.json"), "big.json"),
    ("load_design vehicle str", lambda f: load_design(f["files"] / "foreign.json", vehicle="car"), "vehicle"),
    ("load_design uncertified_ok str", lambda f: load_design(f["files"] / "foreign.json", uncertified_ok="yes"),
     "uncertified_ok"),
    ("save_design str", lambda f: save_design("d", f["files"] / "d.json"), "design"),
    ("save_design None", lambda f: save_design(None, f["files"] / "d.json"), "design"),
    ("DesignCache int", lambda f: DesignCache(5), "path"),
    ("DesignCache empty", lambda f: DesignCache(""), "path"),
    ("DesignCache.get_or_solve vehicle", lambda f: DesignCache(f["files"] / "c").get_or_solve("car", HinfSpec()),
     "vehicle"),
    ("DesignCache.get_or_solve spec", lambda f: DesignCache(f["files"] / "c").get_or_solve(V, "paper"), "spec"),
    ("DesignCache.path_for spec", lambda f: DesignCache(f["files"] / "c").path_for(V, None), "spec"),
    ("DesignCache.get_or_solve on_solve", lambda f: DesignCache(f["files"] / "c").get_or_solve(V, HinfSpec(),
                                                                                               on_solve=3), "on_solve"),
    ("preset_spec unknown", lambda f: preset_spec("nope"), "preset"),
    ("preset_spec vehicle str", lambda f: preset_spec("paper", vehicle="car"), "vehicle"),
    ("preset_spec force limit", lambda f: preset_spec("physical", force_limit_n=-1.0), "force_limit_n"),
    ("preset_spec actuator", lambda f: preset_spec("paper", actuator="a"), "actuator"),
    ("HinfSpec epsilon", lambda f: HinfSpec(epsilon=2.0), "epsilon"),
    ("HinfSpec.from_dict list", lambda f: HinfSpec.from_dict([]), "preset"),
    ("hinf_norm str", lambda f: hinf_norm("A", "B", "C"), "A"),
    ("hinf_norm shapes", lambda f: hinf_norm(np.eye(2), np.ones((3, 1)), np.ones((1, 2))), "B"),
    ("diagnose vehicle str", lambda f: diagnose("car", HinfSpec()), "vehicle"),
    ("diagnose spec", lambda f: diagnose(V, "paper"), "spec"),
    ("check_design_vehicle str", lambda f: check_design_vehicle("d", V), "design"),
    ("spec_hash vehicle", lambda f: spec_hash("car", HinfSpec()), "vehicle"),
    ("spec_hash spec", lambda f: spec_hash(V, "paper"), "spec"),
    # --- studies.compare
    ("compare cfg str", lambda f: compare.compare("cfg", ["passive"], MILD), "cfg"),
    ("compare road str", lambda f: compare.compare(Config(), ["passive"], "mild"), "road"),
    ("compare unknown name", lambda f: compare.compare(Config(), ["skyhook"], MILD), "controllers"),
    ("compare own None", lambda f: compare.compare(Config(), {"mine": None}, MILD), "controllers"),
    ("compare own empty label", lambda f: compare.compare(Config(), {"": _Ctrl()}, MILD), "controllers"),
    ("compare inner", lambda f: compare.compare(Config(), ["passive"], MILD, "hydraulic"), "inner"),
    ("compare not whole steps", lambda f: compare.compare(Config(), ["passive"], MILD, duration_s=0.3, dt_s=0.0007),
     "duration"),
    ("compare psd segment", lambda f: compare.compare(Config(), ["passive"], MILD, psd_segment_s=-1.0),
     "psd_segment_s"),
    ("compare on_block int", lambda f: compare.compare(Config(), ["passive"], MILD, on_block=3), "on_block"),
    ("compare design_path int", lambda f: compare.compare(Config(), ["hinf"], MILD, design_path=5), "design_path"),
    ("compare empty list", lambda f: compare.compare(Config(), [], MILD), "controllers"),
    ("compare twice", lambda f: compare.compare(Config(), "passive,passive", MILD), "twice"),
    ("compare own (1, 3)", lambda f: compare.compare(Config(), {"mine": lambda o, c: np.zeros((1, 3))}, MILD,
                                                     duration_s=0.05), "shape (1, 3)"),
    ("parse_controllers int", lambda f: compare.parse_controllers(5), "controllers"),
    ("parse_controllers mixed", lambda f: compare.parse_controllers(["lqr", 3]), "controllers"),
    ("build_controllers cfg", lambda f: compare.build_controllers("cfg", ["passive"]), "cfg"),
    ("build_controllers preset", lambda f: compare.build_controllers(Config(), ["passive"], preset="paper"), "preset"),
    ("body_accel_psd short", lambda f: compare.body_accel_psd(np.zeros(4), 1e-3), "accel"),
    ("body_accel_psd dt", lambda f: compare.body_accel_psd(np.zeros(100), 0.0), "dt_s"),
    ("body_accel_psd str", lambda f: compare.body_accel_psd("abc", 1e-3), "accel"),
    ("wk_gain str", lambda f: compare.wk_gain("abc"), "frequency_hz"),
    ("metric_unit name", lambda f: compare.metric_unit(5, {}), "name"),
    ("metric_unit units", lambda f: compare.metric_unit("rms_x", "units"), "signal_units"),
    ("metrics_markdown str", lambda f: compare.metrics_markdown("c"), "comparison"),
    ("write_comparison str", lambda f: compare.write_comparison("c", f["files"] / "w1"), "comparison"),
    ("write_comparison out int", lambda f: compare.write_comparison(f["cmp"], 5), "out"),
    ("write_comparison provenance", lambda f: compare.write_comparison(f["cmp"], f["files"] / "w2", provenance=5),
     "provenance"),
    ("write_comparison rattle", lambda f: compare.write_comparison(f["cmp"], f["files"] / "w3", rattle_limit_m=-1.0),
     "rattle_limit_m"),
    # --- studies.study
    ("parse_study list", lambda f: study.parse_study([]), "study"),
    ("parse_study implausible", lambda f: study.parse_study({"parameters": {"vehicle.sprung_mass_kg": 1e30}}),
     "vehicle.sprung_mass_kg"),
    ("parse_study chunk 400 digits", lambda f: study.parse_study({"study": {"chunk_size": 10 ** 400},
                                                                  "parameters": {"road.height_m": 0.02}}),
     "chunk_size"),
    ("parse_study uniform overflow", lambda f: study.parse_study(
        {"study": {"kind": "montecarlo", "samples": 3},
         "parameters": {"vehicle.sprung_mass_kg": {"uniform": [-1e308, 1e308]}}}), "vehicle.sprung_mass_kg"),
    ("parse_study not whole steps", lambda f: study.parse_study({"study": {"duration_s": 0.3, "dt_s": 0.0007},
                                                                 "parameters": {"road.height_m": 0.02}}),
     "study.duration_s"),
    ("parse_study seed huge", lambda f: study.parse_study({"study": {"kind": "montecarlo", "samples": 2,
                                                                     "seed": 2 ** 70},
                                                           "parameters": {"road.height_m": {"uniform": [0.01, 0.02]}}}),
     "study.seed"),
    ("parse_study research not bool", lambda f: study.parse_study({"research": {"allow_implausible": "yes"},
                                                                   "parameters": {"road.height_m": 0.02}}),
     "research.allow_implausible"),
    ("load_study int", lambda f: study.load_study(5), "path"),
    ("load_study missing", lambda f: study.load_study("/nonexistent.toml"), "/nonexistent.toml"),
    ("make_road list", lambda f: study.make_road([]), "road"),
    ("make_road kind", lambda f: study.make_road({"kind": "nope"}), "road.kind"),
    ("split_config list", lambda f: study.split_config([]), "scenario"),
    ("split_config unknown field", lambda f: study.split_config({"vehicle.bogus": 1}), "bogus"),
    ("scenario_config str", lambda f: study.scenario_config("x"), "scenario"),
    # --- studies.sweep
    ("run_study str", lambda f: sweep.run_study("study", f["files"] / "s1"), "study"),
    ("run_study workers zero", lambda f: sweep.run_study(f["st"], f["files"] / "s2", workers=0), "workers"),
    ("run_study workers float", lambda f: sweep.run_study(f["st"], f["files"] / "s3", workers=1.5), "workers"),
    ("run_study workers bool", lambda f: sweep.run_study(f["st"], f["files"] / "s4", workers=True), "workers"),
    ("run_study executor", lambda f: sweep.run_study(f["st"], f["files"] / "s5", executor="threads"), "executor"),
    ("run_study out int", lambda f: sweep.run_study(f["st"], 5), "out"),
    ("run_study log int", lambda f: sweep.run_study(f["st"], f["files"] / "s6", log=5), "log"),
    ("run_study timeout", lambda f: sweep.run_study(f["st"], f["files"] / "s7", dask_timeout_s=-1.0),
     "dask_timeout_s"),
    ("run_chunk k", lambda f: sweep.run_chunk(f["st"], 99), "k"),
    ("run_chunk source", lambda f: sweep.run_chunk("x", 0), "source"),
    ("chunk_task k negative", lambda f: sweep.chunk_task(f["st"], -1), "k"),
    ("chunk_task study", lambda f: sweep.chunk_task("s", 0), "study"),
    ("build_controllers study", lambda f: sweep.build_controllers("s"), "study"),
    ("check_dask_address int", lambda f: sweep.check_dask_address(5), "address"),
    ("read_chunk text int", lambda f: sweep.read_chunk(f["st"], 0, 5), "text"),
    ("read_chunk study", lambda f: sweep.read_chunk("s", 0, ""), "study"),
    ("read_chunk k", lambda f: sweep.read_chunk(f["st"], 7, "[]"), "k"),
    # --- analysis.closedloop
    ("closed_loop vehicle str", lambda f: closedloop.closed_loop("car"), "vehicle"),
    ("closed_loop gain shape", lambda f: closedloop.closed_loop(None, np.zeros((3, 14))), "gain"),
    ("closed_loop gain str", lambda f: closedloop.closed_loop(None, "K"), "gain"),
    ("closed_loop gain nan", lambda f: closedloop.closed_loop(None, np.full((4, 14), np.nan)), "gain"),
    ("closed_loop name int", lambda f: closedloop.closed_loop(None, K4, name=5), "name"),
    ("rule_closed_loop rule 0", lambda f: closedloop.rule_closed_loop(None, G16, 0), "rule"),
    ("rule_closed_loop rule 17", lambda f: closedloop.rule_closed_loop(None, G16, 17), "rule"),
    ("rule_closed_loop rule str", lambda f: closedloop.rule_closed_loop(None, G16, "1"), "rule"),
    ("rule_closed_loop gains str", lambda f: closedloop.rule_closed_loop(None, "G", 1), "gains"),
    ("closed_loop_poles str", lambda f: closedloop.closed_loop_poles("sys"), "sys"),
    # --- analysis.frequency
    ("check_frequency_options fmin", lambda f: frequency.check_frequency_options(-1, 30, 400, "FR"), "fmin"),
    ("check_frequency_options points", lambda f: frequency.check_frequency_options(0.1, 30, 10 ** 6, "FR"), "points"),
    ("check_frequency_options input", lambda f: frequency.check_frequency_options(0.1, 30, 400, "XX"), "input"),
    ("frequency_grid order", lambda f: frequency.frequency_grid(30.0, 0.1), "fmin"),
    ("frequency_grid points float", lambda f: frequency.frequency_grid(points=1.5), "points"),
    ("frequency_response vehicle", lambda f: frequency.frequency_response("car"), "vehicle"),
    ("frequency_response gains", lambda f: frequency.frequency_response(None, np.zeros((1, 3, 14))), "gains"),
    ("frequency_response input", lambda f: frequency.frequency_response(None, input_corner="XX"), "input"),
    ("frequency_response names", lambda f: frequency.frequency_response(None, names=["a", "b"], points=4), "names"),
    ("FrequencyResponse.peaks", lambda f: frequency.frequency_response(None, points=4).peaks(5), "loop"),
]


def test_the_table_is_large_and_its_ids_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) >= 150 and len(set(ids)) == len(ids)


class _Fixtures(dict):
    """The module's fixtures, each made when a call first asks for it (``f["res"]``)."""

    def __init__(self, request):
        super().__init__()
        self.request = request

    def __missing__(self, name):
        self[name] = self.request.getfixturevalue(name)
        return self[name]


@pytest.mark.parametrize("call,needle", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_misuse_raises_the_librarys_own_error_naming_the_parameter(call, needle, request):
    with pytest.raises(E.SuspensionError) as exc:
        call(_Fixtures(request))
    assert needle in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_type_error_is_still_a_type_error_and_a_value_error_a_value_error():
    """The library's errors subclass the built-in ones, so ``except TypeError`` / ``except ValueError``
    around a call still catch them."""
    with pytest.raises(TypeError):
        plant.FullCar("car")
    with pytest.raises(ValueError):
        metrics.metrics(engine.simulate(V, MILD, duration_s=0.01), 3)
    with pytest.raises(KeyError):
        engine.simulate(V, MILD, duration_s=0.01)["nope"]


def test_numpy_numbers_are_numbers():
    """``np.int64(1300)`` is a mass as ``np.float64(1300)`` is, stored as the float it is."""
    for x in (np.int64(1300), np.float64(1300.0), np.int32(1300), np.float32(1300.0)):
        v = VehicleParams(sprung_mass_kg=x)
        assert v.sprung_mass_kg == 1300.0 and type(v.sprung_mass_kg) is float
    assert v == VehicleParams(sprung_mass_kg=1300)


def test_metrics_of_one_scenario_of_a_batch_needs_its_index():
    res = engine.simulate([V, VehicleParams(sprung_mass_kg=1500.0)], MILD, duration_s=0.05)
    with pytest.raises(E.ParameterError, match=r"i = None: res holds 2 scenarios; give i, 0 to 1"):
        metrics.metrics(res)
    assert metrics.metrics(res, 1) != metrics.metrics(res, 0)
    one = engine.simulate(V, MILD, duration_s=0.05)
    assert metrics.metrics(one) == metrics.metrics(one, 0)  # one scenario: no index needed


def test_none_is_not_the_passive_controller():
    with pytest.raises(E.ParameterTypeError, match="controller = None"):
        engine.simulate(V, MILD, None, duration_s=0.01)
    a = engine.simulate(V, MILD, duration_s=0.05)  # the default is the name 'passive'
    b = engine.simulate(V, MILD, "passive", duration_s=0.05)
    c = engine.simulate(V, MILD, PassiveController(), duration_s=0.05)
    assert np.array_equal(a["deflection"], b["deflection"]) and np.array_equal(a["deflection"], c["deflection"])
