# neuroedge: two commands for a newcomer, `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# every matrix here is small: OpenBLAS's threads only contend for the cores (a run on a busy
# 2-core machine took 3x longer with them); a value you set yourself is kept
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: run test lint bench bench-wait brian2-env clean venv lock docs lowest

venv: $(STAMP)

# the exact versions of requirements.lock (regenerate with `make lock`), then the package itself
$(STAMP): pyproject.toml requirements.lock
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -r requirements.lock
	@# pip byte-compiles every file of every wheel on one core (40 of a fresh venv's 60 s here);
	@# the same on both cores, without the packages' own test suites, takes 15 s
	$(BIN)/python -m compileall -q -j 0 -x '/tests?/' \
		"$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
	$(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/python -m pip check  # a dependency missing from the lock fails here
	@# numba compiles each kernel variant on its first call (seconds each) and caches it on
	@# disk: compile them all now, so that a user's first run does not
	$(BIN)/neuroedge warmup > /dev/null
	touch $(STAMP)

# re-resolve the lock from pyproject.toml's ranges (after changing a dependency)
lock: $(STAMP)
	$(BIN)/pip-compile --quiet --extra dev --strip-extras --no-emit-index-url \
		--no-emit-find-links --output-file requirements.lock pyproject.toml

run: $(STAMP)
	$(BIN)/neuroedge reproduce --quick --out results/reproduce

lint: $(STAMP)
	$(BIN)/ruff check neuroedge tests benchmarks

test: $(STAMP) lint
	$(BIN)/python -m pytest -n 2 --dist loadgroup  # 2 workers: the tests are independent (tmp dirs, free ports)

# Brian2 (a peer of bench_peers.py) in its own venv: it needs numpy < 2.4, the project pins 2.4.
BRIAN2_VENV := benchmarks/.venv-brian2
BRIAN2_PYTHON ?= python3.11

$(BRIAN2_VENV)/.installed: benchmarks/brian2-requirements.txt
	test -d $(BRIAN2_VENV) || $(BRIAN2_PYTHON) -m venv $(BRIAN2_VENV)
	$(BRIAN2_VENV)/bin/python -m pip install --quiet -r benchmarks/brian2-requirements.txt
	touch $@

brian2-env:
	$(MAKE) $(BRIAN2_VENV)/.installed || echo "Brian2's venv could not be built: bench_peers.py reports Brian2 as not measured"

bench: $(STAMP) brian2-env
	$(BIN)/python -m pip install --quiet -e ".[dev,peers]"
	$(BIN)/python benchmarks/bench_loop.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_rehearsal.py
	$(BIN)/python benchmarks/bench_integrators.py
	$(BIN)/python benchmarks/bench_growth.py
	$(BIN)/python benchmarks/bench_peers.py
	$(BIN)/python benchmarks/bench_cloud_killed.py rendezvous-autonomy
	$(BIN)/python benchmarks/bench_16_edges.py
	$(BIN)/python benchmarks/bench_link_cost.py
	$(BIN)/python benchmarks/bench_shield.py
	$(BIN)/python benchmarks/bench_wait.py

# what users wait for: whole CLI calls, this tree against a worktree of BASE, side by side
bench-wait: $(STAMP)
	$(BIN)/python benchmarks/bench_wait.py

# the lower end of pyproject.toml's ranges: every runtime dependency at its floor, in a venv
# outside the repo, then the suite (minutes of downloads and CPU; not part of `make test`)
lowest:
	nice benchmarks/lowest_deps.sh

# the API reference (mkdocs-material + mkdocstrings), strict: a warning is an error
docs: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[docs]"
	$(BIN)/python docs/make_api.py
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) results .pytest_cache site docs/api
