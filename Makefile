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
	# the kernels compiled ahead of time (crawld.core.aot, from this tree: a daemon that maps no
	# numba/LLVM) need only these; their 30 s of compiling run beside the rest of the install
	$(BIN)/python -m pip install -q -c constraints.txt numpy numba pydantic msgpack
	@$(BIN)/python -m crawld.core.aot & aot=$$!; \
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev]'; rc=$$?; \
	wait $$aot && test $$rc -eq 0
	touch $(STAMP)

# The PyBullet NAO crawling under the daemon, headless; summary printed, recording written.
run: $(STAMP)
	$(BIN)/crawld sim --seconds 30 --rerun save=crawl.rrd

# Two passes side by side. The tests that bound real time (tests/conftest.py: REALTIME) run one
# at a time at normal priority; everything else runs three at a time (pytest-xdist; a file stays on
# one worker: its module fixtures run once) under `nice`, so a neighbour's physics takes only
# the CPU the real-time tests leave (CFS: weight 1024 against 36). The real-time pass prints
# when both are done; the exit status fails if either failed.
test: $(STAMP)
	@rt=$$(mktemp -d); \
	( $(BIN)/python -m pytest -q -m realtime --durations=10 -p no:cacheprovider \
	    --basetemp $$rt/tmp > $$rt/log 2>&1; echo $$? > $$rt/rc ) & \
	nice -n 15 $(BIN)/python -m pytest -q -n 3 --dist loadfile -m "not realtime" --durations=15; \
	rc=$$?; wait; echo "--- the real-time pass (-m realtime), run beside it:"; cat $$rt/log; \
	rrc=$$(cat $$rt/rc); rm -rf $$rt; test $$rc -eq 0 && test $$rrc -eq 0

bench: $(STAMP)
	$(BIN)/crawld bench cpg
	$(BIN)/crawld bench sim
	$(BIN)/crawld bench loop
	$(BIN)/crawld bench latency
	$(BIN)/crawld bench memory

clean:
	rm -rf $(VENV) build *.egg-info
