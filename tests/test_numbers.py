"""Issue 20.8: numbers beyond a float, from any file, option or API call, go through the one
validator (:mod:`suspension.validation`) and are refused in one line naming the field: integers of
400 and 5000 digits, denormals (1e-320), draws that overflow, ``1_0`` (Python's float reads it as
10), a factor of 1e100, an LQR weight whose square overflows; ``modes --json`` never prints NaN.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from suspension import cli
from suspension.exceptions import ParameterError, SimulationError
from suspension.model.params import Config, VehicleParams, load_config
from suspension.model.road import ProfileRoad, parse_road
from suspension.studies.study import load_study, parse_study
from suspension.validation import FLOAT_TINY, check_number, is_finite_number, is_number, parse_number, short_repr

BIG400 = "9" * 400
BIG5000 = "9" * 5000


def _cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:  # argparse's own refusals exit from inside main
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, [line for line in cap.err.splitlines() if line.strip()]


# ------------------------------------------------------------------------------ the validator itself
@pytest.mark.parametrize("value,needle", [
    (10 ** 400, "an integer of 401 digits: must be a finite number (this one is beyond the range of a float"),
    (-(10 ** 5000), "an integer of 5001 digits: must be a finite number"),
    (1e-320, "must be 0 or of magnitude >= 2.2e-308 (a denormal float"),
    (-5e-324, "denormal"),
    (float("inf"), "must be a finite number"),
    (np.float64("nan"), "must be a finite number"),
    (np.bool_(True), "must be a number"),
    (True, "must be a number"),
    (1 + 0j, "must be a number"),
], ids=["400 digits", "5000 digits", "1e-320", "-5e-324", "inf", "nan", "np.bool_", "bool", "complex"])
def test_check_number_refuses_what_is_no_float(value, needle):
    with pytest.raises(ParameterError) as exc:
        check_number("x", value, lo=0.0, strict=False)
    assert needle in str(exc.value) and str(exc.value).startswith("x = ")


def test_check_number_takes_every_real_number_type_and_zero():
    for v in (3, 3.0, np.int64(3), np.int8(3), np.float32(3.0), np.uint16(3)):
        assert check_number("x", v) == 3.0 and type(check_number("x", v)) is float
    assert check_number("x", 0.0, lo=0.0, strict=False) == 0.0  # zero is no denormal
    assert check_number("x", FLOAT_TINY) == FLOAT_TINY  # the smallest normal float is a float
    assert is_number(np.int64(1)) and not is_number(np.bool_(False)) and not is_number("1")
    assert not is_finite_number(10 ** 400) and is_finite_number(10 ** 300)


@pytest.mark.parametrize("text,value", [("0.05", 0.05), (" -3 ", -3.0), ("1e3", 1000.0), (".5", 0.5), ("5.", 5.0),
                                        ("+2E-2", 0.02), ("1" + "0" * 300, 1e300)])
def test_parse_number_reads_plain_decimals(text, value):
    assert parse_number("x", text) == value


@pytest.mark.parametrize("text,needle", [
    ("1_0", "must be a number written in decimal"),  # float("1_0") is 10
    ("0x10", "must be a number written in decimal"),
    ("1 0", "must be a number written in decimal"),
    ("", "must be a number written in decimal"),
    ("nan", "x = nan: must be a finite number"),
    ("-Infinity", "x = -inf: must be a finite number"),
    ("1e400", "beyond the range of a float"),
    (BIG400, "beyond the range of a float"),
    (BIG5000, "beyond the range of a float"),
    ("1e-320", "denormal"),
])
def test_parse_number_refuses(text, needle):
    with pytest.raises(ParameterError, match="^x = ") as exc:
        parse_number("x", text)
    assert needle in str(exc.value)
    assert len(str(exc.value)) < 300  # a 5000-digit text is not echoed whole


def test_parse_number_of_whole_numbers():
    assert parse_number("n", "42", integer=True) == 42
    for text in ("1_0", "1.0", "1e3", "9" * 19, BIG5000):
        with pytest.raises(ParameterError, match="^n = "):
            parse_number("n", text, integer=True)
    assert short_repr(10 ** 5000) == "an integer of 5001 digits"


# ------------------------------------------------------------------------------ config files (TOML)
@pytest.mark.parametrize("value,needle", [
    (BIG400, "vehicle.sprung_mass_kg = an integer of 400 digits: must be a finite number"),
    (BIG5000, "holds a number beyond any float"),
    ("1e-320", "vehicle.sprung_mass_kg = 1e-320: must be 0 or of magnitude >= 2.2e-308"),
    ("inf", "vehicle.sprung_mass_kg = inf: must be a finite number"),
])
def test_config_numbers_beyond_a_float_are_one_line_exit_2(tmp_path, capsys, value, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[vehicle]\nsprung_mass_kg = {value}\n")
    out = tmp_path / "out"
    rc, _, err = _cli(capsys, "simulate", "--config", str(cfg), "--road", "mild", "--duration", "0.1", "--out",
                      str(out))
    assert rc == 2 and len(err) == 1 and err[0].startswith("suspension: error: config file ") and needle in err[0]
    assert not out.exists() and len(err[0]) < 400


def test_a_denormal_damping_is_refused_where_zero_is_allowed():
    assert VehicleParams(damper_front_nspm=0.0).damper_front_nspm == 0.0
    with pytest.raises(ParameterError, match="vehicle.damper_front_nspm = 1e-320: must be 0 or of magnitude"):
        VehicleParams(damper_front_nspm=1e-320)


def test_lqr_force_ref_whose_square_overflows_is_ours_not_python_controls(tmp_path):
    from suspension.registry import make_controller

    with pytest.raises(ParameterError, match="lqr.force_ref_n = 1e-300: outside the plausible range"):
        Config.from_dict({"lqr": {"force_ref_n": 1e-300}})
    # deliberately, for research: still one clear error before any run, not "R must be a symmetric matrix"
    cfg = Config.from_dict({"lqr": {"force_ref_n": 1e-300}, "research": {"allow_implausible": True}})
    with pytest.raises(ParameterError) as exc:
        make_controller("lqr", cfg)
    assert "force_ref_n = 1e-300" in str(exc.value) and "not finite" in str(exc.value)
    assert "symmetric" not in str(exc.value)


# ------------------------------------------------------------------------------ study files
def _study(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,needle", [
    (f'[study]\nchunk_size = {BIG400}\n[parameters]\n"road.height_m" = 0.02\n',
     "study.chunk_size = an integer of 400 digits"),
    (f'[study]\nchunk_size = {BIG5000}\n[parameters]\n"road.height_m" = 0.02\n', "holds a number beyond any float"),
    ('[study]\nchunk_size = 1e15\n[parameters]\n"road.height_m" = 0.02\n',
     "study.chunk_size = 1000000000000000.0: must be a finite whole number >= 1 and <= 1e+06"),
    (f'[study]\nkind = "montecarlo"\nsamples = {BIG400}\n[parameters]\n"road.height_m" = 0.02\n', "study.samples"),
    ('[study]\nkind = "montecarlo"\nsamples = 3\n[parameters]\n'
     '"vehicle.sprung_mass_kg" = {uniform = [-1e308, 1e308]}\n',
     "vehicle.sprung_mass_kg.uniform = [-1e+308, 1e+308]: its draws would overflow a float"),
    ('[study]\nkind = "montecarlo"\nsamples = 3\n[parameters]\n"vehicle.sprung_mass_kg" = {normal = [1300, 1e308]}\n',
     "its draws would overflow a float"),
    ('[parameters]\n"road.height_m" = 1e-320\n', "denormal"),
    (f'[parameters]\n"road.height_m" = [0.02, {BIG400}]\n', "an integer of 400 digits"),
])
def test_study_numbers_beyond_a_float_are_refused(tmp_path, text, needle):
    with pytest.raises(ParameterError) as exc:
        load_study(_study(tmp_path, text))
    assert needle in str(exc.value) and len(str(exc.value)) < 400


def test_a_large_seed_is_kept_exactly_not_rounded_through_a_float():
    src = {"study": {"kind": "montecarlo", "samples": 2, "seed": 2 ** 62 + 1},
           "parameters": {"road.height_m": {"uniform": [0.01, 0.02]}}}
    a, b = parse_study(src), parse_study({**src, "study": {**src["study"], "seed": 2 ** 62}})
    assert a.scenarios != b.scenarios  # 2^62 + 1 and 2^62 are one float, but two seeds


# ------------------------------------------------------------------------------ road specs and CSVs
@pytest.mark.parametrize("spec,needle", [
    ("bump:height_m=1_0", "height_m = '1_0' must be a number written in decimal"),
    ("bump:height_m=0.0_5", "must be a number written in decimal"),
    ("sine:amplitude_m=0.01,wavelength_m=1_0", "wavelength_m = '1_0'"),
    ("mild:speed_mps=1_0", "road.speed_mps = '1_0'"),
    ("iso8608:C,length_m=1_000", "length_m = '1_000'"),
    (f"bump:height_m={BIG400}", "beyond the range of a float"),
    ("bump:height_m=1e-320", "denormal"),
    ("bump:height_m=0x1", "must be a number written in decimal"),
])
def test_road_spec_numbers_are_read_strictly(spec, needle):
    with pytest.raises(ParameterError) as exc:
        parse_road(spec)
    assert needle in str(exc.value)


@pytest.mark.parametrize("row,needle", [
    ("1_0,0,0", "line 3 is '1_0,0,0'; each field must be a number written in decimal"),
    ("10,0,0x1", "must be a number written in decimal"),
    (f"10,{BIG400},0", "line 3: left_m = '99999"),
    ("10,1e400,0", "beyond the range of a float"),
    ("10,1e-320,0", "denormal"),
])
def test_csv_numbers_are_read_strictly(tmp_path, row, needle):
    p = tmp_path / "r.csv"
    p.write_text(f"x_m,left_m,right_m\n-5,0,0\n{row}\n20,0,0\n")
    with pytest.raises(ParameterError) as exc:
        ProfileRoad.from_csv(p)
    assert needle in str(exc.value) and "road file" in str(exc.value) and len(str(exc.value)) < 400


def test_an_underscore_no_longer_reads_as_ten(tmp_path):
    """Before: ``1_0`` in a CSV was the number 10; ``10`` itself still is."""
    p = tmp_path / "r.csv"
    p.write_text("x_m,left_m,right_m\n-5,0,0\n10,0,0\n40,0,0\n")
    assert ProfileRoad.from_csv(p).x_m.tolist() == [-5.0, 10.0, 40.0]


# ------------------------------------------------------------------------------ command-line options
@pytest.mark.parametrize("args,needle", [
    (["simulate", "--road", "mild", "--duration", "1_0"], "argument --duration: '1_0': must be a number written"),
    (["simulate", "--road", "mild", "--dt", "1e-320"], "argument --dt: 1e-320: must be 0 or of magnitude"),
    (["simulate", "--road", "mild", "--speed", "1e400"], "argument --speed: '1e400': must be a finite number"),
    (["simulate", "--road", "iso8608:C", "--seed", BIG400], "argument --seed: '99999"),
    (["simulate", "--road", "iso8608:C", "--seed", "1_0"], "argument --seed: '1_0': must be a whole number"),
    (["simulate", "--road", "mild", "--decimate", "1_0"], "argument --decimate"),
    (["simulate", "--road", "mild", "--duration", BIG5000], "argument --duration"),
    (["simulate", "--road", "mild", "--animate", "--animate-exaggeration", "1e100"],
     "--animate-exaggeration = 1e+100: must be > 0 and <= 1000"),
    (["inner-loop", "tracking", "--theta-factor", "1_4"], "argument --theta-factor"),
    (["inner-loop", "frequency", "--masses", "1_300,1500"], "--masses = '1_300,1500'"),
    (["frequency", "--points", "4_0"], "argument --points"),
    (["frequency", "--fmax-hz", "1e400"], "argument --fmax-hz"),
    (["compare", "--controllers", "passive", "--road", "mild", "--duration", "1_0"], "argument --duration"),
])
def test_cli_numbers_are_read_strictly_one_line_exit_2(tmp_path, capsys, args, needle):
    out = tmp_path / "out"
    rc, _, err = _cli(capsys, *args, "--out", str(out))
    assert rc == 2 and len(err) == 1 and err[0].startswith("suspension: error: ") and needle in err[0], err
    assert not out.exists() and len(err[0]) < 400


def test_cli_workers_are_read_strictly(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nduration_s = 0.05\n[parameters]\n"road.height_m" = 0.02\n')
    rc, _, err = _cli(capsys, "sweep", str(study), "--out", str(tmp_path / "o"), "--workers", "1_0")
    assert rc == 2 and "argument --workers" in err[0] and not (tmp_path / "o").exists()


def test_the_exaggeration_is_refused_before_the_run(tmp_path, capsys):
    rc, _, err = _cli(capsys, "simulate", "--road", "mild", "--duration", "30", "--animate",
                      "--animate-exaggeration", "1e100", "--out", str(tmp_path / "o"))
    assert rc == 2 and len(err) == 1 and "simulate:" not in " ".join(err)  # no progress: nothing ran


# ------------------------------------------------------------------------------ modes --json
def test_modes_json_is_strict_json(capsys):
    rc, out, _ = _cli(capsys, "modes", "--json")
    assert rc == 0
    rows = json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in modes --json"))
    assert len(rows) == 7 and all(np.isfinite(r["frequency_hz"]) for r in rows)


def test_modes_of_a_car_with_no_modes_is_an_error_never_nan(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[research]\nallow_implausible = true\n[vehicle]\nsprung_mass_kg = 1e-300\n")
    for extra in (["--json"], []):
        rc, out, err = _cli(capsys, "modes", "--config", str(cfg), *extra)
        assert rc == 1 and out == "" and len(err) == 1 and "not numbers" in err[0] and "nan" not in out.lower()
    from suspension.model.plant import modes

    with pytest.raises(SimulationError, match="modes are not numbers"):
        modes(load_config(cfg).vehicle)


# ------------------------------------------------------------------------------ the API
def test_api_numbers_go_through_the_validator():
    from suspension.model.road import BumpRoad
    from suspension.simulation.engine import simulate

    with pytest.raises(ParameterError, match="an integer of 401 digits"):
        VehicleParams(a_m=10 ** 400)
    with pytest.raises(ParameterError, match="road.height_m = 1e-320"):
        BumpRoad(1e-320)
    with pytest.raises(ParameterError, match="duration = an integer of 401 digits"):
        simulate(VehicleParams(), BumpRoad(0.02), duration_s=10 ** 400)
    with pytest.raises(ParameterError, match="dt = 1e-320"):
        simulate(VehicleParams(), BumpRoad(0.02), dt_s=1e-320)
