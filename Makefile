# torchrl-goexplore: `make demo` and `make test` set up .venv themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

TORCH_SPEC := torch==2.13.0

.PHONY: demo report test test-slow lint docs bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# CPU torch first: an unpinned resolve would pull a multi-GB CUDA build
	$(PY) -m pip install --quiet $(TORCH_SPEC)
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma \
		--frames 3000000 --seed 0 --out runs/demo --overwrite
	@echo "demo outputs in runs/demo: summary.json, progress.png, rooms.png, logs/, archive.npz"
	@echo "a page about the run: make report (runs/demo/report.html)"

report: $(STAMP)
	$(VENV)/bin/goexplore report runs/demo --out runs/demo/report.html --overwrite

lint: $(STAMP)
	$(VENV)/bin/ruff check torchrl_goexplore tests benchmarks examples
	$(VENV)/bin/ruff format --check torchrl_goexplore tests benchmarks examples

docs: $(STAMP)
	$(VENV)/bin/sphinx-build -W --keep-going -q -b html docs docs/_build/html

# two pytest workers (pytest-xdist), each test file on one of them so that a file's
# module fixtures are built once; the 25 slowest tests are listed at the end
test: $(STAMP) lint docs
	$(PY) -m pytest -q -n auto --maxprocesses 2 --dist loadfile --durations 25 \
		--doctest-modules torchrl_goexplore tests

# the tests marked slow: longer end-to-end runs, the packaging check, and the joins of two
# parts that the default suite tests apart (a command on Ray workers)
test-slow: $(STAMP)
	$(PY) -m pytest -q -n auto --maxprocesses 2 --dist loadfile -m slow tests

bench: $(STAMP)
	$(PY) benchmarks/explore_throughput.py --env ALE/MontezumaRevenge-v5 --frames 400000 --workers 1

clean:
	rm -rf $(VENV) docs/_build runs
