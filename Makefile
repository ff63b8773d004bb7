# All set-up lives here: `make run` and `make test` each create .venv and install the package.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast lint bench bench-solver bench-cells docs clean

# the warm-up compiles the Numba kernels into their cache (once per machine; issue 27.3)
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	$(BIN)/python -m compileall -q src  # bytecode even under PYTHONDONTWRITEBYTECODE (27.2)
	$(BIN)/python -m micromacro.warmup
	touch $(STAMP)

# the main job: the reduced study of examples/quick.toml (a fresh clone, measured in issue 28:
# 3 min 12 s on 2 idle cores = 1.7 min install + 80 s of tasks with the first-run compile; 6 min loaded)
run: $(STAMP)
	$(BIN)/micromacro study examples/quick.toml -o results/quick

test: $(STAMP)
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q

# skips the tests marked slow (Dask clusters, compaction runs)
test-fast: $(STAMP)
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m "not slow"

# lint, format and type checks (run by CI before the tests)
lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

# the documentation site into docs/_build/html; runs docs/examples/ (warnings are errors)
DOCS_STAMP := $(VENV)/.installed-docs
SPHINXOPTS ?= -W --keep-going
$(DOCS_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e ".[test,docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/sphinx-build $(SPHINXOPTS) -b html docs docs/_build/html

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_homogenize.py
	$(BIN)/python benchmarks/bench_packing.py
	$(BIN)/python benchmarks/bench_startup.py

# the solver backends at 1e4-1e6 particles (issue 16; about 15 min, needs the packings it names)
bench-solver: $(STAMP)
	$(BIN)/python benchmarks/bench_solver.py

# cube against triclinic cells, and against the code before the cell work when a checkout
# of it is at ../wt-base (git worktree add ../wt-base a5d568d); a few minutes
bench-cells: $(STAMP)
	test -f benchmarks/.cache/pack_n12500_s1.txt || \
		$(BIN)/micromacro pack --n 12500 --seed 1 -o benchmarks/.cache/pack_n12500_s1.txt
	$(BIN)/python benchmarks/bench_cells.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache

# the engine cross-checks (tests marked yade, oofem and lammps: the engines re-measure D_e of exported
# scripts and decks); installs the lammps and oofem (CPython 3.11) extras, and YADE from the
# distribution's packages (Debian/Ubuntu) if it is missing
.PHONY: crosscheck
crosscheck: $(STAMP)
	command -v yade >/dev/null 2>&1 || { apt-get update && apt-get install -y yade; } \
		|| { sudo apt-get update && sudo apt-get install -y yade; }
	$(BIN)/pip install --quiet -e ".[test,lammps]"
	$(BIN)/python -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
		&& $(BIN)/pip install --quiet -e ".[test,oofem]" \
		|| echo "the oofem wheel is CPython 3.11 only: the oofem tests are skipped"
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -m "yade or oofem or lammps" \
		tests/test_engines.py tests/test_oofem.py tests/test_lammps.py
