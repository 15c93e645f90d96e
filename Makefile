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

# Every script in benchmarks/ in its quick mode (--quick: tiny sizes, seconds each; it checks that the
# code paths run and print their tables, its numbers mean little), on this checkout's package, stopping
# at the first failure; tests/unit/test_benchmarks.py runs the same. The comparison tools run on inputs
# of their own (compare_runs.py: HEAD with itself; same_rows.py: two tiny folders it makes). A full
# measurement: call a script directly, e.g. `.venv/bin/python benchmarks/datagen.py --processes 1 2`.
bench: $(STAMP)
	@for b in $(sort $(wildcard benchmarks/*.py)); do \
		echo "== $$b --quick"; PYTHONPATH="$(CURDIR)" $(BIN)/python $$b --quick || exit 1; \
	done
