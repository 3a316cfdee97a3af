# h5gym: `make demo` and `make test` do all set-up on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test lint demo clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

lint: setup
	$(BIN)/ruff check h5gym scripts tests
	$(BIN)/ruff format --check h5gym scripts tests
	$(BIN)/mypy h5gym

test: lint
	$(BIN)/python -m pytest -q

demo: setup
	$(BIN)/h5gym demo --out out

clean:
	rm -rf $(VENV) out build *.egg-info
