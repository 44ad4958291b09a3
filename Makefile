# Two commands matter: `make run` (the main job) and `make test`. Both bootstrap .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean venv

venv: $(STAMP)

# constraints.txt pins every package at the version docs/benchmarks.md's figures were measured
# with (issue 30), so a rebuilt venv is the measured one. After an upgrade, measure again and
# regenerate it: `$(BIN)/pip freeze --exclude-editable | grep -v '^crawld' > constraints.txt`.
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev]'
	# the kernels compiled ahead of time (crawld.core.aot): a daemon that maps no numba/LLVM
	$(BIN)/python -m crawld.core.aot
	touch $(STAMP)

# The PyBullet NAO crawling under the daemon, headless; summary printed, recording written.
run: $(STAMP)
	$(BIN)/crawld sim --seconds 30 --rerun save=crawl.rrd

# The physics and the rest two at a time (a test file stays on one worker: its module fixtures
# run once), then the tests that bound real time on their own (tests/conftest.py: REALTIME).
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not realtime" --durations=15
	$(BIN)/python -m pytest -q -m realtime --durations=10

bench: $(STAMP)
	$(BIN)/crawld bench cpg
	$(BIN)/crawld bench sim
	$(BIN)/crawld bench loop
	$(BIN)/crawld bench latency
	$(BIN)/crawld bench memory

clean:
	rm -rf $(VENV) build *.egg-info
