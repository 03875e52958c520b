# pickarm: the two commands a new user needs are `make run` and `make test`.
# Every target creates the virtual environment first when it is missing.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
# what `make run` needs: pickarm and its dependencies, the parse and the C library made
STAMP  := $(VENV)/.installed
# and the extras of the tests, `pickarm sweep`, `pickarm motor fit` and `plant serve --opcua` (pyproject.toml)
TEST_STAMP := $(VENV)/.installed-test
PIP    := $(BIN)/pip install --quiet --no-compile --disable-pip-version-check -c constraints.txt
# --no-build-isolation: pip would otherwise make a throwaway environment and install
# setuptools into it for every editable install (some 6 of the 8 s that install took
# here); the venv's own setuptools, pinned to pyproject.toml's build requirement
# (constraints.txt), builds pickarm instead
EDITABLE := --no-build-isolation --config-settings editable_mode=compat -e
# what `pickarm prepare` imports: blark and its kin for the parse, numpy for the engine's
# values; and the build backend of the editable install (setuptools 69 builds wheels
# with the wheel package's bdist_wheel)
PREPARE_DEPS := blark lark lxml packaging numpy tqdm setuptools wheel

.PHONY: run test test-fast lint reproduce figures st xml bench reliability clean venv

venv: $(TEST_STAMP)

# --no-compile: pip would byte-compile every module of every package (numpy's and
# matplotlib's tests, all of fonttools), a quarter of the install's CPU time;
# Python compiles what is imported, once, on first use.  The parse of the PLC
# program for the embedded engine (seconds, on every core) needs only
# PREPARE_DEPS, so it runs from the source tree while pip installs the rest
# (downloads, mostly); the C plant and scan loop are built with it, so the first
# simulation waits for neither.  A failure there only leaves that wait to the
# first run.  pip runs in the background too, so that a signal reaches the trap
# at once (a shell runs its trap between commands, and `wait` is one it cuts
# short), and the trap ends both.
$(STAMP): pyproject.toml constraints.txt Makefile
	$(PYTHON) -m venv $(VENV)
	$(PIP) $(PREPARE_DEPS)
	@trap 'kill $$prepare $$install 2>/dev/null; wait; exit 130' INT; \
	trap 'kill $$prepare $$install 2>/dev/null; wait; exit 143' TERM; \
	PYTHONPATH=. $(BIN)/python -m runner.cli.main prepare & prepare=$$!; \
	$(PIP) $(EDITABLE) . & install=$$!; \
	wait $$install; installed=$$?; \
	wait $$prepare; prepared=$$?; \
	test $$installed -eq 0 || exit $$installed; \
	test $$prepared -eq 0 || $(BIN)/pickarm prepare || \
	echo "pickarm: the parse cache was not built; the first engine run builds it"
	touch $(STAMP)

$(TEST_STAMP): $(STAMP)
	$(PIP) $(EDITABLE) '.[test,sweep,fit,opcua]'
	touch $(TEST_STAMP)

## The main job on the shipped default configuration: plan, ST, simulation, figures.
run: $(STAMP)
	$(BIN)/pickarm run

## The test suite (matiec tests skip with a reason when iec2c is not found).
test: $(TEST_STAMP)
	$(BIN)/python -m pytest -q

## The inner loop: every test but those marked slow (pytest -m slow runs those).
test-fast: $(TEST_STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

## Lint, format and types (the lint extra is installed into the venv when missing): codegen/
## and runner/ fully type-checked (pyproject.toml), the tests' annotated functions more loosely.
lint: $(TEST_STAMP)
	@$(BIN)/python -c "import ruff, mypy" 2>/dev/null || $(BIN)/pip install --quiet --disable-pip-version-check -c constraints.txt $(EDITABLE) '.[test,sweep,fit,opcua,lint]'
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/mypy --no-check-untyped-defs --no-warn-unused-ignores tests  # tests: annotated code only

reproduce: $(STAMP)
	$(BIN)/pickarm reproduce

figures: $(STAMP)
	$(BIN)/pickarm figures --out build/figures

st: $(STAMP)
	$(BIN)/pickarm st

xml: $(STAMP)
	$(BIN)/pickarm xml --out build/pickarm.xml

bench: $(TEST_STAMP)
	$(BIN)/pip install --quiet --disable-pip-version-check -c constraints.txt $(EDITABLE) '.[test,sweep,fit,opcua,bench]'
	$(BIN)/python bench/run.py

## docs/reliability.md: hostile inputs, injected faults and damaged caches, and how each ended.
reliability: $(TEST_STAMP)
	$(BIN)/python bench/reliability.py

clean:
	rm -rf build .pytest_cache
