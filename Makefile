# Set-up on a fresh machine: `make demo` and `make test` (both create/update .venv first).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install demo test lint bench clean chromium

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "setuptools>=69" wheel
	$(PY) -m pip install --quiet -e ".[dev,landmarks]"
	$(VENV)/bin/hairgraph warmup
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(VENV)/bin/hairgraph run pipelines/demo.yaml -o out
	@echo "demo: review stage out/hair.usda, cook report out/cook.json"

test: install chromium
	$(PY) -m pytest -q

# The editor's browser tests drive Debian's chromium (Playwright through executable_path:
# nothing downloaded at run time).
chromium:
	@command -v chromium >/dev/null || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; \
	  else sudo apt-get update && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; fi; }

lint: install
	$(VENV)/bin/ruff check .
	$(PY) tools/check_redefinitions.py hairgraph nodes benchmarks tools tests

bench: install
	$(PY) benchmarks/usd_io.py

clean:
	rm -rf out pipelines/.hairgraph .pytest_cache
