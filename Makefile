# Two commands matter: `make run` (the main job) and `make test`. Both bootstrap .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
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

clean:
	rm -rf $(VENV) build *.egg-info
