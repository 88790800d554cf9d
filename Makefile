# make compare | make test | make lint | make docs | make demo | make setup
# make compare-acrobot | compare-pendubot | compare-cartpole | compare-acrobot-v3 | compare-pendubot-v3: one board
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export OPENBLAS_NUM_THREADS ?= 1
# one thread per process: `make compare` runs the two systems at once on two cores, and torch (the learned
# policies' large batches) would start one thread per core in each
export OMP_NUM_THREADS ?= 1

# the tests across both cores (a group of tests that shares one Ray cluster stays on one worker)
PYTEST := $(PY) -m pytest -q -n 2 --dist loadgroup

.PHONY: setup test test-fast lint docs demo compare compare-acrobot compare-pendubot compare-cartpole \
	compare-acrobot-v3 compare-pendubot-v3 clean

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

# the main job: rank every registered controller on both v2 protocols (reports/<system>/), the cart-pole's
# entries on its swing-up protocol and our robustness grid (reports/cartpole/), and the v3 entries on the v3
# protocol (reports/<system>-v3/); two at a time, the v2 boards of both systems first (the longest), the v3 boards
# (about 2 min each when nothing is cached) last
compare: $(STAMP)
	$(MAKE) -j2 compare-acrobot compare-pendubot compare-cartpole compare-acrobot-v3 compare-pendubot-v3
	$(VENV)/bin/python -m workbench.site reports

# the v2 boards: the official grid under seeds 0-4 and our resampled grid under the held-out seeds 100-104
compare-acrobot compare-pendubot: $(STAMP)
	$(VENV)/bin/workbench compare --system $(@:compare-%=%) --resampled-seeds 100-104 --out reports

compare-cartpole: $(STAMP)
	$(VENV)/bin/workbench compare --system cartpole --out reports

# the v3 protocol (ICRA 2025) of the double pendulum: the official-mode run and our seeded variant over the
# held-out seeds 100-104 (reports/<system>-v3/; about 80 KB a board)
compare-acrobot-v3 compare-pendubot-v3: $(STAMP)
	$(VENV)/bin/workbench compare --system $(@:compare-%-v3=%) --suite v3 --seeds 100-104 --out reports

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
