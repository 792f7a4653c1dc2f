# The two commands of the README: `make demo` (the main job, in the twin) and `make test`.
# Both create .venv and install everything on first use; `make test` also installs the Debian packages
# the hardware-in-the-loop and report tests need (aseba, dbus, chromium) and the LLVM library Sionna RT
# runs on without a GPU (libllvm19) when it can (root or sudo).

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out/demo
PYTEST_ARGS ?=
RUNS   ?= 10
BURNERS ?= 0

.PHONY: demo test test-fast test-random install system-deps lint bench hil-stress clean srsran test-srsran

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[test,distributed,gym,rl,sionna]'
	touch $@

install: $(VENV)/.installed

system-deps:
	@.ci/system-deps

demo: install
	$(VENV)/bin/opencsi demo --out $(OUT)

test: install system-deps
	$(PY) -m pytest $(PYTEST_ARGS)

# the quick loop, chosen by marker over every folder: what is neither slow nor hardware-in-the-loop
# (unit, contract and robustness tests; under 5 minutes on 2 cores)
test-fast: install
	$(PY) -m pytest -m "not slow and not hil" $(PYTEST_ARGS)

# srsRAN 4G with the CSI patch (docs/real-rig.md §2): make srsran SRSRAN_SOURCE=/path/to/srsRAN_4G
SRSRAN_SOURCE ?= ../srsRAN_4G
srsran: install
	$(VENV)/bin/opencsi srsran build --source $(SRSRAN_SOURCE)

# the tests that need that build (skipped, saying how to build, without it)
test-srsran: install
	$(PY) -m pytest -m srsran tests/srsran $(PYTEST_ARGS)
# by hand, not part of `make test`: the property tests with fresh random examples (CI runs them
# derandomized, tests/conftest.py); a failure prints the seed to replay it (--hypothesis-seed=N)
test-random: install
	$(PY) -m pytest -p no:cacheprovider --hypothesis-profile=random tests/unit/test_srsfiles.py \
		tests/unit/test_config_ranges.py tests/robustness/test_config_check_property.py $(PYTEST_ARGS)

lint: install
	$(VENV)/bin/ruff check opencsi twin hardware studies tests

bench: install
	$(PY) -m tests.benchmarks

# on demand, not part of `make test`: the hardware-in-the-loop folder RUNS times in a row beside BURNERS
# busy processes, with the failures per test (e.g. `make hil-stress RUNS=3 BURNERS=2`)
hil-stress: install system-deps
	$(PY) -m tests.hil.stress --runs $(RUNS) --burners $(BURNERS)

clean:
	rm -rf $(VENV) out build *.egg-info
