# flypar: `make run` (set up, then the main job) and `make test` (set up, then the suite).
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
OUT    ?= out
STAMP   = $(VENV)/.installed
# NumPy's OpenBLAS picks its kernels by CPU, and a kernel's rounding reaches the run's last
# bits (the estimator's gains are computed with LAPACK), which the quantised chain grows into
# the summary's fourth digit (docs/engine.md): one AVX2 kernel, that every x86-64 CPU of the
# last decade runs, gives the same numbers on all of them (elsewhere it is ignored).
export OPENBLAS_CORETYPE ?= Haswell

.PHONY: run test lint bench urdf notebook clean kernel

# The compiled engine is built against the environment's own `pin` (no build isolation):
# the build tools go in first, then the package and its compiled module (~3 min on 2 cores).
BUILD_REQUIRES = scikit-build-core nanobind 'pin>=4.1,<4.2' cmeel-eigen cmeel-urdfdom-headers \
	'cmake>=3.18' ninja
KERNEL_SOURCES = $(wildcard flypar/cpp/*.cpp flypar/cpp/*.hpp flypar/cpp/*/*.cpp flypar/cpp/*/*.hpp \
	flypar/cpp/CMakeLists.txt)

$(STAMP): pyproject.toml $(KERNEL_SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(BUILD_REQUIRES)
	$(BIN)/python -m pip install --quiet --no-build-isolation -e '.[test]'
	touch $(STAMP)

# rebuild the compiled engine after changing flypar/cpp (also done by any target above)
kernel: $(STAMP)

# the main job's own folder: re-running it replaces its previous result
run: $(STAMP)
	$(BIN)/flypar square --out $(OUT)/square --overwrite

# the replay page's test opens it in headless Chromium (Debian's package)
test: $(STAMP)
	@command -v chromium >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1 || \
		{ apt-get update -qq && apt-get install -y -qq chromium >/dev/null; } || \
		echo "chromium could not be installed: the replay page's browser test is skipped"
	$(BIN)/ruff check flypar tests bench
	$(BIN)/python -m pytest -n 2 --durations=10

lint: $(STAMP)
	$(BIN)/ruff check flypar tests bench

urdf: $(STAMP)
	$(BIN)/flypar urdf

# the walkthroughs in Jupyter (installs the `notebook` extra on first use)
notebook: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,notebook]'
	$(BIN)/jupyter notebook notebooks/

clean:
	rm -rf $(VENV) $(OUT) build .pytest_cache .ruff_cache *.egg-info

bench: $(STAMP)
	cd bench && $(abspath $(BIN))/python control_tick.py
	cd bench && $(abspath $(BIN))/python plant_step.py
	cd bench && $(abspath $(BIN))/python scenario.py --profile
	cd bench && $(abspath $(BIN))/python stepping.py
