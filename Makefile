# vservo-sim: two commands do everything on a fresh machine: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: setup setup-ray run test test-fast bench lint studies clean golden docs robustness robots

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# the optional Ray backend of `vservo-sim sweep --backend ray` (and its test, skipped without it)
setup-ray: setup
	$(BIN)/python -m pip install --quiet -e '.[dev,ray]'

run: setup
	$(BIN)/vservo-sim run cylinder --out out/cylinder --overwrite --rrd out/cylinder/cylinder.rrd --report out/cylinder/report

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-fast: setup
	$(BIN)/python -m pytest -q -m "not slow"

golden: setup  ## re-run every shipped scenario, print what changed, rewrite tests/golden/*.json
	$(BIN)/python tests/golden/golden.py

robustness: setup  ## run the robustness matrix (a few minutes) and rewrite docs/robustness.md
	nice -n 10 $(BIN)/python studies/robustness.py docs/robustness.md

robots: setup  ## the cylinder and the sphere, rendered, on several arms (scenarios/robots/; CPU-minutes): docs/robots.md
	nice -n 10 $(BIN)/python studies/robots.py docs/robots.md

docs: setup  ## regenerate the key reference of docs/scenarios.md from the schema
	$(BIN)/vservo-sim schema --update-docs docs/scenarios.md

lint: setup
	$(BIN)/ruff check .

bench: setup
	$(BIN)/python benchmarks/bench_features.py
	@for f in benchmarks/bench_ideal.py benchmarks/bench_batch.py benchmarks/bench_loop.py; do \
		if [ -f $$f ]; then $(BIN)/python $$f; fi; done

# the studies of docs/studies/ (figures and their numbers), regenerated from scenarios/ with batched sweeps
studies: setup
	$(BIN)/python studies/singularity.py
	$(BIN)/python studies/rotation.py
	$(BIN)/python studies/domains.py

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
