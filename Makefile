# vbi-mc: `make campaign` runs the default study, `make test` checks everything.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEV    := $(VENV)/.installed-dev
CAMPAIGN ?= campaigns/default.toml

.PHONY: all venv test test-slow lint campaign report bench clean

all: test

# The virtual environment is rebuilt whenever pyproject.toml changes: the package for the
# campaign, report and bench, and the test tools on top for lint and the tests (a campaign
# does not wait for them). setuptools prints a notice (a UserWarning) on every editable
# install; it says nothing about this project.
$(STAMP): pyproject.toml
	rm -f $(DEV)
	$(PYTHON) -m venv $(VENV)
	PYTHONWARNINGS=ignore::UserWarning $(BIN)/python -m pip install --quiet -e .
	touch $(STAMP)

$(DEV): $(STAMP)
	PYTHONWARNINGS=ignore::UserWarning $(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(DEV)

venv: $(DEV)

lint: $(DEV)
	$(BIN)/ruff check vbi_mc tests

# the compiled step's variants are compiled side by side first (minutes on a fresh checkout)
test: lint
	$(BIN)/python -m vbi_mc.warmup 8x1 8x2
	$(BIN)/python -m pytest -q

# validations that take minutes (subset simulation against crude Monte Carlo, 60 runs)
test-slow: lint
	$(BIN)/python -m pytest -q -m slow

campaign: $(STAMP)
	$(BIN)/vbi-mc run $(CAMPAIGN) --report

report: $(STAMP)
	$(BIN)/vbi-mc report --latest

bench: $(STAMP)
	$(BIN)/python -m vbi_mc.warmup
	$(BIN)/python tests/bench.py

clean:
	rm -rf $(VENV) results .pytest_cache .ruff_cache
