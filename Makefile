# Two entry points: `make demo` (the paper's reproduction) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# the tests on every core (pytest-xdist); a group (tests/test_readme.py's commands, one reproduction's
# tests) stays on one worker, in order; tests/conftest.py hands out the longest first
# (tests/cpu_seconds.json), which xdist's own reordering (by tests per group) would undo
XDIST ?= -n auto --dist loadgroup --no-loadscope-reorder

.PHONY: demo test test-slow lint bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

# uv (from PyPI, into the venv) installs the same packages as pip in a fraction of the time (parallel
# downloads, a shared cache: ~25 s instead of ~2.5 min on the 2-core machine); pip if uv cannot be had
$(STAMP): pyproject.toml | $(BIN)/python
	( $(BIN)/python -m pip install --quiet uv && $(BIN)/uv pip install --quiet --compile-bytecode --python $(BIN)/python -e '.[test]' ) \
	  || $(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/suspension reproduce --out results/paper
	@echo "Results are in results/paper (report.html, report.md, fig3-7.png, metrics.csv)"

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples scripts
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q $(XDIST)

test-slow: $(STAMP)  # the long checks, every README command among them (CI runs them after make test)
	$(BIN)/python -m pytest -q -m slow $(XDIST)

bench: $(STAMP)
	$(BIN)/python benchmarks/synthesis.py

clean:
	rm -rf $(VENV) results .pytest_cache
