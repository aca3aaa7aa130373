# shaketest: every target works alone on a fresh machine (each depends on `install`).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test demo bench robustness lint lock clean docs-numbers bench-numbers

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -c constraints.txt --upgrade pip setuptools
	$(BIN)/pip install --quiet -c constraints.txt -e ".[test]"
	touch $(STAMP)

# Refresh constraints.txt: the newest versions pyproject's bounds allow, kept only if the
# whole test suite passes with them.
# setuptools: >= 77 for the licence's SPDX form, < 81 for pkg_resources (pyrotd imports it).
lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet --upgrade pip 'setuptools>=77,<81'
	.venv-lock/bin/pip install --quiet -e ".[test]"
	.venv-lock/bin/python -m pytest -q
	{ echo "# Versions the test suite passed with ($$(.venv-lock/bin/python -V), $$(date +%Y-%m-%d))."; \
	  echo "# make install uses this file; refresh it with 'make lock'."; \
	  echo "pip==$$(.venv-lock/bin/pip --version | cut -d' ' -f2)"; \
	  echo "setuptools==$$(.venv-lock/bin/python -c 'import setuptools; print(setuptools.__version__)')"; \
	  .venv-lock/bin/pip freeze --exclude-editable; } > constraints.txt
	rm -rf .venv-lock

test: install
	$(BIN)/python -m pytest

demo: install
	$(BIN)/shaketest iterate --record elcentro --pga 0.26 --controller backstepping \
	    --plant paper --iterations 5 --output demo-out/elcentro.h5 --overwrite
	$(BIN)/shaketest report demo-out/elcentro.h5 --output demo-out/report

bench: install
	$(BIN)/shaketest bench

# 252 simulated earthquake tests (examples/robustness/); resumable: re-run to finish.
# A run that fails (an unstable loop) is a finding of the table, so it does not stop make.
robustness: install
	-$(BIN)/shaketest campaign run examples/robustness/robustness.toml --output robustness-out \
	    --workers 2
	$(BIN)/python -m shaketest.bench.robustness robustness-out

# Rewrite every number README.md and docs/ quote from the code (blocks marked docs-numbers);
# `make docs-numbers CHECK=1` writes nothing and fails listing the stale blocks.
docs-numbers: install
	$(BIN)/python -m shaketest.bench.docs_numbers $(if $(CHECK),--check)

# The benchmark table's timings (issue 26's bounds, `shaketest bench --only chain`): they depend
# on the machine and its load, so `make docs-numbers` leaves them as they are.
bench-numbers: install
	$(BIN)/python -m shaketest.bench.docs_numbers --timings

lint: install
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .venv-lock demo-out robustness-out .pytest_cache .ruff_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
