# All set-up lives here: `make run` and `make test` each create .venv and install the package.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/micromacro homogenize examples/random500.txt --rint-ratio 1.6 --ks-kn 0.2 --json results/random500.json

test: $(STAMP)
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_homogenize.py
	$(BIN)/python benchmarks/bench_packing.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
