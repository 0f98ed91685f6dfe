import math

import pytest

from suspension.exceptions import ParameterError
from suspension.model.params import ActuatorParams, Config, VehicleParams, load_config, save_config


def test_defaults_are_table2():
    v = VehicleParams()
    assert (v.sprung_mass_kg, v.pitch_inertia_kgm2, v.roll_inertia_kgm2) == (1300, 1842, 550)
    assert (v.a_m, v.b_m, v.c_m, v.d_m) == (1.2, 1.4, 0.7, 0.8)
    assert v.spring_front_npm == v.spring_rear_npm == 16000
    assert v.tyre_front_npm == 190000 and v.unsprung_rear_kg == 60


@pytest.mark.parametrize("field,value,needle", [
    ("sprung_mass_kg", -5.0, "must be > 0"),
    ("sprung_mass_kg", 0.0, "must be > 0"),
    ("pitch_inertia_kgm2", math.nan, "finite"),
    ("spring_front_npm", math.inf, "finite"),
    ("roll_inertia_kgm2", "550", "must be a number"),
    ("tyre_liftoff", 1, "true or false"),
    ("damper_rear_nspm", -1.0, "must be >= 0"),
])
def test_refusals_name_field_value_and_rule(field, value, needle):
    with pytest.raises(ParameterError) as e:
        VehicleParams(**{field: value})
    msg = str(e.value)
    assert f"vehicle.{field}" in msg and needle in msg and repr(value) in msg


def test_unknown_key_and_section_refused():
    with pytest.raises(ParameterError, match="vehicle.mass: unknown key"):
        Config.from_dict({"vehicle": {"mass": 1.0}})
    with pytest.raises(ParameterError, match=r"\[engine\]: unknown section"):
        Config.from_dict({"engine": {}})


def test_toml_round_trip(tmp_path):
    cfg = Config(vehicle=VehicleParams(sprung_mass_kg=1500.0, spring_rear_npm=20000.0),
                 actuator=ActuatorParams(theta=5.0e11))
    path = tmp_path / "c.toml"
    save_config(cfg, path)
    assert load_config(path) == cfg


def test_bad_toml_is_one_clear_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[vehicle\nsprung_mass_kg = 1")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_config(p)


def test_actuator_cross_checks():
    with pytest.raises(ParameterError, match="theta_min"):
        ActuatorParams(theta_min=6e11)
    with pytest.raises(ParameterError, match="supply_pressure_pa"):
        ActuatorParams(supply_pressure_pa=0.0)
    with pytest.raises(ParameterError, match="spool_limit_m"):
        ActuatorParams(spool_limit_m=-1e-3)


@pytest.mark.parametrize("raw", [b"[vehicle]\nsprung_mass_kg = 1300 # \xe9t\xe9\n", b"\xff\xfe[\x00v\x00"])
def test_non_utf8_file_is_one_clear_error(tmp_path, raw):
    p = tmp_path / "latin1.toml"
    p.write_bytes(raw)
    with pytest.raises(ParameterError, match=r"latin1.toml'.*not UTF-8 text \(byte 0x.. on line \d\)") as e:
        load_config(p)
    assert "\n" not in str(e.value)


def test_config_shape_errors_name_the_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("vehicle = 5\n")
    with pytest.raises(ParameterError, match=r"c.toml'.*\[vehicle\] must be a table"):
        load_config(p)


def test_save_config_has_the_umask_mode(tmp_path):
    import os
    import stat

    old = os.umask(0o027)
    try:
        save_config(Config(), tmp_path / "c.toml")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "c.toml").stat().st_mode) == 0o640
    assert load_config(tmp_path / "c.toml") == Config()
