# vservo-sim: two commands do everything on a fresh machine: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: setup setup-ray run test test-fast bench lint studies clean golden docs api-docs robustness estimated-terms figures robots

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

estimated-terms: setup  ## estimated vs true 3D terms, ideal and rendered (a few minutes): docs/studies/estimated_terms.md
	nice -n 10 $(BIN)/python studies/estimated_terms.py docs/studies/estimated_terms.md

robots: setup  ## the cylinder and the sphere, rendered, on several arms (scenarios/robots/; CPU-minutes): docs/robots.md
	nice -n 10 $(BIN)/python studies/robots.py docs/robots.md

docs: setup api-docs  ## regenerate the key reference of docs/scenarios.md from the schema, and the API reference
	$(BIN)/vservo-sim schema --update-docs docs/scenarios.md

api-docs: setup  ## the API reference from the docstrings (pdoc) into out/api/index.html; a warning fails it
	$(BIN)/python docs/api_reference.py out/api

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
	$(BIN)/python studies/schemes.py
	$(BIN)/python studies/tracking.py docs/studies/tracking.md
	$(BIN)/python studies/joint_space.py
	$(BIN)/python studies/p3p.py

# the README's figures (docs/figures/*.png), each drawn from its run's recording (a few CPU-minutes)
figures: setup
	$(BIN)/vservo-sim run cylinder --quiet --rrd out/figures/cylinder.rrd --report out/figures/cylinder
	$(BIN)/vservo-sim run cylinder --ideal --quiet --rrd out/figures/cylinder-ideal.rrd --report out/figures/cylinder-ideal
	$(BIN)/vservo-sim run wall_and_corner --quiet --rrd out/figures/wall_and_corner.rrd --report out/figures/wall_and_corner
	cp out/figures/cylinder/figure.png docs/figures/cylinder-rendered.png
	cp out/figures/cylinder-ideal/figure.png docs/figures/cylinder-ideal-report.png
	cp out/figures/wall_and_corner/figure.png docs/figures/wall-and-corner-rendered.png

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
