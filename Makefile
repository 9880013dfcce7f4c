# Quick start: `make run` (main job) and `make test` (test suite); both set up .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= results

.PHONY: run test fmus clean

$(BIN)/sprayboom: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

run: $(BIN)/sprayboom
	$(BIN)/sprayboom run --out $(OUT)

test: $(BIN)/sprayboom
	$(BIN)/python -m pytest

fmus: $(BIN)/sprayboom
	$(BIN)/python build_fmu.py --out $(OUT)/fmus

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
