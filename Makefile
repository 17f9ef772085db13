# seampath — every target sets up .venv first, so each works on a fresh machine.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUN_DIR ?= runs/demo

.PHONY: setup demo test test-all bench lint format typecheck train-default train-bead clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	@bash scripts/system_deps.sh
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps -e .
	@echo "compiling the seam path's loops (numba, cached; once per machine)"
	$(BIN)/python -c "import app.vision.seam_path"
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/seampath run --config configs/station_sim.yaml --out $(RUN_DIR) --fresh

# The fast suite; `slow` tests run in test-all.
test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not gpu and not hardware"

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m "not gpu and not hardware"

bench: $(STAMP)
	$(BIN)/python -m bench.run_all

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

typecheck: $(STAMP)
	$(BIN)/mypy calibration app/planning

train-default: $(STAMP)
	$(BIN)/python -m models.seam.train_default

train-bead: $(STAMP)
	$(BIN)/python -m models.bead.train_default

clean:
	rm -rf runs .pytest_cache .ruff_cache .mypy_cache
