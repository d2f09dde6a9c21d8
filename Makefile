# Set-up and checks. `make demo` and `make test` each create the virtual environment on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench lint clean

# The editable install compiles the stepping models in place (setup.py): a model edit rebuilds them.
$(BIN)/.installed: pyproject.toml setup.py $(wildcard src/wcfmi/models/*.py src/wcfmi/models/*/*.py)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/wcfmi run --plot out/demo.png

lint: $(BIN)/.installed
	$(BIN)/ruff check src tests bench fmus
	$(BIN)/mypy

test: lint
	$(BIN)/pytest

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_models.py
	$(BIN)/python bench/bench_fmus.py
	$(BIN)/python bench/bench_master.py
	$(BIN)/python bench/bench_drive.py

clean:
	rm -rf out build dist .pytest_cache .mypy_cache .ruff_cache src/*.egg-info $(BIN)/.installed
	find src -name '*.so' -delete
