# The README's two commands:
#   make run    create .venv if missing, install rocky7 into it, run the main job
#   make test   the same set-up, then the whole test suite
#   make fuzz   the fuzz suite (tests/fuzz) with ROCKY7_FUZZ_CASES cases per test (default 1000)
# Nothing but Python 3.11+ is needed on the machine.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.rocky7-installed

.PHONY: run test test-fast fuzz bench clean

FUZZ_CASES ?= 1000
TEST_WORKERS ?= 2

run: $(STAMP)
	$(BIN)/rocky7 check missions/*.r7
	$(BIN)/rocky7 run missions/dig.r7
	@mkdir -p out/queues
	@for m in missions/*.r7; do \
	  $(BIN)/rocky7 compile $$m -o out/queues/$$(basename $$m .r7).json || exit 1; \
	done

# The suite on TEST_WORKERS processes (pytest-xdist), a test file's tests in one process (their module
# fixtures are made once). TEST_WORKERS=0 runs it in this process alone.
test: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

fuzz: $(STAMP)
	ROCKY7_FUZZ_CASES=$(FUZZ_CASES) $(BIN)/python -m pytest -q -p no:cacheprovider -n $(TEST_WORKERS) --dist loadfile tests/fuzz

bench: $(STAMP)
	$(BIN)/python bench/bench_lang.py

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

clean:
	rm -rf out .pytest_cache
