import json
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from shared import design_cache_dir, run_dir
from suspension.model.params import VehicleParams


@pytest.fixture
def linear_vehicle() -> VehicleParams:
    return VehicleParams(bump_stops=False, tyre_liftoff=False)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@contextmanager
def _locked(path):
    import fcntl

    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _warm_kernels(where) -> None:
    """Compile (or load from numba's cache) the drivers most tests run, each under a lock of the
    run, so two workers never compile the same one at once: the first compiles it, the other loads
    it from the cache. The one-scenario fused driver goes first (the others share most of its
    kernels, which a later compile loads from the cache instead of compiling them again); then the
    workers take the others in opposite orders, so they compile different drivers side by side."""
    from suspension import Config, preset
    from suspension.controllers.backstepping import BacksteppingController
    from suspension.controllers.base import PassiveController
    from suspension.registry import make_inner
    from suspension.simulation.engine import simulate
    from suspension.simulation.fastpath import simulate_fast
    from suspension.simulation.metrics import metrics

    cfg = Config()
    arc = make_inner("arc", cfg)
    road = preset("mild")
    passive = PassiveController()
    first = ("fused-serial", lambda: simulate_fast(cfg.vehicle, road, passive, arc, duration_s=0.01, record=False))
    steps = [
        ("fused-parallel", lambda: simulate_fast([cfg.vehicle] * 2, road, passive, arc, duration_s=0.01, record=False)),
        ("stepped", lambda: simulate(cfg.vehicle, road, BacksteppingController(cfg.vehicle), arc, duration_s=0.01)),
        ("metrics", lambda: metrics(simulate(cfg.vehicle, road, passive, arc, duration_s=0.01))),
    ]
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    if int(worker.removeprefix("gw") or 0) % 2:
        steps.reverse()
    for name, run in [first, *steps]:
        with _locked(where / f"numba-{name}.lock"):
            run()


@pytest.fixture(scope="session", autouse=True)
def _shared_caches(tmp_path_factory):
    """One design cache for the whole run (never the user's ~/.cache/suspension), and under xdist
    the compiled kernels warmed once for all workers."""
    cache = design_cache_dir(tmp_path_factory)
    cache.mkdir(parents=True, exist_ok=True)
    old = os.environ.get("SUSPENSION_CACHE")
    os.environ["SUSPENSION_CACHE"] = str(cache)
    if os.environ.get("PYTEST_XDIST_WORKER"):
        _warm_kernels(run_dir(tmp_path_factory))
    yield
    if old is None:
        os.environ.pop("SUSPENSION_CACHE", None)
    else:
        os.environ["SUSPENSION_CACHE"] = old


# ---------------------------------------------------------------- the longest work first (xdist)
# tests/cpu_seconds.json: the CPU seconds (user+sys, the test's own subprocesses included) each long test
# takes (`pytest --record-cpu-seconds` merges a run's figures into it). The tests are handed to the
# workers longest first, so no worker starts a long test while the other is about to run out of work:
# the modules by their tests' sum, and in a module its units (an xdist group, else one test) by theirs.
# A module's tests stay together (its module fixtures are made once per worker) and a group's in its
# order; a test not in the file counts as short and keeps its place. The figures only order the tests:
# a stale or missing entry costs time, never a result.
CPU_SECONDS = Path(__file__).with_name("cpu_seconds.json")


def pytest_addoption(parser):
    parser.addoption("--record-cpu-seconds", action="store_true",
                     help="merge each test's CPU seconds (>= 2 s) into tests/cpu_seconds.json")


def _group(item) -> str:
    """The unit xdist's loadgroup hands to one worker: the test's xdist_group names (as xdist joins
    them), else the test alone."""
    names = sorted({str(m.args[0] if m.args else m.kwargs.get("name", "default"))
                    for m in item.iter_markers("xdist_group")})
    return "group:" + "_".join(names) if names else item.nodeid


def pytest_collection_modifyitems(config, items):
    try:
        known = json.loads(CPU_SECONDS.read_text())
    except (OSError, ValueError):
        return
    cost: dict[str, float] = {}
    first: dict[str, int] = {}
    for i, item in enumerate(items):
        spent = known.get(item.nodeid, 0.0)
        for key in (item.module.__name__, _group(item)):
            cost[key] = cost.get(key, 0.0) + spent
            first.setdefault(key, i)
    items.sort(key=lambda it: (-cost[it.module.__name__], first[it.module.__name__],
                               -cost[_group(it)], first[_group(it)]))


def _cpu_s() -> float:
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not item.config.getoption("--record-cpu-seconds"):
        yield
        return
    start = _cpu_s()
    yield
    spent = _cpu_s() - start
    where = run_dir(item.config._tmp_path_factory) / "cpu-seconds"
    where.mkdir(exist_ok=True)
    with open(where / f"{os.environ.get('PYTEST_XDIST_WORKER', 'main')}.tsv", "a") as fh:
        fh.write(f"{item.nodeid}\t{spent:.1f}\n")


def pytest_sessionfinish(session):
    if os.environ.get("PYTEST_XDIST_WORKER") or not session.config.getoption("--record-cpu-seconds"):
        return
    where = run_dir(session.config._tmp_path_factory) / "cpu-seconds"
    try:
        known = json.loads(CPU_SECONDS.read_text())
    except (OSError, ValueError):
        known = {}
    for tsv in sorted(where.glob("*.tsv")):
        for line in tsv.read_text().splitlines():
            nodeid, spent = line.rsplit("\t", 1)
            known[nodeid] = float(spent)
            if known[nodeid] < 2.0:  # short: kept out of the file (it keeps its place)
                del known[nodeid]
    CPU_SECONDS.write_text(json.dumps(dict(sorted(known.items())), indent=1) + "\n")
