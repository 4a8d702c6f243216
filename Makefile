# Two commands set everything up on a fresh machine: `make test` and `make bench`.
# Each creates .venv and installs the packages (editable, pinned by constraints.txt) on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PIP    := $(BIN)/python -m pip install --quiet --disable-pip-version-check -c constraints.txt
# Headless rendering through EGL (Mesa works on machines without a GPU).
export MUJOCO_GL ?= egl
export PIP_CONSTRAINT := $(CURDIR)/constraints.txt

.PHONY: install test lint format bench env-speed demo images clean

install: $(STAMP)

# The bench's distribution was called baselines (OpenAI's name on PyPI) before tilted-baselines: a venv made
# before the rename has both, so the old one is removed first.
$(STAMP): constraints.txt packages/tilted_envs/pyproject.toml packages/ai_agent/pyproject.toml packages/baselines/pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip uninstall --quiet --yes baselines 2>/dev/null || true
	$(PIP) -e "packages/tilted_envs[dev]" -e "packages/ai_agent[dev]" -e "packages/baselines[dev]"
	touch $@

# The suite in TEST_JOBS processes (pytest-xdist), a test file per process: most tests use one core, and
# a file's module-scoped fixtures (the smoke bench) are built once. --durations lists the slowest.
TEST_JOBS ?= 2
test: install
	$(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadfile --durations=15

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: install
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

# The main job: the four agents on both tasks, resumable, report in runs/<bench-id>/report.md.
# make bench PRESET=smoke|default|long|long-nested-mc|paper SEEDS=2 AGENTS=ai,sac TASKS=TiltedPushing-v0 BENCH_ID=mine ARGS="--set episodes=20"
# OUT=results/long keeps the run's state in the repository, so that a fresh clone resumes it (README).
PRESET   ?= default
BENCH_ID ?= $(PRESET)
OUT      ?= runs/$(BENCH_ID)
BENCH_ARGS := --preset $(PRESET) --out $(OUT) $(if $(SEEDS),--seeds $(SEEDS)) \
	$(if $(AGENTS),--agents $(AGENTS)) $(if $(TASKS),--tasks $(TASKS)) $(ARGS)

bench: install
	$(BIN)/python -m baselines.bench $(BENCH_ARGS)

env-speed: install
	$(BIN)/python benchmarks/env_speed.py

demo: install
	$(BIN)/python -m tilted_envs.demo --env TiltedPushingMaze-v0 --policy scripted --record demo.gif

# The README's pictures, rendered by the package.
images: install
	$(BIN)/python -m tilted_envs.demo --env TiltedPushing-v0 --policy scripted --snapshot docs/images/tilted_pushing.png
	$(BIN)/python -m tilted_envs.demo --env TiltedPushingMaze-v0 --policy scripted --snapshot docs/images/tilted_pushing_maze.png

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
