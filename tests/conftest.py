import os
from contextlib import contextmanager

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
