# Two commands on a fresh clone: `make test` and `make demo`.
# Both create .venv, install the package (editable, with test extras) and the one system
# library Open3D needs (libusb-1.0-0), then run. A second run reuses the environment.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test demo lint bench docs clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	@echo "tacit: installing Python dependencies into $(VENV) ..."
	@$(PY) -m pip install -q --upgrade pip >/dev/null
	@$(PY) -m pip install -q -e '.[test]'
	@$(PY) -c "import open3d" 2>/dev/null || sh scripts/install-system-deps.sh
	@$(PY) -c "import open3d" || { echo "tacit: open3d still cannot load (see above)"; exit 1; }
	@touch $(STAMP)

test: $(STAMP)
	$(PY) -m ruff check .
	$(VENV)/bin/pytest -q
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

demo: $(STAMP)
	$(VENV)/bin/tacit demo --out out/demo

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

bench: $(STAMP)
	@for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) out site build .pytest_cache
