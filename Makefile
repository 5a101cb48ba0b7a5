# The two commands of the README:  `make run`  and  `make test`.
# Both create the virtual environment .venv on first use (and again when pyproject.toml changes).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-slow bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,sim]"
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/unigait plan cyclic --preset dynamic --out out/dynamic

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/python benchmarks/dynamics.py

clean:
	rm -rf $(VENV) build src/*.egg-info
