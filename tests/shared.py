"""What the test run's processes share (the xdist workers of one run, or the one process without
xdist): one design cache directory, and the compiled kernels warmed once under a lock."""

from __future__ import annotations

import os
from pathlib import Path


def run_dir(tmp_path_factory) -> Path:
    """The directory of this test run, the same in every xdist worker (a worker's own basetemp is
    ``<run>/popen-gwN``)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def design_cache_dir(tmp_path_factory) -> Path:
    """The design cache every test of the run shares (designs not shipped are solved once, by the
    first worker that needs one; the others wait on its lock and load the file)."""
    return run_dir(tmp_path_factory) / "design-cache"
