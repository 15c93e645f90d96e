# Two entry points (see README): `make repro` runs the pipeline, `make test` runs the tests.
# Both create .venv and install everything they need first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
PROFILE ?=
EXECUTOR ?= local
STAMP := $(VENV)/.installed

.PHONY: install bytecode repro test lint format bench ablations clean-venv

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# CPU build of torch first (local wheel on these machines); GPU users: see README.
	$(BIN)/pip install --quiet "torch==2.13.0"
	$(BIN)/pip install --quiet -e ".[dev,ray]"
	touch $(STAMP)

install: $(STAMP)

# Bytecode once (the environment may set PYTHONDONTWRITEBYTECODE): every stage and many tests are
# new processes, which would otherwise each compile the package from source.
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q neuroplan stages

repro: bytecode
	@if [ -n "$(PROFILE)" ]; then $(BIN)/neuroplan profile $(PROFILE); fi
	@if [ ! -d .dvc ]; then $(BIN)/dvc init --quiet $$( [ -d .git ] || echo --no-scm ); fi
	# `neuroplan repro` checks the tracking store first (seconds), then runs `dvc repro` with the venv
	# first on PATH (stage commands call `python`).
	$(BIN)/neuroplan repro --executor $(EXECUTOR)

test: bytecode
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pytest -q -n 2 --dist loadgroup

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

# The obstacle-avoidance diagnosis (docs/EXPERIMENTS.md); needs the pipeline's data and FM/IM (make repro).
ablations: $(STAMP)
	$(BIN)/neuroplan ablate --skip-done
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/dvc repro report

# compare_runs.py and same_rows.py compare two given runs or files: tools, not benchmarks.
BENCH_TOOLS := benchmarks/compare_runs.py benchmarks/same_rows.py
bench: $(STAMP)
	set -e; for b in $(filter-out $(BENCH_TOOLS),$(wildcard benchmarks/*.py)); do $(BIN)/python $$b; done
