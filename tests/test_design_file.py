"""Design files are checked, not trusted: every field's type and shape, the vehicle they were made
for, and their certificate, re-run on every load (cached designs included).

One design is solved per session (the paper preset, in the cache shared with the other test
modules); every bad file is derived from it by editing its JSON.
"""

import copy
import hashlib
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shared import design_cache_dir
from suspension.cli import main
from suspension.design import DesignCache, load_design, preset_spec, save_design, spec_hash
from suspension.exceptions import DesignFileError, NotCertifiedError, ParameterError
from suspension.model.params import Config, VehicleParams
from suspension.registry import design_for, make_controller

DESIGN_FORMAT = "suspension-design/1"


@pytest.fixture(scope="session")
def good_file(tmp_path_factory) -> Path:
    cache = design_cache_dir(tmp_path_factory)
    path = cache / f"design-paper-{spec_hash(VehicleParams(), preset_spec('paper'))}.json"
    if not path.exists():  # the shipped design, as a cache file of the run's own
        save_design(DesignCache(cache).get_or_solve(VehicleParams(), preset_spec("paper")), path)
    return path


@pytest.fixture
def raw(good_file) -> dict:
    return json.loads(good_file.read_text())


def _write(tmp_path: Path, data, name: str = "design.json") -> Path:
    p = tmp_path / name
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


def _single_rule(raw: dict) -> dict:
    """Rule 1 of the 16-rule design alone: with the same common Q its LMIs still hold. Its
    certificate is made again for it (the stored one covers every field of the file)."""
    from suspension.design.certificate import certify
    from suspension.design.files import _read_design

    d = copy.deepcopy(raw)
    d["rules"] = [[1, 1, 1, 1]]
    d["preset"]["rules"] = [[1, 1, 1, 1]]
    d["preset"]["name"] = "paper-single"
    d["gains"] = d["gains"][:1]
    d["rule_gammas"] = d["rule_gammas"][:1]
    d["gamma"] = d["rule_gammas"][0]
    d["gamma_squared"] = d["gamma"] ** 2
    d["certificate"] = json.loads(json.dumps(certify(_read_design(d, "single")[0])))
    return d


def _simulate(design: Path, out: Path, *extra: str) -> list[str]:
    return ["simulate", "--controller", "fuzzy-hinf", "--design", str(design), "--road", "mild",
            "--duration", "0.05", "--out", str(out), *extra]


def _refused(argv: list[str], out: Path, capsys, needle: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("suspension: error:"), err
    assert needle in lines[0], err
    assert not out.exists()
    return lines[0]


# ------------------------------------------------------------------------- a good file
def test_round_trip_recertifies_and_hashes(good_file):
    data = load_design(good_file, VehicleParams())
    assert data.gains.shape == (16, 4, 18) and data.rules.shape == (16, 4)
    assert data.certificate["certified"]
    assert data.certificate["checks"]["lmis_negative_definite"]["count"] == 192
    assert data.source_sha256 == hashlib.sha256(good_file.read_bytes()).hexdigest()
    assert data.spec == preset_spec("paper")


def test_simulate_with_a_good_file_records_its_hash(good_file, tmp_path, capsys):
    ctrl = make_controller("fuzzy-hinf", Config(), design=design_for("fuzzy-hinf", Config(), design_path=good_file))
    assert ctrl.design_sha256 == hashlib.sha256(good_file.read_bytes()).hexdigest()
    assert main(_simulate(good_file, tmp_path / "o")) == 0
    assert (tmp_path / "o" / "metrics.json").exists()


def test_cached_design_controller_records_the_cache_files_hash(good_file, monkeypatch):
    monkeypatch.setenv("SUSPENSION_CACHE", str(good_file.parent))
    design = design_for("fuzzy-hinf", Config(), preset="paper", cache=DesignCache.from_environment())
    ctrl = make_controller("fuzzy-hinf", Config(), design=design)
    assert ctrl.design_sha256 == hashlib.sha256(good_file.read_bytes()).hexdigest()


def test_only_simulation_fields_may_differ(good_file):
    # bump stops and tyre lift-off are the simulation's, not the linear design model's
    load_design(good_file, VehicleParams(bump_stops=False, tyre_liftoff=False, gravity_mps2=9.8))


# ------------------------------------------------------------------------- the certificate
def test_gains_times_minus_50_are_refused_by_the_recomputed_certificate(raw, tmp_path):
    raw["gains"] = (-50 * np.array(raw["gains"])).tolist()  # the stored certificate still says yes
    with pytest.raises(NotCertifiedError, match="certificate re-run on load fails: .*rules_stable"):
        load_design(_write(tmp_path, raw))


def test_stored_verdict_no_is_refused(raw, tmp_path):
    raw["certificate"]["certified"] = "no"  # truthy: it used to pass
    with pytest.raises(DesignFileError, match=r"certificate.certified = 'no': must be true or false"):
        load_design(_write(tmp_path, raw))


def test_stored_verdict_that_contradicts_the_recomputed_one_is_refused(raw, tmp_path):
    raw["certificate"]["certified"] = False
    with pytest.raises(DesignFileError, match="contradicts itself"):
        load_design(_write(tmp_path, raw))


def test_a_cached_design_is_recertified_and_a_bad_one_never_used(good_file, tmp_path, monkeypatch):
    bad = json.loads(good_file.read_text())
    bad["gains"] = (-50 * np.array(bad["gains"])).tolist()
    (tmp_path / good_file.name).write_text(json.dumps(bad))
    monkeypatch.setenv("SUSPENSION_CACHE", str(tmp_path))

    class Resolved(Exception):
        pass

    def fake_synthesize(*args, **kwargs):
        raise Resolved

    monkeypatch.setattr("suspension.design.solve.synthesize", fake_synthesize)
    with pytest.raises(Resolved):  # the tampered entry is refused, so it is solved again
        DesignCache.from_environment(shipped=False).get_or_solve(VehicleParams(), preset_spec("paper"))


def test_the_certificate_is_recomputed_once_per_file_content_in_a_process(raw, tmp_path, monkeypatch):
    from suspension.design import files

    calls = []
    real = files.certify

    def counted(design, *args, **kwargs):
        calls.append(design)
        return real(design, *args, **kwargs)

    monkeypatch.setattr(files, "certify", counted)
    monkeypatch.setattr(files, "_CERTIFIED", files._CertificateMemo())  # nothing from other tests
    first = load_design(_write(tmp_path, raw, "a.json"))
    first.certificate["checks"].clear()  # the caller's copy: the memo keeps its own
    again = load_design(_write(tmp_path, raw, "b.json"))  # the same bytes under another name
    assert len(calls) == 1 and again.certified and "rules_stable" in again.certificate["checks"]
    assert again.source_path.endswith("b.json")
    raw["gains"] = (-50 * np.array(raw["gains"])).tolist()  # other bytes: certified again, and refused
    with pytest.raises(NotCertifiedError, match="rules_stable"):
        load_design(_write(tmp_path, raw, "a.json"))
    assert len(calls) == 2


def test_save_design_writes_strict_json(good_file, tmp_path):
    design = replace(load_design(good_file),
                     certificate={"certified": False, "failed": ["hinf_within_bound"],
                                  "checks": {"hinf_within_bound": {"figure": float("inf"), "passed": False}}})
    p = tmp_path / "d.json"
    save_design(design, p)

    def refuse(name):
        raise AssertionError(f"{name} in a design file")

    json.loads(p.read_text(), parse_constant=refuse)


# ------------------------------------------------------------------------- the vehicle
def test_design_for_another_vehicle_is_refused_naming_the_field(good_file):
    with pytest.raises(DesignFileError, match=r"made for a vehicle with vehicle.sprung_mass_kg = 1300.0,"
                                              r" this run has 1500.0"):
        load_design(good_file, VehicleParams(sprung_mass_kg=1500))


def test_design_for_another_vehicle_via_config_is_refused(good_file, tmp_path, capsys):
    cfg = tmp_path / "other.toml"
    cfg.write_text("[vehicle]\nsprung_mass_kg = 1500.0\ntyre_front_npm = 200000.0\n")
    _refused(_simulate(good_file, tmp_path / "o", "--config", str(cfg)), tmp_path / "o", capsys,
             "vehicle.sprung_mass_kg = 1300.0, this run has 1500.0 (and 1 more: tyre_front_npm)")


def test_hand_edited_matrix_is_refused(raw, tmp_path):
    A = np.array(raw["A"])
    i, j = np.argwhere(np.abs(A) > 1)[0]
    A[i, j] *= 1.01
    raw["A"] = A.tolist()
    with pytest.raises(DesignFileError, match=rf"A\[{i}, {j}\] = .*must be this vehicle's"):
        load_design(_write(tmp_path, raw))


def test_edited_vehicle_record_is_refused(raw, tmp_path):
    raw["vehicle"]["spring_front_npm"] = 18000.0
    with pytest.raises(DesignFileError, match="vehicle.spring_front_npm = 18000.0, this run has 16000.0"):
        load_design(_write(tmp_path, raw))


# ------------------------------------------------------------------------- every field, one line
def _edit(path, value):
    def apply(d):
        keys = path.split("/")
        for k in keys[:-1]:
            d = d[int(k)] if isinstance(d, list) else d[k]
        last = keys[-1]
        if value is KeyError:
            del d[last]
        elif isinstance(d, list):
            d[int(last)] = value
        else:
            d[last] = value
    return apply


def _asymmetric(d):
    d["lyapunov"][0][1] += 1.0


def _gains_shape(d):
    d["gains"] = d["gains"][:15]


def _duplicate_rule(d):
    d["rules"][1] = d["rules"][0]


def _smaller_gamma(d):  # a smaller claimed bound, consistent with its square
    d["gamma"], d["gamma_squared"] = 10.0, 100.0


BAD_FIELDS = [
    (_edit("certificate", True), "certificate = True: must be an object"),
    (_edit("certificate/certified", "no"), "certificate.certified = 'no': must be true or false"),
    (_edit("preset", "paper"), "preset = 'paper': must be an object"),
    (_edit("states", 14), "states = 14: must be a list of 14 or 18 distinct names"),
    (_edit("preset/membership/width_m", 0.01), "preset.membership.width_m: unknown key"),
    (_edit("preset/membership/low_m", "small"), "preset.membership.low_m = 'small': must be a finite number"),
    (_edit("preset/epsilon", True), "preset.epsilon = True: must be a finite number > 0"),
    (_edit("preset/kappa", KeyError), "preset.kappa: missing"),
    (_edit("preset/eps", 0.9), "preset.eps: unknown key"),
    (_edit("preset/rho", "1e-4"), "preset.rho = '1e-4': must be null or a finite number > 0"),
    (_edit("rules/0", [2, 2, 2, 2]), "rules[0][0] = 2: must be 0 (weight the deflection) or 1"),
    (_edit("rules/0", [1, 1, 1]), "rules[0] = [1, 1, 1]: must be a list of 4 premises"),
    (_duplicate_rule, "rules: 16 rules with repeats; must be one rule, or the 16 premise combinations"),
    (_edit("gains/0/0/0", "x"), "gains[0, 0, 0] = 'x': must be a finite number"),
    (_edit("gains/0/0/0", None), "gains[0, 0, 0] = None: must be a finite number"),
    (_gains_shape, "gains = a 15 x 4 x 18 list: must be a 16 x 4 x 18 array (rules x corners x states)"),
    (_edit("A", 3), "A = 3: must be a 18 x 18 array"),
    (_edit("lyapunov/0", [1.0]), "lyapunov = a ragged list: must be a 18 x 18 array"),
    (_asymmetric, "lyapunov: not symmetric"),
    (_edit("gamma", -1.0), "gamma = -1.0: must be a finite number > 0"),
    (_smaller_gamma, "gamma = 10.0: must be the largest of rule_gammas"),
    (_edit("gamma_squared", 1.0), "gamma_squared = 1.0: must be gamma^2"),
    (_edit("rho", 1.0), "rho = 1.0: must be preset.rho = 0.0001"),
    (_edit("common_lyapunov", "yes"), "common_lyapunov = 'yes': must be preset.common_lyapunov = True"),
    (_edit("vehicle/sprung_mass_kg", -5), "vehicle.sprung_mass_kg = -5: must be > 0 kg"),
    (_edit("vehicle/colour", "red"), "vehicle.colour: unknown key"),
    (_edit("format", "other/2"), f"format = 'other/2': must be {DESIGN_FORMAT!r}"),
    (_edit("comment", "hello"), "'comment': unknown key"),
    (_edit("gains", KeyError), "missing key 'gains'"),
]


@pytest.mark.parametrize("edit,needle", BAD_FIELDS, ids=[n.split(":")[0][:40] for _, n in BAD_FIELDS])
def test_bad_field_is_one_line_via_the_cli(edit, needle, raw, tmp_path, capsys):
    edit(raw)
    f = _write(tmp_path, raw)
    _refused(_simulate(f, tmp_path / "o"), tmp_path / "o", capsys, f"design file {str(f)!r}: {needle}")


@pytest.mark.parametrize("content,needle", [
    (b'{"states": "\xff\xfe"}', "not UTF-8 text (byte 0xff at offset 12)"),
    (b"\x89PNG\r\n", "not UTF-8 text"),
    ('{"gamma": NaN}', "not valid JSON (NaN is not a JSON number)"),
    ("[1, 2]", "must hold a JSON object, not list"),
    ("", "not valid JSON"),
])
def test_unreadable_file_is_one_line_via_the_cli(content, needle, tmp_path, capsys):
    f = _write(tmp_path, content)
    _refused(_simulate(f, tmp_path / "o"), tmp_path / "o", capsys, needle)


def test_an_overflowing_number_is_refused(good_file, tmp_path):
    text = good_file.read_text().replace('"rho": 0.0001', '"rho": 1e999', 1)  # parses as inf
    with pytest.raises(DesignFileError, match="rho = inf: must be a finite number > 0"):
        load_design(_write(tmp_path, text))


def test_non_utf8_and_minus_50_through_the_real_command(raw, tmp_path):
    bad = _write(tmp_path, b"\xff" + json.dumps(raw).encode(), "binary.json")
    raw["gains"] = (-50 * np.array(raw["gains"])).tolist()
    flipped = _write(tmp_path, raw, "flipped.json")
    for f in (bad, flipped):
        out = tmp_path / f"o-{f.stem}"
        r = subprocess.run([sys.executable, "-m", "suspension.cli", *_simulate(f, out)],
                           capture_output=True, text=True)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("suspension: error:"), r.stderr
        assert not out.exists()


# ------------------------------------------------------------------------- options that do not apply
@pytest.mark.parametrize("controller", ["passive", "lqr", "backstepping"])
def test_design_with_a_controller_that_takes_none_is_refused(controller, good_file, tmp_path, capsys):
    argv = _simulate(good_file, tmp_path / "o")
    argv[2] = controller
    _refused(argv, tmp_path / "o", capsys, f"--design = {str(good_file)!r}: --controller {controller} takes"
             " no LMI design")


def test_preset_with_lqr_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    _refused(["simulate", "--controller", "lqr", "--preset", "physical", "--road", "mild", "--out", str(out)],
             out, capsys, "--preset = 'physical': --controller lqr takes no LMI design")


def test_preset_and_design_together_are_refused(good_file, tmp_path, capsys):
    _refused(_simulate(good_file, tmp_path / "o", "--preset", "paper"), tmp_path / "o", capsys,
             "--preset = 'paper' with --design")


def test_rule_count_must_match_the_controller(good_file, raw, tmp_path, capsys):
    argv = _simulate(good_file, tmp_path / "o")
    argv[2] = "hinf"
    _refused(argv, tmp_path / "o", capsys, "holds a 16-rule design; --controller hinf needs 1 rule;"
             " it is a design for --controller fuzzy-hinf")
    single = _write(tmp_path, _single_rule(raw), "single.json")
    assert load_design(single).certificate["certified"]  # a valid 1-rule design ...
    _refused(_simulate(single, tmp_path / "o"), tmp_path / "o", capsys,  # ... but not a fuzzy one
             "holds a 1-rule design; --controller fuzzy-hinf needs 16 rules")
    argv[4] = str(single)
    assert main(argv) == 0  # and it is what hinf takes


def test_inner_loop_tracking_checks_its_design(good_file, tmp_path, capsys):
    out = tmp_path / "o"
    base = ["inner-loop", "tracking", "--road", "mild", "--duration", "0.05", "--out", str(out)]
    _refused(base + ["--controller", "lqr", "--design", str(good_file)], out, capsys, "takes no LMI design")
    cfg = tmp_path / "heavy.toml"
    cfg.write_text("[vehicle]\nsprung_mass_kg = 1500.0\n")
    _refused(base + ["--design", str(good_file), "--config", str(cfg)], out, capsys,
             "made for a vehicle with vehicle.sprung_mass_kg = 1300.0")


def test_reproduce_checks_its_design_against_the_vehicle(good_file, tmp_path, capsys):
    cfg = tmp_path / "heavy.toml"
    cfg.write_text("[vehicle]\nsprung_mass_kg = 1500.0\n")
    out = tmp_path / "r"
    _refused(["reproduce", "--quick", "--design", str(good_file), "--config", str(cfg), "--out", str(out)],
             out, capsys, "made for a vehicle with vehicle.sprung_mass_kg = 1300.0")


def test_check_rules_accepts_table1_and_one_rule():
    from suspension.design import check_rules
    from suspension.model.fuzzy import RULES

    check_rules(RULES.astype(int).tolist()[::-1], "rules")
    check_rules([[0, 1, 0, 1]], "rules")
    with pytest.raises(ParameterError, match="rules: 15 rules"):
        check_rules(RULES.astype(int).tolist()[:15], "rules")


# ------------------------------------------------------------------------- design time apart from run time
def test_a_design_is_a_frozen_record_with_its_certificate_and_vehicle(good_file):
    import dataclasses

    from suspension.design import Design

    d = load_design(good_file, VehicleParams())
    assert isinstance(d, Design) and d.certified and d.vehicle == VehicleParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.gains = None


def test_save_and_load_give_the_same_type_and_the_same_file(good_file, tmp_path):
    d = load_design(good_file)
    p = tmp_path / "again.json"
    save_design(d, p)  # the vehicle travels with the design
    again = load_design(p)
    assert type(again) is type(d) and again.source_path == str(p)
    assert p.read_bytes() == good_file.read_bytes()


def test_the_cache_is_explicit_and_controllers_never_solve(good_file, tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))  # nothing may appear under ~/.cache
    monkeypatch.delenv("SUSPENSION_CACHE", raising=False)
    monkeypatch.setattr("suspension.design.solve.synthesize", lambda *a, **k: pytest.fail("solved"))
    with pytest.raises(ParameterError, match="design = None: controller 'fuzzy-hinf' needs a certified Design"):
        make_controller("fuzzy-hinf", Config())
    with pytest.raises(ParameterError, match="cache = None"):
        design_for("fuzzy-hinf", Config())
    assert list(tmp_path.iterdir()) == []
    cache = DesignCache(good_file.parent)
    assert cache.path_for(VehicleParams(), preset_spec("paper")) == good_file
    assert cache.get_or_solve(VehicleParams(), preset_spec("paper")).source_sha256 is not None


def test_make_controller_refuses_an_uncertified_a_wrong_rule_count_or_another_vehicles_design(good_file):
    d = load_design(good_file)
    with pytest.raises(NotCertifiedError, match="not certified"):
        make_controller("fuzzy-hinf", Config(), design=replace(d, certificate={"certified": False, "failed": ["x"]}))
    with pytest.raises(ParameterError, match="holds a 16-rule design; controller 'hinf' needs 1 rule"):
        make_controller("hinf", Config(), design=d)
    with pytest.raises(DesignFileError, match="vehicle.sprung_mass_kg"):
        make_controller("fuzzy-hinf", Config(vehicle=VehicleParams(sprung_mass_kg=1500)), design=d)
    with pytest.raises(ParameterError, match="controller 'lqr' takes no LMI design"):
        make_controller("lqr", Config(), design=d)
    assert make_controller("fuzzy-hinf", Config(), design=d).design_sha256 == d.source_sha256


def test_an_unknown_key_is_refused_naming_every_key_a_file_may_have(raw, tmp_path, capsys):
    raw["comment"] = "hello"
    f = _write(tmp_path, raw)
    _refused(_simulate(f, tmp_path / "o"), tmp_path / "o", capsys, "and may have synthesis")
