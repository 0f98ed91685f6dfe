"""Output paths checked before work, files with the user's permissions, strict JSON, provenance."""

import json
import os
import stat
from importlib.metadata import version

import pytest

from suspension.exceptions import ParameterError, SimulationError
from suspension.model.params import Config
from suspension.outputs import (
    atomic_dir,
    atomic_write_text,
    check_out_dir,
    check_out_file,
    provenance,
    to_json,
    write_json,
)

ROOT = os.geteuid() == 0


@pytest.fixture
def umask027():
    """A umask other than the usual 022, so a mode that merely happens to be 0644 cannot pass."""
    old = os.umask(0o027)
    yield
    os.umask(old)


def mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


def test_atomic_write_text_gets_the_umask_mode(tmp_path, umask027):
    p = tmp_path / "a" / "f.json"
    atomic_write_text(p, "{}\n")
    assert mode(p) == 0o640 and mode(p.parent) == 0o750  # not mkstemp's 0600
    write_json(tmp_path / "g.json", {"x": 1})
    assert mode(tmp_path / "g.json") == 0o640


def test_atomic_dir_gets_the_umask_modes(tmp_path, umask027):
    import tempfile

    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        (tmp / "plain.txt").write_text("x")
        fd, name = tempfile.mkstemp(dir=tmp)  # as a library writing through a temp file would
        os.close(fd)
        os.replace(name, tmp / "tempfile.bin")
    assert mode(out) == 0o750
    assert {p.name: mode(p) for p in out.iterdir() if p.name[0] != "."} == {"plain.txt": 0o640, "tempfile.bin": 0o640}
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary folder left


def _unwritable(tmp_path):
    if ROOT:  # chmod does not stop root; /proc refuses new entries even to root
        return "/proc/suspension-test/out"
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return str(d / "out")


@pytest.mark.parametrize("case,needle", [
    ("empty", "an empty path"),
    ("file", "exists and is not a folder"),
    ("under-file", "is not a folder; the output cannot go under it"),
    ("dev-null", "'/dev/null' is not a folder"),
    ("long-name", "too long|longer than 255 bytes"),
    ("unwritable", "writ"),
])
def test_check_out_dir_refuses_before_creating_anything(tmp_path, case, needle):
    f = tmp_path / "file.txt"
    f.write_text("x")
    path = {"empty": "", "file": str(f), "under-file": str(f / "sub" / "out"), "dev-null": "/dev/null/x",
            "long-name": str(tmp_path / ("x" * 300) / "out"), "unwritable": _unwritable(tmp_path)}[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(ParameterError, match=needle) as e:
        check_out_dir(path)
    assert str(e.value).startswith(f"--out = {path!r}") and "\n" not in str(e.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    with pytest.raises(ParameterError):  # the writer itself refuses as well
        with atomic_dir(path):
            pass


def test_check_out_dir_accepts_new_and_existing_folders(tmp_path):
    assert check_out_dir(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert check_out_dir(tmp_path) == tmp_path
    assert list(tmp_path.iterdir()) == []  # nothing created by checking


@pytest.mark.parametrize("case,needle", [
    ("empty", "an empty path"),
    ("folder", "is a folder"),
    ("slash", "is a folder"),
    ("under-file", "is not a folder"),
    ("dev-null", "'/dev/null' is not a folder"),
])
def test_check_out_file_refuses(tmp_path, case, needle):
    f = tmp_path / "file.txt"
    f.write_text("x")
    path = {"empty": "", "folder": str(tmp_path), "slash": str(tmp_path / "new") + "/",
            "under-file": str(f / "design.json"), "dev-null": "/dev/null/design.json"}[case]
    with pytest.raises(ParameterError, match=needle):
        check_out_file(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_json_is_strict():
    with pytest.raises(SimulationError, match=r"metrics.rms_x = nan is not a number"):
        to_json({"metrics": {"ok": 1.0, "rms_x": float("nan")}}, what="metrics.json")
    import numpy as np

    assert json.loads(to_json({"a": np.float64(1.5), "b": np.arange(2), "c": np.int64(3)})) == \
        {"a": 1.5, "b": [0, 1], "c": 3}


def test_provenance_block(tmp_path):
    from suspension.model.road import preset

    design = tmp_path / "d.json"
    design.write_bytes(b"{}")
    p = provenance(Config(), argv=["simulate", "--out", "a b"], controller="lqr", inner="arc",
                   road=preset("mild"), dt_s=1e-3, duration_s=2.0, engine="numpy", design_path=design)
    assert p["suspension_version"] == version("suspension")
    assert p["command"] == "suspension simulate --out 'a b'" and p["config"] == Config().to_dict()
    assert p["road"] == preset("mild").describe() and (p["dt_s"], p["duration_s"], p["engine"]) == (1e-3, 2.0, "numpy")
    import hashlib

    assert p["design_sha256"] == hashlib.sha256(b"{}").hexdigest()

    class Ctrl:
        design_sha256 = "abc"

    assert provenance(controller_obj=Ctrl(), design_path=design)["design_sha256"] == "abc"
    json.loads(to_json(p))


def test_results_csv_goes_through_the_table_writer(tmp_path):
    """A recording's CSV: corner signals as four columns, every value a float read back exactly
    (an integer-typed signal too), written by outputs.write_table; the text is checked against
    one written out by hand."""
    import csv

    import numpy as np

    from suspension.outputs import table_text
    from suspension.simulation.results import Results

    t = np.array([0.0, 0.001])
    force = np.array([[[1.5, -2.0, 0.1 + 0.2, 4.0]], [[0.0, 1e-9, 3.0, -0.5]]])  # (T, N, 4)
    res = Results(t, {"force": force, "contacts": np.array([[4], [3]])}, {"force": "N", "contacts": "1"}, ["a"])
    expected = ("time_s,force_FR,force_FL,force_RR,force_RL,contacts\n"
                "0.0,1.5,-2.0,0.30000000000000004,4.0,4.0\n"
                "0.001,0.0,1e-09,3.0,-0.5,3.0\n")
    assert res.csv_text() == expected
    path = res.to_csv(tmp_path / "sub" / "ts.csv")
    assert path.read_text() == expected
    assert table_text({k: np.asarray(v, float) for k, v in res.columns().items()}) == expected
    back = list(csv.reader(expected.splitlines()))[1:]
    assert [[float(x) for x in r] for r in back] == [[0.0, 1.5, -2.0, 0.1 + 0.2, 4.0, 4.0],
                                                     [0.001, 0.0, 1e-9, 3.0, -0.5, 3.0]]
