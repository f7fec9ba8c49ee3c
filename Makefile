# granlog: the two commands of the README, and a few more.
#   make demo   creates .venv, installs granlog, runs the paper reproduction (granlog paper)
#   make test   creates .venv, installs granlog with its test extras, runs the whole test suite
#               after ruff and the documentation site (make docs)
#   make docs   builds the documentation site into site/ (strict: any warning fails), offline
# Both are idempotent: a second call installs nothing.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
OUT    ?= demo-out
export FIPY_SOLVERS := scipy
export MPLBACKEND := Agg
export NO_MKDOCS_2_WARNING := 1

.PHONY: demo test test-slow lint docs bench validate stress clean venv

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# one stamp per set of extras; rebuilt only when pyproject.toml changes
$(VENV)/.installed-demo: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[plot,distributed]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[all]'
	touch $@ $(VENV)/.installed-demo

venv: $(VENV)/.installed-test

demo: $(VENV)/.installed-demo
	$(BIN)/granlog paper -o $(OUT)

# the docs build first, so that pytest's summary closes the output
test: $(VENV)/.installed-test
	$(BIN)/ruff check --quiet granlog validation benchmarks tests docs/_hooks
	$(MAKE) --no-print-directory docs
	$(BIN)/python -m pytest -n 2 -m "not slow"

# the site, with its examples executed; strict: a warning, a broken link or a failing
# example fails the build
docs: $(VENV)/.installed-test
	$(BIN)/mkdocs build --strict --clean -d site

test-slow: $(VENV)/.installed-test
	$(BIN)/python -m pytest -n 2 -m slow

lint: $(VENV)/.installed-test
	$(BIN)/ruff check granlog validation benchmarks tests docs/_hooks
	$(BIN)/mypy
	$(BIN)/python tests/_layers.py


bench: $(VENV)/.installed-test
	$(BIN)/granlog bench -o bench-out

validate: $(VENV)/.installed-test
	$(BIN)/granlog validate -o validation-out

stress: $(VENV)/.installed-test
	$(BIN)/granlog stress -o stress-out

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache demo-out bench-out validation-out stress-out site
