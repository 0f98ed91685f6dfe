"""The controller knobs of the config ([lqr], [backstepping], [design]) and ``suspension config show``.

Checked against what does not go through the code under test: the LQR gain against scipy's
Riccati solver on the same weights, the backstepping forces against the body accelerations they
must give on the linear car, the design overrides against the preset spec built by hand, and
``config show`` by reading its TOML back with tomllib.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib

import numpy as np
import pytest

from suspension.cli import main
from suspension.controllers.base import Observation
from suspension.design import PRESETS, DesignCache, HinfSpec, preset_spec, spec_hash
from suspension.design.spec import DEFAULT_PRESET
from suspension.exceptions import ParameterError
from suspension.model.batch import CarBatch
from suspension.model.fuzzy import Membership
from suspension.model.params import (
    PLAUSIBLE,
    BacksteppingParams,
    Config,
    DesignOverrides,
    LqrParams,
    VehicleParams,
    load_config,
    save_config,
)
from suspension.model.plant import FullCar
from suspension.outputs import provenance
from suspension.registry import design_spec, make_controller


def _write(tmp_path, text: str):
    p = tmp_path / "c.toml"
    p.write_text(text, encoding="utf-8")
    return p


# --- [lqr] and [backstepping]: validated like every other table -----------------------------------

@pytest.mark.parametrize("section,key,value,needle", [
    ("lqr", "force_ref_n", "0", "must be > 0 N"),
    ("lqr", "force_ref_n", "-1000.0", "must be > 0 N"),
    ("lqr", "deflection_ref_m", "nan", "finite"),
    ("lqr", "deflection_ref_m", '"0.01"', "must be a number"),
    ("lqr", "accel_weight", "-1.0", "must be >= 0"),
    ("lqr", "accel_weight", "true", "must be a number"),
    ("lqr", "tyre_load_ref_n", "0", "must be > 0 N"),
    ("lqr", "tyre_load_ref_n", '"950"', "must be a number"),
    ("lqr", "tyre_load_ref_n", "-inf", "finite"),
    ("lqr", "tyre_load_ref_n", "0.5", "outside the plausible range 1 to 1e+07 N"),
    ("backstepping", "c1", "0.0", "must be > 0 1/s"),
    ("backstepping", "c2", "inf", "finite"),
    ("backstepping", "c2", '"ten"', "must be a number"),
    ("backstepping", "wheel_damping_factor", "-0.5", "must be >= 0"),
])
def test_new_tables_refuse_a_bad_value_naming_file_field_and_value(tmp_path, section, key, value, needle):
    p = _write(tmp_path, f"[{section}]\n{key} = {value}\n")
    with pytest.raises(ParameterError) as e:
        load_config(p)
    msg = str(e.value)
    assert f"{section}.{key} = " in msg and needle in msg and "c.toml" in msg
    written = tomllib.loads(f"v = {value}")["v"]
    assert repr(written) in msg


@pytest.mark.parametrize("section,allowed", [
    ("lqr", "accel_weight, deflection_ref_m, force_ref_n, tyre_load_ref_n"),
    ("backstepping", "c1, c2, wheel_damping_factor"),
])
def test_new_tables_refuse_an_unknown_key_naming_the_allowed(tmp_path, section, allowed):
    with pytest.raises(ParameterError, match=rf"{section}\.gain: unknown key; allowed keys are {allowed}"):
        load_config(_write(tmp_path, f"[{section}]\ngain = 1.0\n"))


def test_lqr_weights_from_the_config_give_the_riccati_gain_of_those_weights(tmp_path):
    from scipy.linalg import solve_continuous_are

    # a file written before [lqr] had tyre_load_ref_n loads, with the default (950 N)
    cfg = load_config(_write(tmp_path, "[lqr]\naccel_weight = 2.5\ndeflection_ref_m = 0.02\nforce_ref_n = 400\n"))
    assert cfg.lqr == LqrParams(accel_weight=2.5, deflection_ref_m=0.02, force_ref_n=400.0)
    assert cfg.lqr.tyre_load_ref_n == 950.0
    K = make_controller("lqr", cfg).gains[0]
    # the cost written out by hand, solved by scipy (not python-control, which lqr_gain uses)
    car = FullCar(cfg.vehicle)
    m = car.minimal
    C, D, Cd = m.C_accel, m.D_accel, m.C_deflection
    Ct = car.k_t[:, None] * m.C_tyre  # the dynamic tyre load's state part, N
    Q = 2.5 * C.T @ C + Cd.T @ Cd / 0.02 ** 2 + Ct.T @ Ct / 950.0 ** 2
    R = 2.5 * D.T @ D + np.eye(4) / 400.0 ** 2
    N = 2.5 * C.T @ D
    P = solve_continuous_are(m.A, m.B_u, Q, R, s=N)
    want = -np.linalg.solve(R, m.B_u.T @ P + N.T)
    assert K == pytest.approx(want, rel=1e-6, abs=1e-6 * np.abs(want).max())
    default = make_controller("lqr", Config()).gains[0]
    assert np.abs(K - default).max() > 0.1 * np.abs(default).max()  # the weights reached the gain


def _tyre_load_rms_iso(K, cfg, road_class="C", speed_mps=20.0):
    """RMS dynamic tyre load (N, per corner) of the linear closed loop ``A + B_u K`` on an ISO 8608
    road, from the road's spectrum and the frequency response (no simulation, no Riccati): the
    generator's band 0.011-10 cycle/m, left and right tracks independent, each rear wheel on its
    front wheel's track a wheelbase later."""
    from suspension.model.road import ISO_CLASSES

    car = FullCar(cfg.vehicle)
    m = car.minimal
    n = np.geomspace(0.011, 10.0, 1500)  # cycle/m
    f = n * speed_mps
    psd = ISO_CLASSES[road_class] * (n / 0.1) ** -2 / speed_mps  # one-sided, m^2/Hz, each track
    jw = 2j * np.pi * f
    # H(jw) = k_t (C_tyre (jw - A)^-1 B_w + D_tyre_w): corner tyre load per corner road height
    H = car.k_t[None, :, None] * (m.C_tyre @ np.linalg.solve(jw[:, None, None] * np.eye(14) - (m.A + m.B_u @ K),
                                                             m.B_w) + m.D_tyre_w)
    delay = np.exp(-jw * (cfg.vehicle.a_m + cfg.vehicle.b_m) / speed_mps)
    power = np.zeros((len(f), 4))
    for front in (0, 1):  # right track (FR, RR), left track (FL, RL)
        b = np.zeros((len(f), 4), complex)
        b[:, front], b[:, front + 2] = 1.0, delay
        power += np.abs(np.einsum("fij,fj->fi", H, b)) ** 2
    return np.sqrt(np.trapezoid(power * psd[:, None], f, axis=0))


def test_the_tyre_load_weight_brings_the_lqr_to_the_passive_cars_road_holding():
    """A stronger tyre-load weight (a smaller tyre_load_ref_n) lowers the LQR's RMS dynamic tyre load
    on ISO 8608 C at 20 m/s, and the default meets the goal it was chosen for (no worse than passive
    at any corner), by a linear spectral analysis of the closed loop, apart from the simulations of
    scripts/lqr_tyre_weight.py that chose it (0.985x there; here about 0.975x)."""
    cfg = Config()
    passive = _tyre_load_rms_iso(np.zeros((4, 14)), cfg)
    worst = {}
    for ref in (1e7, 3000.0, None):  # no term, a weak term, the default
        lqr = cfg if ref is None else dataclasses.replace(cfg, lqr=cfg.lqr.replace(tyre_load_ref_n=ref))
        worst[ref] = (_tyre_load_rms_iso(make_controller("lqr", lqr).gains[0], cfg) / passive).max()
    assert worst[1e7] > 1.2  # without the term the LQR gives road holding away (about 1.36x)
    assert worst[1e7] > worst[3000.0] > worst[None]
    assert worst[None] <= 1.0


def test_lqr_gain_refuses_an_unknown_or_bad_weight():
    from suspension.controllers.statefbk import lqr_gain

    with pytest.raises(ParameterError, match="weights.accel_weight: unknown; allowed: accel, deflection_ref_m"):
        lqr_gain(weights={"accel_weight": 1.0})
    with pytest.raises(ParameterError, match=r"lqr.force_ref_n = -1.0: must be > 0"):
        lqr_gain(weights={"force_ref_n": -1.0})
    with pytest.raises(ParameterError, match=r"lqr.tyre_load_ref_n = 0.0: must be > 0"):
        lqr_gain(weights={"tyre_load_ref_n": 0.0})


def test_backstepping_gains_reach_the_controller_and_shape_the_body_motion(tmp_path):
    from suspension.controllers.backstepping import WHEEL_DAMPING_FACTOR

    assert BacksteppingParams().wheel_damping_factor == WHEEL_DAMPING_FACTOR  # one default, two places
    cfg = load_config(_write(tmp_path, "[backstepping]\nc1 = 4\nc2 = 7.5\nwheel_damping_factor = 0.5\n"))
    assert cfg.backstepping == BacksteppingParams(c1=4.0, c2=7.5, wheel_damping_factor=0.5)
    ctrl = make_controller("backstepping", cfg)
    assert (ctrl.c1, ctrl.c2) == (4.0, 7.5)
    c_s = np.array([cfg.vehicle.damper_front_nspm] * 2 + [cfg.vehicle.damper_rear_nspm] * 2)
    assert ctrl.wheel_damping_ns_per_m == pytest.approx(0.5 * c_s)
    # Without the wheel damper, on the linear car the forces must give the body
    # q'' = -(1 + c1 c2) q - (c1 + c2) q' exactly.
    cfg = Config.from_dict({"backstepping": {"c1": 4, "c2": 7.5, "wheel_damping_factor": 0}})
    ctrl = make_controller("backstepping", cfg)
    rng = np.random.default_rng(3)
    x = rng.normal(scale=1e-3, size=(3, 14))
    car = FullCar(cfg.vehicle).minimal
    u = ctrl(Observation(0.0, x, np.zeros((3, 4)), np.zeros((3, 4)), np.zeros((3, 4))), CarBatch(cfg.vehicle))
    assert np.abs(u).max() < cfg.actuator.force_limit_n  # not saturated: the law holds as written
    qdd = (x @ car.A.T + u @ car.B_u.T)[:, 7:10]
    want = -(1 + 4.0 * 7.5) * x[:, 0:3] - (4.0 + 7.5) * x[:, 7:10]
    assert qdd == pytest.approx(want, rel=1e-9, abs=1e-12)


# --- [design]: overrides on top of the preset ---------------------------------------------------

def test_a_design_override_reaches_the_spec_and_changes_the_cache_key(tmp_path):
    cfg = load_config(_write(tmp_path, "[design]\nkappa = 2e-4\ndelta_m = 0.02\n"
                                       "[design.membership]\nhigh_m = 0.075\nshape = \"linear\"\n"))
    for preset in PRESETS:
        base = preset_spec(preset, cfg.vehicle, cfg.actuator.force_limit_n, actuator=cfg.actuator, arc=cfg.arc)
        spec = design_spec("fuzzy-hinf", cfg, preset)
        want = dataclasses.replace(base, name=f"{preset}+overrides", kappa=2e-4, delta_m=0.02,
                                   membership=Membership(base.membership.low_m, 0.075, "linear"))
        assert spec == want
        assert spec_hash(cfg.vehicle, spec) != spec_hash(cfg.vehicle, base)
        cache = DesignCache(tmp_path / "cache")
        assert cache.path_for(cfg.vehicle, spec) != cache.path_for(cfg.vehicle, base)
        assert cache.path_for(cfg.vehicle, spec).name.startswith(f"design-{preset}+overrides-")
    single = design_spec("hinf", cfg)
    assert (single.kappa, len(single.rules), single.name) == (2e-4, 1, f"{DEFAULT_PRESET}-single+overrides")
    # no [design]: the preset itself, same key as before this table existed
    d = Config()
    assert design_spec("fuzzy-hinf", d) == preset_spec(DEFAULT_PRESET, d.vehicle, d.actuator.force_limit_n,
                                                       actuator=d.actuator, arc=d.arc)
    # the run's provenance records the overrides
    assert provenance(cfg)["config"]["design"] == {"delta_m": 0.02, "kappa": 2e-4,
                                                   "membership": {"high_m": 0.075, "shape": "linear"}}


def test_an_integer_override_is_the_same_spec_as_its_float(tmp_path):
    a = design_spec("fuzzy-hinf", Config.from_dict({"design": {"sigma_n": 9000, "membership": {"low_m": 0}}}))
    b = design_spec("fuzzy-hinf", Config.from_dict({"design": {"sigma_n": 9000.0, "membership": {"low_m": 0.0}}}))
    assert a == b and spec_hash(VehicleParams(), a) == spec_hash(VehicleParams(), b)


def test_rho_none_takes_rho_from_the_road_energy():
    spec = design_spec("fuzzy-hinf", Config.from_dict({"design": {"rho": "none", "road_energy": 0.05}}), "paper")
    assert spec.rho is None and spec.road_energy == 0.05
    spec = design_spec("fuzzy-hinf", Config.from_dict({"design": {"max_pole_radps": "none"}}))
    assert spec.max_pole_radps is None


@pytest.mark.parametrize("text,needle", [
    ("epsilon = 1.5", "design.epsilon = 1.5: must be in (0, 1)"),
    ("delta_m = -0.01", "design.delta_m = -0.01: must be a finite number > 0"),
    ("kappa = \"small\"", "design.kappa = 'small'"),
    ("common_lyapunov = 1", "design.common_lyapunov = 1: must be true or false"),
    ("solver = \"MOSEK\"", "design.solver = 'MOSEK': must be CLARABEL or SCS"),
    ("max_pole_radps = -5.0", "design.max_pole_radps = -5.0: must be null (no pole region)"),
    ("gamma = 1.0", "design.gamma: unknown key; allowed: " + ", ".join(sorted(
        {f.name for f in dataclasses.fields(HinfSpec)} - {"name", "actuator", "arc", "rules", "membership"}))
     + " and the table [design.membership]"),
    ("name = \"mine\"", "design.name: not settable in [design]: the preset's name"),
    ("rules = [[1, 1, 1, 1]]", "design.rules: not settable in [design]: the rule table is the controller's"),
    ("actuator = 1", "design.actuator: not settable in [design]: the cascade certificate checks the config's"
                     " own actuator; set it in [actuator]"),
    ("arc = 1", "design.arc: not settable in [design]"),
    ("membership = 0.02", "design.membership = 0.02: must be a table [design.membership]"),
    ("[design.membership]\nhigh_m = 0.01", "design.membership.high_m = 0.01: must be > low_m = 0.0"),
    ("[design.membership]\nshape = \"step\"", "design.membership.shape = 'step': must be 'cosine' or 'linear'"),
    ("[design.membership]\nmid_m = 0.01", "design.membership.mid_m: unknown key; allowed: high_m, low_m, shape"),
    ("[design.solver]\nname = \"SCS\"", "design.solver: a table; the only sub-table of [design] is"
                                         " [design.membership]"),
])
def test_a_bad_design_table_is_one_error_from_the_cli_before_any_work(tmp_path, capsys, text, needle):
    p = _write(tmp_path, f"[design]\n{text}\n")
    out = tmp_path / "never"
    for argv in (["config", "show", "--config", str(p)],
                 ["simulate", "--controller", "passive", "--road", "mild", "--config", str(p), "--out", str(out)],
                 ["design", "--config", str(p), "--out", str(tmp_path / "d.json")]):
        assert main(argv) == 2
        cap = capsys.readouterr()
        assert cap.out == "" and cap.err.count("\n") == 1, argv
        assert cap.err.startswith(f"suspension: error: config file {str(p)!r}: ") and needle in cap.err, cap.err
    assert not out.exists() and not (tmp_path / "d.json").exists()


@pytest.mark.parametrize("table,preset,needle", [
    ({"rho": "none"}, "paper", "design.road_energy = None: must be > 0 when rho is taken from the road"
                               " (with the [design] overrides on the 'paper' preset)"),
    ({"rho": "none", "road_energy": 0.05}, "clearance", "design.rho = None with rule_form = 'two-gain'"),
    ({"road_energy": 0.05}, "paper", "design.road_energy = 0.05: unused while rho = 0.0001"),
])
def test_a_value_only_some_presets_take_is_refused_on_the_others(tmp_path, capsys, table, preset, needle):
    cfg = Config.from_dict({"design": table})
    with pytest.raises(ParameterError) as e:
        design_spec("fuzzy-hinf", cfg, preset)
    assert needle in str(e.value)
    design_spec("fuzzy-hinf", cfg, "physical")  # rho from the mild road's energy: both are its own form
    text = "[design]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in table.items())
    p = _write(tmp_path, text)
    assert main(["config", "show", "--preset", preset, "--config", str(p)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and needle in cap.err and cap.err.count("\n") == 1
    assert main(["design", "--preset", preset, "--config", str(p), "--out", str(tmp_path / "d.json")]) == 2
    assert needle in capsys.readouterr().err and not (tmp_path / "d.json").exists()


# --- config show ---------------------------------------------------------------------------------

def _show(capsys, *argv: str) -> str:
    assert main(["config", "show", *argv]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    return cap.out


def _section_lines(text: str, header: str) -> list[str]:
    lines = text.splitlines()
    i = lines.index(header)
    out = []
    for line in lines[i + 1:]:
        if line.startswith("["):
            break
        out.append(line)
    return out


def test_config_show_prints_every_table_and_field_with_units_and_defaults(capsys):
    text = _show(capsys)
    data = tomllib.loads(text)
    cfg = Config()
    for name in ("vehicle", "actuator", "arc", "lqr", "backstepping"):
        record = getattr(cfg, name)
        assert data[name] == dataclasses.asdict(record), name  # every field, its value
        for f in dataclasses.fields(record):
            line = next(x for x in _section_lines(text, f"[{name}]") if x.startswith(f"{f.name} = "))
            m = re.search(r"  # (?:(.+?); )?default (.+?)(?:; plausible (\S+) to (\S+))?$", line)
            assert m, line
            assert (m.group(1) or "") == f.metadata["unit"], line
            assert tomllib.loads(f"v = {m.group(2)}")["v"] == f.default, line
            rng = PLAUSIBLE.get(f"{name}.{f.name}")  # every number shows its plausible range
            assert (rng is None) == (m.group(3) is None) == (f.metadata.get("kind", float) is not float), line
            if rng is not None:
                assert (float(m.group(3)), float(m.group(4))) == rng[:2], line
    assert data["design"] == {"membership": {}}  # nothing overridden: the preset's values are comments
    assert Config.from_dict(data) == cfg


def _uncomment_design(text: str) -> str:
    out, in_design = [], False
    for line in text.splitlines():
        if line.startswith("["):
            in_design = line.startswith("[design")
        m = re.match(r"# (\w+ = .+?)(  # .*)?$", line)
        out.append(m.group(1) if in_design and m else line)
    return "\n".join(out)


@pytest.mark.parametrize("preset", PRESETS)
def test_config_show_commented_design_lines_are_the_preset(capsys, preset):
    """Uncommenting every ``# key = value`` line of [design] gives the preset's spec."""
    cfg = Config.from_dict(tomllib.loads(_uncomment_design(_show(capsys, "--preset", preset))))
    spec = design_spec("fuzzy-hinf", cfg, preset)
    assert spec.name == f"{preset}+overrides"
    d = Config()  # the preset as the registry builds it for the default config, by hand
    want = preset_spec(preset, d.vehicle, d.actuator.force_limit_n, actuator=d.actuator, arc=d.arc)
    assert dataclasses.replace(spec, name=preset) == want
    objects = {"name", "actuator", "arc", "rules", "membership"}
    assert set(cfg.design.to_dict()) == {f.name for f in dataclasses.fields(HinfSpec)} - objects | {"membership"}
    assert set(cfg.design.to_dict()["membership"]) == {"low_m", "high_m", "shape"}


def test_config_show_round_trips_an_edited_config(tmp_path, capsys):
    cfg = Config.from_dict({
        "vehicle": {"sprung_mass_kg": 1450.0, "bump_stops": False},
        "actuator": {"command_path": "filtered", "theta": 4.1e11},
        "arc": {"c1": 80.0}, "lqr": {"force_ref_n": 750.0}, "backstepping": {"c2": 12.0},
        "design": {"kappa": 2e-4, "rho": "none", "road_energy": 0.04, "membership": {"high_m": 0.075}},
    })
    src = tmp_path / "src.toml"
    save_config(cfg, src)
    assert load_config(src) == cfg  # save_config writes the new tables too
    shown = tmp_path / "shown.toml"
    shown.write_text(_show(capsys, "--config", str(src), "--preset", "paper"), encoding="utf-8")
    assert load_config(shown) == cfg
    # an edited value of the shown text survives a load, and a second show
    text = shown.read_text().replace("\nforce_ref_n = 750.0", "\nforce_ref_n = 600.0")
    text = text.replace("\n# sigma_n = 10000.0", "\nsigma_n = 12000.0")
    shown.write_text(text, encoding="utf-8")
    edited = load_config(shown)
    assert edited.lqr.force_ref_n == 600.0 and edited.arc.force_ref_n == cfg.arc.force_ref_n
    assert design_spec("fuzzy-hinf", edited, "paper").sigma_n == 12000.0
    again = tmp_path / "again.toml"
    again.write_text(_show(capsys, "--config", str(shown), "--preset", "paper"), encoding="utf-8")
    assert load_config(again) == edited


def test_design_overrides_record_compares_and_hashes():
    a = DesignOverrides.from_dict({"kappa": 2e-4, "epsilon": 0.9, "membership": {"shape": "linear"}})
    b = DesignOverrides.from_dict({"epsilon": 0.9, "kappa": 2e-4, "membership": {"shape": "linear"}})
    assert a == b and hash(a) == hash(b) and hash(Config(design=a)) == hash(Config(design=b))
    assert not DesignOverrides.from_dict({"membership": {}})


def test_a_field_added_to_the_spec_is_settable_without_touching_the_overrides(monkeypatch):
    """[design] is built from HinfSpec's fields: a new number is settable, a new object refused."""
    import suspension.design.overrides as ov

    @dataclasses.dataclass(frozen=True)
    class NewSpec(HinfSpec):
        new_gain_per_s: float = 1.0
        table: tuple[float, ...] = ()

    monkeypatch.setattr(ov, "HinfSpec", NewSpec)
    base = NewSpec(**{f.name: getattr(preset_spec("paper"), f.name) for f in dataclasses.fields(HinfSpec)})
    out = ov.apply_overrides(base, DesignOverrides.from_dict({"new_gain_per_s": 3}))
    assert out.new_gain_per_s == 3.0 and isinstance(out.new_gain_per_s, float)
    with pytest.raises(ParameterError, match=r"design.table: not settable in \[design\]: not a number"):
        ov.apply_overrides(base, DesignOverrides.from_dict({"table": [1.0]}))


@pytest.mark.slow
def test_a_design_with_overrides_is_solved_apart_and_says_so(tmp_path):
    """One solve (~30 s): the overridden design is cached under its own key, named for it, and its
    bound moves the way the override says (a looser rattle bound: gamma no larger)."""
    from suspension.registry import design_for

    cache = DesignCache(tmp_path / "cache")
    cfg = Config.from_dict({"design": {"delta_m": 0.03}})
    d = design_for("fuzzy-hinf", cfg, preset="paper", cache=cache)
    assert d.certified and d.spec.delta_m == 0.03 and d.spec.name == "paper+overrides"
    files = sorted(p.name for p in cache.path.glob("*.json"))  # (and the .lock the solve was taken under)
    assert files == [cache.path_for(cfg.vehicle, d.spec).name] and files[0].startswith("design-paper+overrides-")
    assert d.to_json()["preset"]["delta_m"] == 0.03
    paper = design_for("fuzzy-hinf", Config(), preset="paper", cache=DesignCache.from_environment())
    assert d.gamma <= paper.gamma * (1 + 1e-6)
    assert not np.allclose(d.gains, paper.gains)
