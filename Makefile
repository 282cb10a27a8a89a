# Two commands on a fresh clone: `make test` and `make demo`.
# Both create .venv, install the package (editable, with test extras) and the system
# packages (libusb-1.0-0 for Open3D, chromium-driver for the browser tests), then run.
# A second run reuses the environment.
# `make test` runs the whole suite, the slow end-to-end tests included, in parallel.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test demo lint bench docs clean

setup: $(STAMP)

# uv (from PyPI, into the venv) installs in a fraction of pip's time and keeps a shared cache;
# pip does it when uv cannot be had. --native-tls: the system's certificates, as pip uses them.
$(STAMP): pyproject.toml setup.py
	@test -x $(PY) || python3 -m venv $(VENV)
	@echo "tacit: installing Python dependencies into $(VENV) ..."
	@if $(PY) -m pip install -q uv >/dev/null 2>&1; then \
		$(VENV)/bin/uv pip install -q --native-tls --python $(PY) -e '.[test]'; \
	else \
		$(PY) -m pip install -q -e '.[test]'; \
	fi
	@sh scripts/install-system-deps.sh
	@$(PY) -c "import open3d" || { echo "tacit: open3d still cannot load (see above)"; exit 1; }
	@touch $(STAMP)

# the tests run on every core (pytest-xdist; -n auto), each test module's fixtures once per worker;
# worksteal: a worker that runs out of tests takes some of another's (the long ones come last)
test: $(STAMP)
	$(PY) -m ruff check .
	$(VENV)/bin/pytest -q -n auto --dist worksteal
	@$(NAMESPACE)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

# mkdocstrings reads the tacit.* tree (scripts/mkdocs_namespace.py) before the MkDocs hook that
# lays it out has run: on a fresh clone the first build found no tacit.features. Lay it out first.
NAMESPACE = $(PY) -c 'import sys; sys.path.insert(0, "scripts"); import mkdocs_namespace as m; \
	m.namespace_tree(m.ROOT / "build" / "namespace")'

docs: $(STAMP)
	@$(NAMESPACE)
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
