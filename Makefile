# h5gym: `make demo` and `make test` do all set-up on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RL_STAMP := $(VENV)/.installed-rl
MUJOCO_STAMP := $(VENV)/.installed-mujoco
ROBOTS_STAMP := $(VENV)/.installed-robots
VIEWER_STAMP := $(VENV)/.installed-viewer
RAY_STAMP := $(VENV)/.installed-ray
# The CPU build of PyTorch; installed before stable-baselines3, which would otherwise pull a CUDA build.
TORCH ?= torch==2.13.0

.PHONY: setup setup-rl setup-mujoco setup-robots setup-viewer setup-ray lint test test-fast demo clean

setup: $(STAMP)

$(STAMP): pyproject.toml setup.py
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The optional reinforcement-learning extra (stable-baselines3 on a CPU PyTorch).
setup-rl: $(RL_STAMP)

$(RL_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet '$(TORCH)'
	$(BIN)/python -m pip install --quiet -e '.[test,rl]'
	touch $(RL_STAMP)

setup-mujoco: $(MUJOCO_STAMP)

$(MUJOCO_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,mujoco]'
	touch $(MUJOCO_STAMP)

# The optional browser viewer (h5gym view): viser and yourdfpy.
setup-viewer: $(VIEWER_STAMP)

$(VIEWER_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,viewer]'
	touch $(VIEWER_STAMP)

# The optional robots extra: Unitree G1's and Romeo's URDFs and meshes (example-robot-data, ~130 MB).
setup-robots: $(ROBOTS_STAMP)

$(ROBOTS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,robots]'
	touch $(ROBOTS_STAMP)

# The optional Ray extra: benchmark sweeps on a Ray cluster and gain tuning (Ray Tune + Optuna).
setup-ray: $(RAY_STAMP)

$(RAY_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,ray]'
	touch $(RAY_STAMP)

lint: setup
	$(BIN)/ruff check h5gym plugins scripts tests
	$(BIN)/ruff format --check h5gym plugins scripts tests
	$(BIN)/mypy h5gym scripts

test: lint
	$(BIN)/python -m pytest -q -n auto

# The suite without the tests marked slow (@pytest.mark.slow: more than about 3 s each).
test-fast: lint
	$(BIN)/python -m pytest -q -n auto -m "not slow"

demo: setup
	$(BIN)/h5gym demo --out out

clean:
	rm -rf $(VENV) out build *.egg-info
