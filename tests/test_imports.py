"""The layering, held by import-linter's contracts (pyproject.toml, [tool.importlinter]) on every
import of every module, function-local ones included."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("tacit", "core", "perception", "features", "reconstruction", "robots")


def namespace_tree(dest: Path, root: Path = ROOT) -> Path:
    """The tacit.* tree import-linter walks (scripts/mkdocs_namespace.py)."""
    spec = importlib.util.spec_from_file_location("namespace", ROOT / "scripts/mkdocs_namespace.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.namespace_tree(dest, root=root)


def lint_imports(tree: Path, cwd: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.skip("import-linter is not installed (pip install -e '.[test]')")
    return subprocess.run(
        [str(exe), str(ROOT / "pyproject.toml"), "--no-cache"],
        cwd=cwd, env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def test_the_import_contracts_are_kept(tmp_path):
    done = lint_imports(namespace_tree(tmp_path / "namespace"), tmp_path)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert "0 broken" in done.stdout


def lint_with_import(tmp_path: Path, module: str, target: str) -> subprocess.CompletedProcess:
    """import-linter on a copy of the repository where ``module`` (a path under it) gains a
    function-local ``import`` line of ``target``."""
    fake = tmp_path / "repo"
    for name in STAGES:
        shutil.copytree(ROOT / name, fake / name, ignore=shutil.ignore_patterns("__pycache__"))
    with open(fake / module, "a", encoding="utf-8") as f:
        f.write(f"\n\ndef _bad():\n    {target}  # noqa\n")
    return lint_imports(namespace_tree(tmp_path / "namespace", root=fake), tmp_path)


def test_a_broken_layer_is_caught(tmp_path):
    """The check can fail: core importing a stage, even inside a function, breaks the layers."""
    done = lint_with_import(tmp_path, "core/errors.py", "from tacit.reconstruction import metrics")
    assert done.returncode == 1
    assert "tacit.core.errors -> tacit.reconstruction.metrics" in done.stdout


def test_an_import_circle_is_caught(tmp_path):
    """The check can fail: the feature type importing the file reader that imports it back."""
    done = lint_with_import(
        tmp_path, "features/feature.py", "from tacit.features.io import FeatureSet"
    )
    assert done.returncode == 1
    assert "no import circles among siblings BROKEN" in done.stdout
    assert "No cycles are allowed in tacit.features" in done.stdout
