"""Issue 20, items 2-7: faults and edges of a user's machine and requests.

2. a run owns its output folder (a lock) and a folder's files all come from one run;
3. a sweep's chunk carries everything that decides its numbers and is checked against it;
4. every field of a design file is re-derived or covered by its certificate;
5. a sweep's memory does not grow with the length of its runs;
6. writing fails in one line, whole or not at all (a full disk, another file system, a folder in
   the way, SIGTERM, a killed sweep);
7. special and runaway inputs are refused before any work.

Fast: passive and LQR controllers, runs of a fraction of a second; the one LMI design (the
paper preset) is solved once per session in the cache the other modules share.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from suspension.cli import main
from suspension.exceptions import DesignFileError, ParameterError, ParameterTypeError

PY = sys.executable
TINY = """
[study]
name = "tiny"
duration_s = {duration}
chunk_size = 2
[parameters]
"road.height_m" = [0.02, 0.03, 0.04, 0.05]
"""


def _cli(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "suspension.cli", *args], capture_output=True, text=True, timeout=timeout, **kw)


def _one_error_line(err: str) -> str:
    lines = [x for x in err.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("suspension: error:"), err
    return lines[0]


def _visible(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if not p.name.startswith(".")}


def _temporaries(root: Path) -> list[str]:
    return [str(p) for p in root.rglob("*") if p.name.startswith((".suspension-tmp", ".suspension-old"))]


# =============================================================================== 2. one run, one folder
HOLDER = """
import sys
from suspension.outputs import claim_output
with claim_output(sys.argv[1], command="suspension simulate --out held (the holder)"), \\
        claim_output(sys.argv[2], kind="file", command="suspension design --out held.json (the holder)"):
    print("held", flush=True)
    sys.stdin.read()
"""


@pytest.fixture(scope="module")
def holder(tmp_path_factory):
    """Another process holding a folder and a design file, as a run in progress does."""
    root = tmp_path_factory.mktemp("held")
    folder, file = root / "held", root / "held.json"
    proc = subprocess.Popen([PY, "-c", HOLDER, str(folder), str(file)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "held"
    yield folder, file, proc.pid
    proc.stdin.close()
    proc.wait(timeout=30)


def _commands(tmp: Path, out: Path) -> dict[str, list[str]]:
    study = tmp / "s.toml"
    study.write_text(TINY.format(duration=0.3))
    o = str(out)
    return {
        "simulate": ["simulate", "--road", "mild", "--duration", "0.1", "--out", o],
        "compare": ["compare", "--controllers", "passive,lqr", "--road", "mild", "--duration", "0.1", "--out", o],
        "frequency": ["frequency", "--points", "5", "--out", o],
        "inner-loop tracking": ["inner-loop", "tracking", "--controller", "lqr", "--duration", "0.1", "--out", o],
        "inner-loop frequency": ["inner-loop", "frequency", "--out", o],
        "reproduce": ["reproduce", "--quick", "--out", o],
        "sweep": ["sweep", str(study), "--workers", "1", "--out", o],
    }


@pytest.mark.parametrize("command", ["simulate", "compare", "frequency", "inner-loop tracking",
                                     "inner-loop frequency", "reproduce", "sweep"])
def test_a_folder_held_by_another_run_is_refused_at_once_naming_the_holder(command, holder, tmp_path, capsys,
                                                                          monkeypatch):
    folder, _, pid = holder
    before = sorted(p.name for p in folder.iterdir())
    # refused before any work: a command's first step (its config, its road) is never reached
    monkeypatch.setattr("suspension.cli._config", lambda *a, **k: pytest.fail("started"))
    t0 = time.process_time()
    assert main(_commands(tmp_path, folder)[command]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert f"--out = {str(folder)!r}: in use by another run (pid {pid}: suspension simulate --out held" in line
    assert time.process_time() - t0 < 5  # refused before any work
    assert sorted(p.name for p in folder.iterdir()) == before


def test_a_design_file_held_by_another_run_is_refused_before_the_solve(holder, capsys, monkeypatch):
    _, file, pid = holder
    monkeypatch.setattr("suspension.design.solve.synthesize", lambda *a, **k: pytest.fail("solved"))
    assert main(["design", "--out", str(file)]) == 2
    assert f"in use by another run (pid {pid}: suspension design --out held.json" in capsys.readouterr().err


def test_two_simulate_runs_into_one_folder_at_once(tmp_path, capsys):
    out = tmp_path / "run"
    first = subprocess.Popen([PY, "-m", "suspension.cli", "simulate", "--road", "mild", "--duration", "2", "--out",
                              str(out), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / ".suspension.lock").exists():
        assert time.time() < deadline and first.poll() is None, first.stderr.read() if first.poll() else "no lock"
        time.sleep(0.05)
    assert main(["simulate", "--road", "malevolent", "--duration", "0.1", "--out", str(out)]) == 2
    assert f"in use by another run (pid {first.pid}" in _one_error_line(capsys.readouterr().err)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    prov = json.loads((out / "metrics.json").read_text())
    assert prov["duration_s"] == 2.0 and prov["road"]["height_m"] == 0.03  # the first run's, whole
    assert not (out / ".suspension.lock").exists()  # released at the end


def test_a_second_run_replaces_the_first_runs_outputs_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    (tmp_path / "run").mkdir()
    (out / "notes.txt").write_text("mine")  # a file no run wrote: left alone
    assert main(["simulate", "--road", "mild", "--duration", "0.1", "--animate", "--out", str(out), "-q"]) == 0
    assert _visible(out) == {"notes.txt", "timeseries.csv", "metrics.json", "panels.png", "animation.gif"}
    assert main(["simulate", "--road", "mild", "--duration", "0.1", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert _visible(out) == {"notes.txt", "timeseries.csv", "metrics.json", "panels.png"}
    assert "replaced metrics.json, panels.png, timeseries.csv and removed animation.gif of the earlier run" \
           " (suspension simulate --road mild --duration 0.1 --animate" in said
    assert main(["compare", "--controllers", "passive,lqr", "--road", "mild", "--duration", "0.1", "--out",
                 str(out)]) == 0
    said = capsys.readouterr().out
    assert _visible(out) == {"notes.txt", "metrics.csv", "metrics.md", "panels.png", "compare.json"}
    assert "replaced panels.png and removed metrics.json, timeseries.csv of the earlier run" in said
    assert (out / "notes.txt").read_text() == "mine"
    record = json.loads((out / ".suspension-run.json").read_text())
    assert record["files"] == ["compare.json", "metrics.csv", "metrics.md", "panels.png"]
    assert record["command"].startswith("suspension compare")


def test_a_sweep_folder_is_not_replaced_by_another_command(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(TINY.format(duration=0.3))
    out = tmp_path / "sw"
    assert main(["sweep", str(study), "--workers", "1", "--out", str(out), "-q"]) == 0
    before = sorted(p.name for p in out.iterdir())
    assert main(["simulate", "--road", "mild", "--duration", "0.1", "--out", str(out)]) == 2
    assert "holds a sweep (study.json, chunks)" in _one_error_line(capsys.readouterr().err)
    assert sorted(p.name for p in out.iterdir()) == before


# =============================================================================== 3. chunks carry their key
def _sweep(study, out, logs=None):
    from suspension.studies.sweep import run_study

    return run_study(study, out, executor="serial", progress=False, log=(logs.append if logs is not None else None))


@pytest.mark.parametrize("metadata", ["missing", "unreadable"])
def test_stale_chunks_are_recomputed_without_study_json(metadata, tmp_path):
    from suspension.studies.study import load_study

    p = tmp_path / "s.toml"
    p.write_text(TINY.format(duration=0.3))
    out = tmp_path / "run"
    _sweep(load_study(p), out)
    if metadata == "missing":
        (out / "study.json").unlink()
    else:
        (out / "study.json").write_bytes(b"\x00 not json")
    (out / "results.csv").unlink()
    p.write_text(TINY.format(duration=0.6))  # the study edited: every chunk's numbers change
    logs: list[str] = []
    got = _sweep(load_study(p), out, logs).read_text()
    assert not any("already done" in m for m in logs), logs
    redone = [m for m in logs if "redoing chunk" in m]
    assert len(redone) == 2 and all("made with study_hash" in m for m in redone), logs
    assert got == _sweep(load_study(p), tmp_path / "fresh").read_text()  # the 0.6 s table, not 0.3 s numbers


def test_a_chunk_is_checked_against_everything_that_decides_its_numbers(tmp_path, monkeypatch):
    import suspension.studies.sweep as sw
    from suspension.studies.study import parse_study

    study = parse_study({"study": {"duration_s": 0.1, "chunk_size": 2},
                         "parameters": {"controller": "lqr", "road.height_m": [0.02, 0.05]}})
    rows = sw.run_chunk(study, 0)
    text = sw.chunk_text(study, 0, rows, {"lqr": None})
    assert sw.read_chunk(study, 0, text, {"lqr": None}) == rows
    with pytest.raises(sw.ChunkInvalid, match="made with controller lqr's design None; this study's is 'abc'"):
        sw.read_chunk(study, 0, text, {"lqr": "abc"})
    data = json.loads(text)
    for field, value, needle in [("dt_s", 0.0005, "made with dt_s = 0.0005; this study's is 0.001"),
                                 ("duration_s", 1.0, "made with duration_s = 1.0"),
                                 ("chunk", 1, "made with chunk = 1")]:
        bad = copy.deepcopy(data)
        bad["key"][field] = value
        with pytest.raises(sw.ChunkInvalid, match=needle):
            sw.read_chunk(study, 0, json.dumps(bad), {"lqr": None})
    bad = copy.deepcopy(data)
    bad["key"]["scenarios"][1]["road.height_m"] = 0.04
    with pytest.raises(sw.ChunkInvalid, match="scenario 1 of the chunk: road.height_m = 0.04, this study has 0.05"):
        sw.read_chunk(study, 0, json.dumps(bad), {"lqr": None})
    with pytest.raises(sw.ChunkInvalid, match="not a suspension-chunk/3 chunk"):
        sw.read_chunk(study, 0, json.dumps(rows), {"lqr": None})  # the old format: a bare list of rows
    monkeypatch.setattr(sw, "version", lambda: "99.0")
    with pytest.raises(sw.ChunkInvalid, match="made with suspension_version = '.*'; this study's is '99.0'"):
        sw.read_chunk(study, 0, text, {"lqr": None})


# =============================================================================== 4. design-file fields
@pytest.fixture(scope="module")
def good_file(tmp_path_factory) -> Path:
    import shutil

    from suspension.design import DesignCache, preset_spec, spec_hash
    from suspension.model.params import VehicleParams

    cache = tmp_path_factory.getbasetemp() / "design-cache"
    d = DesignCache(cache).get_or_solve(VehicleParams(), preset_spec("paper"))  # the shipped file, or solved
    path = tmp_path_factory.mktemp("good") / f"design-paper-{spec_hash(VehicleParams(), preset_spec('paper'))}.json"
    shutil.copyfile(d.source_path, path)  # a copy: the tests edit copies of it, never the shipped file
    return path


def _set(path: str, value):
    def edit(d):
        keys = path.split("/")
        for k in keys[:-1]:
            d = d[int(k)] if isinstance(d, list) else d[k]
        if value is KeyError:
            del d[keys[-1]]
        elif isinstance(d, list):
            d[int(keys[-1])] = value
        else:
            d[keys[-1]] = value
    return edit


def _both(*edits):
    def edit(d):
        for e in edits:
            e(d)
    return edit


TAMPERED = [
    (_both(_set("preset/membership/low_m", 0.001), _set("preset/membership/high_m", 0.002)),
     r"preset.membership.high_m = 0.002: the certificate was made for 0.06 \(certificate.covers.preset"),
    (_set("preset/membership/shape", "linear"), r"preset.membership.shape = 'linear': the certificate was made for"),
    (_set("preset/name", "clearance"), "preset.name = 'clearance': the certificate was made for 'paper'"),
    (_set("preset/fallback", True), "preset.fallback = True: the certificate was made for False"),
    (_set("preset/road_energy", 1.0), "preset.road_energy = 1.0: the certificate was made for None"),
    (_set("status", "infeasible"), "status = 'infeasible': the certificate was made for 'optimal'"),
    (_set("solver", "SCS"), "solver = 'SCS': must be preset.solver = 'CLARABEL'"),
    (_both(_set("solver", "SCS"), _set("preset/solver", "SCS")), "preset.solver = 'SCS': the certificate was made"),
    (_set("solve_time_s", 0.001), "solve_time_s = 0.001: the certificate was made for"),
    (_set("iterations", [{"rho": 1.0}]), r"iterations = \[{'rho': 1.0}\]: the certificate was made for \[\]"),
    (_set("gamma_joint", 1.0), "gamma_joint = 1.0: the certificate was made for"),
    (_set("scaling/3", 1.0), r"scaling\[3\] = 1.0: must be the realization's own scaling"),
    (_set("certificate/checks/hinf_within_bound/figure", 0.5),
     "certificate.checks.hinf_within_bound.figure = 0.5: the certificate re-run on load gives"),
    (_set("certificate/checks/rules_stable/passed", "yes"), "certificate.checks.rules_stable.passed = 'yes'"),
    (_set("certificate/cascade/inner_bandwidth_hz", 1000.0), "certificate.cascade.inner_bandwidth_hz = 1000.0"),
    (_set("certificate/blend/proves", "everything"), "certificate.blend.proves = 'everything'"),
    (_set("certificate/failed", ["x"]), r"certificate.failed\[0\] = 'x'|certificate.failed = \['x'\]"),
    (_set("certificate/covers", KeyError), "certificate.covers: missing: the file was written by an earlier version"),
]


@pytest.mark.parametrize("edit,needle", TAMPERED, ids=[n.split(" =")[0].split(":")[0][:40] for _, n in TAMPERED])
def test_a_design_file_field_changed_after_certification_is_refused_naming_it(edit, needle, good_file, tmp_path):
    from suspension.design import load_design

    data = json.loads(good_file.read_text())
    edit(data)
    p = tmp_path / "d.json"
    p.write_text(json.dumps(data))
    with pytest.raises(DesignFileError, match=needle):
        load_design(p)


def test_the_untouched_file_loads_and_metrics_record_the_design_flown(good_file, tmp_path):
    from suspension.design import load_design

    load_design(good_file)
    out = tmp_path / "o"
    assert main(["simulate", "--controller", "fuzzy-hinf", "--design", str(good_file), "--road", "mild",
                 "--duration", "0.05", "--out", str(out), "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    spec = json.loads(good_file.read_text())["preset"]
    assert m["design"] == {"preset": "paper", "membership": spec["membership"], "sha256": m["design_sha256"]}


def test_design_out_replaces_only_a_file_that_parses_as_a_design(good_file, tmp_path, capsys, monkeypatch):
    from suspension.design.files import is_design_file

    monkeypatch.setattr("suspension.design.solve.synthesize", lambda *a, **k: pytest.fail("solved"))
    notes = tmp_path / "notes.json"
    notes.write_text('{"my notes": "the default is \\"format\\": \\"suspension-design/1\\"", "format": 3}')
    text = notes.read_text()
    assert main(["design", "--out", str(notes)]) == 2
    assert "exists and is not a suspension-design file; it is not replaced" in capsys.readouterr().err
    assert notes.read_text() == text
    lookalike = tmp_path / "look.json"
    lookalike.write_text(json.dumps({"format": "suspension-design/1", "gains": []}))
    assert not is_design_file(lookalike) and is_design_file(good_file)


def test_a_solve_the_cache_cannot_store_is_kept(good_file, tmp_path, monkeypatch, caplog):
    import hashlib

    from suspension.design import DesignCache, load_design, preset_spec
    from suspension.design.files import design_text
    from suspension.model.params import VehicleParams

    solved = load_design(good_file)
    monkeypatch.setattr("suspension.design.solve.synthesize", lambda *a, **k: solved)

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("suspension.design.cache.save_design", full)
    # shipped=False: the paper design ships with the package, and this is about a solve
    got = DesignCache(tmp_path / "cache", shipped=False).get_or_solve(VehicleParams(), preset_spec("paper"))
    assert got.certified and got.source_sha256 == hashlib.sha256(design_text(solved).encode()).hexdigest()
    assert "cannot be stored (No space left on device)" in caplog.text


def test_any_other_os_error_is_one_line(monkeypatch, capsys):
    import suspension.cli as cli

    def broken(args):
        raise OSError(5, "Input/output error", "/some/disk/file")

    monkeypatch.setattr(cli, "cmd_modes", broken)
    assert main(["modes"]) == 1
    assert _one_error_line(capsys.readouterr().err) == "suspension: error: /some/disk/file: Input/output error"


# =============================================================================== 5. memory flat in the length
def test_a_sweeps_memory_does_not_grow_with_the_run(monkeypatch):
    import tracemalloc

    import suspension.studies.sweep as sw
    from suspension.studies.study import parse_study

    def peak(duration_s: float) -> int:
        s = parse_study({"study": {"duration_s": duration_s, "dt_s": 0.001}, "parameters": {"road.height_m": 0.02}})
        tracemalloc.start()
        try:
            rows = sw.run_chunk(s, 0)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
            assert rows[0]["status"] == "ok"

    monkeypatch.setattr(sw, "ROAD_TABLE_BYTES", 1 << 20)  # a 1 MB budget for the road tables
    peak(1.0)  # warm: compiled kernels, caches
    short, long = peak(10.0), peak(100.0)  # 1e4 and 1e5 steps
    # before: a road table of ~216 bytes a step (22 MB here) and the run's sample times (8 bytes a step)
    assert long - short < 300_000 and long < 4 << 20, (short, long)


def test_road_tables_within_and_beyond_the_budget_give_the_same_rows(monkeypatch):
    import suspension.studies.sweep as sw
    from suspension.studies.study import parse_study

    s = parse_study({"study": {"duration_s": 0.5, "chunk_size": 4},
                     "parameters": {"road.kind": "iso8608", "road.road_class": "C", "road.seed": [1, 2],
                                    "vehicle.a_m": [1.2, 1.3]}})
    tabulated = sw.run_chunk(s, 0)
    monkeypatch.setattr(sw, "ROAD_TABLE_BYTES", 0)  # every road evaluated block by block
    assert sw.run_chunk(s, 0) == tabulated


# =============================================================================== 6. writing fails well
def _tmpfs(mnt: Path, size: str):
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.decode().strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.fixture
def tiny_fs(tmp_path):
    """A 200 kB tmpfs (root only), else skipped: a disk that is full; unmounted afterwards."""
    yield from _tmpfs(tmp_path / "small", "200k")


@pytest.fixture
def other_fs(tmp_path):
    """A 20 MB tmpfs (root only), else skipped: another file system."""
    yield from _tmpfs(tmp_path / "other", "20m")


def test_a_full_disk_is_one_line_and_nothing_is_written(tiny_fs, capsys, monkeypatch):
    out = tiny_fs / "run"
    assert main(["simulate", "--road", "mild", "--duration", "1", "--out", str(out), "-q"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert f"cannot write '{out}/" in line and "No space left on device; nothing was written" in line
    assert not out.exists() and not _temporaries(tiny_fs)
    # design: the room for the file is taken before the solve, so a full disk is refused before it
    monkeypatch.setattr("suspension.design.solve.synthesize", lambda *a, **k: pytest.fail("solved"))
    assert main(["design", "--out", str(tiny_fs / "d.json")]) == 2
    assert "no room for it (512 kB)" in _one_error_line(capsys.readouterr().err)
    assert list(tiny_fs.iterdir()) == []


def test_a_sweep_on_a_full_disk_leaves_nothing_or_its_chunks(tiny_fs, tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(TINY.format(duration=0.3))
    out = tiny_fs / "sw"
    fill = tiny_fs / "fill"
    argv = ["sweep", str(study), "--workers", "1", "--no-progress", "--out", str(out)]
    fill.write_bytes(os.urandom(195_000))  # room for study.json, not for a chunk
    assert main(argv) == 1
    assert "No space left on device; nothing was kept" in _one_error_line(capsys.readouterr().err)
    assert not out.exists()
    fill.write_bytes(os.urandom(150_000))  # room for the chunks, not for the table
    assert main(argv) == 1
    assert "the table was not written; the chunks are kept" in _one_error_line(capsys.readouterr().err)
    assert _visible(out) == {"study.json", "chunks"} and len(list((out / "chunks").iterdir())) == 2
    fill.unlink()
    assert main(argv) == 0
    assert "2 of 2 chunks already done" in capsys.readouterr().err
    assert not _temporaries(tiny_fs)


def _file_size_limit(n: int):
    def limit():  # a write past n bytes fails with EFBIG, as a full disk fails with ENOSPC
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (n, n))
    return limit


def test_a_write_error_is_one_line_naming_the_file_and_nothing_is_committed(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("the earlier run's")
    (out / ".suspension-run.json").write_text(json.dumps({"command": "earlier", "files": ["metrics.json"]}))
    r = _cli("simulate", "--road", "mild", "--duration", "1", "--out", str(out), "-q",
             preexec_fn=_file_size_limit(60_000))
    line = _one_error_line(r.stderr)
    assert r.returncode == 1 and f"cannot write '{out}/timeseries.csv': File too large; nothing was written" in line
    assert _visible(out) == {"metrics.json"} and (out / "metrics.json").read_text() == "the earlier run's"
    assert not _temporaries(tmp_path)


def test_out_on_another_file_system(tmp_path):
    """A mount point, or a symlink to a folder on another file system: temporaries go inside it."""
    shm = Path("/dev/shm")
    if not shm.is_dir() or os.stat(shm).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("no second file system (/dev/shm) here")
    target = Path(shm / f"suspension-test-{os.getpid()}")
    target.mkdir()
    try:
        link = tmp_path / "link"
        link.symlink_to(target)
        assert main(["simulate", "--road", "mild", "--duration", "0.1", "--out", str(link), "-q"]) == 0
        assert _visible(target) == {"timeseries.csv", "metrics.json", "panels.png"}
        assert not _temporaries(tmp_path) and not _temporaries(target)
    finally:
        shutil.rmtree(target, ignore_errors=True)


def test_out_on_a_mount_point(other_fs):
    out = other_fs  # the folder is the mount point itself: its parent is another file system
    assert main(["frequency", "--points", "3", "--out", str(out), "-q"]) == 0
    assert _visible(out) == {"frequency.csv", "frequency.json", "frequency.png"}


def test_a_folder_in_place_of_an_output_file(tmp_path, capsys):
    from suspension.exceptions import OutputError
    from suspension.outputs import claim_output

    out = tmp_path / "run"
    (out / "panels.png").mkdir(parents=True)
    assert main(["simulate", "--road", "mild", "--duration", "0.1", "--out", str(out)]) == 2  # before any work
    line = _one_error_line(capsys.readouterr().err)
    assert f"'{out}/panels.png': a folder is in its place, where this run writes a file" in line
    assert _visible(out) == {"panels.png"}
    (out / "a.txt").write_text("old")
    # a library writing a set whose member is blocked: nothing of the set moves in
    with pytest.raises(OutputError, match=r"cannot write '.*/panels.png'; a folder is in its place; nothing was"
                                          " written"):
        with claim_output(out) as claim, claim.writing() as tmp:
            (tmp / "a.txt").write_text("new")
            (tmp / "panels.png").write_text("png")
    assert (out / "a.txt").read_text() == "old" and (out / "panels.png").is_dir() and not _temporaries(out)


def test_a_commit_that_fails_half_way_restores_the_folder(tmp_path, monkeypatch):
    from suspension.exceptions import OutputError
    from suspension.outputs import claim_output

    out = tmp_path / "run"
    with claim_output(out) as claim, claim.writing() as tmp:
        for name in ("a.txt", "b.txt", "c.txt"):
            (tmp / name).write_text(f"first {name}")
    real = os.rename
    calls = []

    def failing(src, dst, *a, **k):  # the new b.txt cannot be moved in (once)
        if str(dst).endswith("run/b.txt") and ".suspension-tmp" in str(src) and not calls:
            calls.append(dst)
            raise OSError(28, "No space left on device", str(src))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "rename", failing)
    with pytest.raises(OutputError, match=r"cannot write '.*run/b.txt': No space left on device; nothing was written"):
        with claim_output(out) as claim, claim.writing() as tmp:
            for name in ("a.txt", "b.txt"):
                (tmp / name).write_text(f"second {name}")
    monkeypatch.setattr(os, "rename", real)
    assert {p.name: p.read_text() for p in out.iterdir() if p.name[0] != "."} == {
        "a.txt": "first a.txt", "b.txt": "first b.txt", "c.txt": "first c.txt"}
    assert not _temporaries(out)


def test_a_signal_swallowed_by_a_callback_prints_no_traceback():
    """A SIGTERM landing inside a callback Python cannot raise from (an import's module-lock
    weakref) is 'unraisable': the run stops through the recorded signal, so that exception is not
    printed; any other unraisable exception still is, and the hook is restored after the run."""
    from types import SimpleNamespace

    from suspension import cli

    seen: list = []
    before, sys.unraisablehook = sys.unraisablehook, seen.append  # stands for Python's printer
    got: list[int] = []
    old = cli._catch_termination(got, {})
    try:
        sys.unraisablehook(SimpleNamespace(exc_type=cli._Terminated, exc_value=cli._Terminated(),
                                           exc_traceback=None, err_msg=None, object=None))
        assert seen == []
        other = SimpleNamespace(exc_type=ValueError, exc_value=ValueError("other"), exc_traceback=None,
                                err_msg=None, object=None)
        sys.unraisablehook(other)
        assert seen == [other]
    finally:
        for signum, handler in old.items():
            if signum == "unraisablehook":
                sys.unraisablehook = handler
            else:
                signal.signal(signum, handler)
        assert sys.unraisablehook == seen.append
        sys.unraisablehook = before


def test_sigterm_is_handled_like_sigint(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([PY, "-m", "suspension.cli", "simulate", "--road", "mild", "--duration", "30", "--out",
                             str(out), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / ".suspension.lock").exists():
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 143, err
    assert err.strip() == "suspension: terminated (SIGTERM); nothing was written"
    assert not out.exists() and not _temporaries(tmp_path)


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("how", ["SIGKILL", pytest.param("SIGTERM", marks=pytest.mark.slow)])
def test_a_killed_sweep_takes_its_workers_with_it(how, tmp_path):
    study = tmp_path / "slow.toml"
    study.write_text("[study]\nduration_s = 5000.0\nchunk_size = 1\n[parameters]\n\"road.height_m\" = [0.02, 0.03]\n")
    out = tmp_path / "sw"
    proc = subprocess.Popen([PY, "-m", "suspension.cli", "sweep", str(study), "--workers", "2", "--no-progress",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while len(kids := [k for k in _children(proc.pid) if _alive(k)]) < 2 or not (out / "study.json").exists():
        assert time.time() < deadline and proc.poll() is None, proc.stderr.read() if proc.poll() else kids
        time.sleep(0.1)  # the pool's workers (and a tracker) started, the chunks under way
    time.sleep(2.0)
    proc.send_signal(getattr(signal, how))
    err = proc.communicate(timeout=60)[1]
    deadline = time.time() + 15
    while any(_alive(k) for k in kids):
        assert time.time() < deadline, f"workers left running: {[k for k in kids if _alive(k)]}"
        time.sleep(0.2)
    if how == "SIGTERM":
        assert proc.returncode == 143 and "terminated (SIGTERM): 0 of 2 chunks are written" in err, err
        assert not _temporaries(out)


# =============================================================================== 7. special and runaway inputs
SPECIAL = """
import os, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # without the checks /dev/zero would read until here
from suspension.cli import main
tmp = sys.argv[1]
fifo = os.path.join(tmp, "fifo")
os.mkfifo(fifo)
for path in ("/dev/zero", fifo):
    for argv in (["simulate", "--road", "mild", "--config", path, "--out", tmp + "/o"],
                 ["simulate", "--road", path, "--out", tmp + "/o"],
                 ["simulate", "--controller", "fuzzy-hinf", "--design", path, "--road", "mild", "--out", tmp + "/o"],
                 ["sweep", path, "--out", tmp + "/o"]):
        print("rc", main(argv), flush=True)
"""


def test_special_files_are_refused_at_once(tmp_path):
    r = subprocess.run([PY, "-c", SPECIAL, str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["rc", "2"] * 8, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 8, r.stderr
    kinds = ["config", "road", "design", "study"]
    for line, (what, kind) in zip(lines, [(w, k) for k in ("a character device", "a FIFO (named pipe)")
                                          for w in kinds], strict=True):
        assert line.startswith("suspension: error:") and f"{what} file '" in line and f"is {kind}, not a regular" \
            in line, line
    assert not (tmp_path / "o").exists()


def test_an_input_beyond_its_size_is_refused(tmp_path, capsys):
    big = tmp_path / "big.toml"
    big.write_text("# padding\n" * 500_000)  # 5 MB of comments: valid TOML
    assert main(["simulate", "--road", "mild", "--config", str(big), "--out", str(tmp_path / "o")]) == 2
    assert "config file" in (line := _one_error_line(capsys.readouterr().err)) and "is 4.77 MB; a config file may be" \
        " at most 4 MB" in line
    road = tmp_path / "road.csv"
    with road.open("w") as fh:
        fh.write("x_m,left_m,right_m\n")
        fh.write("0.0,0.0,0.0\n" * 6_000_000)  # 72 MB
    assert main(["simulate", "--road", str(road), "--out", str(tmp_path / "o")]) == 2
    assert "a road file may be at most 64 MB" in _one_error_line(capsys.readouterr().err)


def test_workers_are_bounded_by_the_machine(tmp_path, capsys):
    from suspension.studies.study import load_study
    from suspension.studies.sweep import max_workers, run_study

    study = tmp_path / "s.toml"
    study.write_text(TINY.format(duration=0.3))
    top = max_workers()
    assert main(["sweep", str(study), "--workers", "1000", "--out", str(tmp_path / "o")]) == 2
    assert f"--workers = 1000: at most {top} on this machine" in _one_error_line(capsys.readouterr().err)
    for bad in (0, top + 1, 2.5):
        with pytest.raises(ParameterError, match=f"workers = {bad!r}: at most {top}"):
            run_study(load_study(study), tmp_path / "o", workers=bad)
    for bad in (2.5, True, "2"):  # not a whole number: a type error of the library's own
        with pytest.raises(ParameterTypeError, match="workers = "):
            run_study(load_study(study), tmp_path / "o", workers=bad)
    # one check whatever runs the chunks: a serial sweep is refused 1000 workers too
    with pytest.raises(ParameterError, match=f"workers = 1000: at most {top}"):
        run_study(load_study(study), tmp_path / "o", executor="serial", workers=1000)
    assert not (tmp_path / "o").exists()


def test_runaway_requests_are_refused_before_the_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("suspension.model.road.parse_road", lambda *a, **k: pytest.fail("ran"))  # before the road
    out = tmp_path / "o"
    assert main(["simulate", "--road", "mild", "--duration", "200", "--animate", "--out", str(out)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "--animate with a 200 s run: 5001 frames" in line and "at most 3000 frames, a run of 119.96 s" in line
    monkeypatch.setattr("suspension.analysis.innerloop.frequency_response", lambda *a, **k: pytest.fail("ran"))
    masses = ",".join(str(1000 + 10 * i) for i in range(25))
    assert main(["inner-loop", "frequency", "--masses", masses, "--out", str(out)]) == 2
    assert "--masses: 25 masses; at most 20" in _one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_long_validation_shows_progress(tmp_path, capsys, monkeypatch):
    import suspension.cli as cli
    from suspension.studies.study import parse_study

    calls = []
    s = parse_study({"parameters": {"controller": ["passive", "lqr"],
                                    "road.height_m": [0.01 + 0.0001 * i for i in range(1000)]}}, progress=lambda d, t:
                    calls.append((d, t)))
    assert len(s.scenarios) == 2000 and calls == [(1000, 2000), (2000, 2000)]
    study = tmp_path / "s.toml"
    study.write_text("[parameters]\n\"road.height_m\" = [" + ", ".join(f"{0.01 + 1e-5 * i:.5f}" for i in range(1250))
                     + "]\n")
    monkeypatch.setattr(cli, "LOG_PROGRESS_EVERY_S", 0.0)  # every call a line (stderr is not a terminal here)

    def stop(*a, **k):
        raise ParameterError("stopped after the validation")

    monkeypatch.setattr("suspension.studies.sweep.run_study", stop)
    assert main(["sweep", str(study), "--workers", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "checking the study's scenarios:  80% (" in err and "checking the study's scenarios: 100% (" in err, err
