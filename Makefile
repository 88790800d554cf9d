# make compare | make test | make lint | make docs | make demo | make setup
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export OPENBLAS_NUM_THREADS ?= 1
# one thread per process: `make compare` runs the two systems at once on two cores, and torch (the learned
# policies' large batches) would start one thread per core in each
export OMP_NUM_THREADS ?= 1

# the tests across both cores (a group of tests that shares one Ray cluster stays on one worker)
PYTEST := $(PY) -m pytest -q -n 2 --dist loadgroup

.PHONY: setup test test-fast lint docs demo compare compare-acrobot compare-pendubot compare-cartpole clean

setup: $(STAMP)

# torch==2.13.0 first (the CPU build on disk); then the project and its dev tools under the constraints.
$(STAMP): pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

# everything (what CI runs)
test: $(STAMP)
	$(PYTEST)

# the inner loop: everything but the tests marked slow
test-fast: $(STAMP)
	$(PYTEST) -m "not slow"

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

# the documentation site (mkdocs-material, the API reference from the docstrings) into out/docs/; strict: a
# warning (a broken link, a docstring reference that does not resolve) fails the build
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

demo: $(STAMP)
	mkdir -p out
	$(VENV)/bin/workbench simulate --system pendubot --controller ref-ilqr-riccati --csv out/demo.csv --plot out/demo.png
	$(VENV)/bin/workbench score out/demo.csv --system pendubot

# the main job: rank every registered controller on both v2 protocols (reports/<system>/), and the
# cart-pole's entries on its swing-up protocol and our robustness grid (reports/cartpole/)
compare: $(STAMP)
	$(MAKE) -j2 compare-acrobot compare-pendubot compare-cartpole
	$(VENV)/bin/python -m workbench.site reports

compare-acrobot compare-pendubot compare-cartpole: $(STAMP)
	$(VENV)/bin/workbench compare --system $(@:compare-%=%) --out reports

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
