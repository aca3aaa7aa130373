# shaketest: every target works alone on a fresh machine (each depends on `install`).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test demo bench robustness lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(STAMP)

test: install
	$(BIN)/python -m pytest

demo: install
	$(BIN)/shaketest iterate --record elcentro --pga 0.26 --controller backstepping \
	    --plant paper --iterations 5 --output demo-out/elcentro.h5
	$(BIN)/shaketest report demo-out/elcentro.h5 --output demo-out/report

bench: install
	$(BIN)/shaketest bench

# 252 simulated earthquake tests (examples/robustness/); resumable: re-run to finish.
# A run that fails (an unstable loop) is a finding of the table, so it does not stop make.
robustness: install
	-$(BIN)/shaketest campaign run examples/robustness/robustness.toml --output robustness-out \
	    --workers 2
	$(BIN)/python -m shaketest.robustness robustness-out

lint: install
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) demo-out robustness-out .pytest_cache .ruff_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
