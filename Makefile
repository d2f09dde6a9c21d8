# Set-up and checks. `make demo` and `make test` each create the virtual environment on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench lint clean constraints

# The editable install compiles the stepping models in place (setup.py): a model edit rebuilds them.
# Every package comes at the version constraints.txt pins (the build's own mypy and setuptools included), so a
# fresh clone installs what passed the checks last.
PIP_PINNED := --constraint constraints.txt --build-constraint constraints.txt

$(BIN)/.installed: pyproject.toml setup.py constraints.txt $(wildcard src/wcfmi/models/*.py src/wcfmi/models/*/*.py)
	@echo "wcfmi: installing wcfmi and its dependencies into $(VENV), and compiling the models with mypyc:"
	@echo "wcfmi: about 3-5 minutes the first time (later, only after a model changes)"
	@echo "wcfmi: [1/2] creating $(VENV) and upgrading pip"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --constraint constraints.txt --upgrade pip
	@echo "wcfmi: [2/2] pip: the dependencies (numpy, scipy, fmpy, pythonfmu, python-can, matplotlib, ...), then"
	@echo "wcfmi:       the models compiled by mypyc (pip's 'Building editable for wcfmi' step, about a minute)"
	$(BIN)/pip install $(PIP_PINNED) -e '.[test]'
	@echo "wcfmi: installed; the first run also builds the FMUs into ssp/resources and their native twins into"
	@echo "wcfmi: ssp/resources/native (about 15 s, a line each)"
	touch $@

# The demo runs the native (C) twins of the FMUs, stepped in C: the same numbers as the Python FMUs, about 100x faster
# (bench/bench_master.py measures both side by side).
demo: $(BIN)/.installed
	@echo "wcfmi: the ergometer on the native (C) FMUs, the faster of the two kinds (wcfmi run without --native:"
	@echo "wcfmi: the Python FMUs, the same numbers)"
	$(BIN)/wcfmi run --native --plot out/demo.png

lint: $(BIN)/.installed
	$(BIN)/ruff check src tests bench fmus
	$(BIN)/mypy

test: lint
	$(BIN)/pytest

# Every benchmark, its output written into docs/performance.md beside its command (bench/report.py; `python
# bench/report.py NAME` reruns one).
bench: $(BIN)/.installed
	$(BIN)/python bench/report.py

# After a deliberate upgrade: re-pin the runtime and test packages to what this venv has now (the build's pip,
# setuptools and wheel lines are kept as they are; edit them by hand), then run make test and commit constraints.txt.
constraints: $(BIN)/.installed
	{ grep -E '^(#|(pip|setuptools|wheel)==)' constraints.txt; $(BIN)/pip freeze --exclude-editable; } > constraints.new
	mv constraints.new constraints.txt

clean:
	rm -rf out build dist .pytest_cache .mypy_cache .ruff_cache src/*.egg-info $(BIN)/.installed
	find src -name '*.so' -delete
