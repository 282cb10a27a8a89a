"""The ``tacit.*`` namespace as a folder tree, for tools that read sources from disk.

The stages keep their folders at the repository's top and setup.py maps them into ``tacit``
(``tacit.core`` is ``core/``, ...). Tools that walk a package's folder (mkdocstrings for the API
reference, import-linter for the layering) look for ``tacit/core``; :func:`namespace_tree` lays
out ``tacit/`` with links to ``tacit/``'s own modules and to each stage folder. As an MkDocs hook
(``mkdocs.yml``), it builds ``build/namespace/tacit`` before the pages are rendered.
"""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("core", "perception", "features", "reconstruction", "robots")


def namespace_tree(dest: Path, root: Path = ROOT) -> Path:
    """``dest/tacit`` as the installed namespace sees it; returns ``dest`` (a search path)."""
    tree = Path(dest) / "tacit"
    tree.mkdir(parents=True, exist_ok=True)
    # __init__.py is a copy: a link would make the package's folder resolve to tacit/ itself
    init = (root / "tacit" / "__init__.py").read_text(encoding="utf-8")
    target = tree / "__init__.py"
    if target.is_symlink() or not target.is_file() or target.read_text(encoding="utf-8") != init:
        target.unlink(missing_ok=True)
        target.write_text(init, encoding="utf-8")
    skip = {"__pycache__", "__init__.py"}
    links = {p.name: p for p in (root / "tacit").iterdir() if p.name not in skip}
    links.update({stage: root / stage for stage in STAGES})
    for name, source in links.items():
        link = tree / name
        if link.is_symlink() and Path(os.readlink(link)) == source:
            continue
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(source, target_is_directory=source.is_dir())
    return Path(dest)


def on_config(config, **kwargs):
    """MkDocs hook: the tree under ``build/namespace`` (mkdocstrings' search path)."""
    namespace_tree(ROOT / "build" / "namespace")
    return config
