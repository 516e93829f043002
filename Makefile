# Two entry points (see README): `make run` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# One torch thread per process: on 2 shared cores more threads only add contention.
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy
export PYGAME_HIDE_SUPPORT_PROMPT := 1
RUN_DIR ?= results/main

.PHONY: install run test lint typecheck format benchmarks clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python setup.cfg pyproject.toml constraints.txt
	$(BIN)/pip install --quiet -c constraints.txt -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/python -m sb3_edsac.harness.main_job --out $(RUN_DIR)

test: lint typecheck
	$(BIN)/python -m pytest -n 2 --dist loadgroup -q tests

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# mypy on sb3_edsac and edsac_envs (setup.cfg [mypy]). edsac_envs is the folder envs/, mapped by the editable
# install's import hook, which mypy cannot follow: the link below gives mypy_path an edsac_envs/ to find.
typecheck: $(STAMP)
	mkdir -p build/mypy
	ln -sfn ../../envs build/mypy/edsac_envs
	$(BIN)/mypy

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

benchmarks: $(STAMP)
	$(BIN)/python benchmarks/update_speed.py
	$(BIN)/python benchmarks/pendulum.py

clean:
	rm -rf $(VENV) results build *.egg-info
