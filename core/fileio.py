"""Atomic file output: a command that fails writes nothing half-finished."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """Open a temporary file beside ``path``; rename it over ``path`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual permissions
    try:
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


@contextmanager
def staged_folder(out_dir: str | os.PathLike) -> Iterator[Path]:
    """A hidden temporary folder inside ``out_dir`` to write a set of outputs into.

    When the block succeeds, every entry of it is moved into ``out_dir`` (replacing what was
    there) and the temporary folder is removed; when it raises, the temporary folder is removed
    and so is every folder the call created: a failure leaves ``out_dir`` as it was, never a
    partial set of outputs. Yields the temporary folder (an absolute path).
    """
    out = Path(out_dir).absolute()
    created = [p for p in (out, *out.parents) if not p.exists()]
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".partial-", dir=out))
    try:
        yield stage
        for entry in sorted(stage.iterdir()):
            target = out / entry.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(entry, target)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        for folder in created:  # innermost first; only folders left empty
            try:
                folder.rmdir()
            except OSError:
                break
        raise
    stage.rmdir()


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as indented UTF-8 JSON, atomically."""
    with atomic_open(path, "w", encoding="utf-8") as handle:
        json.dump(data, handle, indent=2)
        handle.write("\n")


def read_text(path: str | os.PathLike) -> str:
    """A UTF-8 text file; a missing or unreadable file is an ``InputError`` naming it."""
    from tacit.core.errors import InputError

    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise InputError("file not found", str(path)) from err
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read file ({err})", str(path)) from err


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file; a missing or malformed file is an ``InputError`` naming it."""
    from tacit.core.errors import InputError

    path = Path(path)
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"not valid JSON: {err.msg}", f"{path}:{err.lineno}") from err


def parse_yaml(text: str, where: str) -> Any:
    """YAML ``text`` as Python values (PyYAML's safe loader: no arbitrary objects); a syntax
    error is an ``InputError`` naming ``where``, the line and the column."""
    import yaml

    from tacit.core.errors import InputError

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f"{where}:{mark.line + 1}:{mark.column + 1}" if mark else where
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise InputError(f"not valid YAML: {problem}", at) from err


def read_yaml(path: str | os.PathLike) -> Any:
    """Read a YAML file; a missing, unreadable or malformed file is an ``InputError`` naming it
    (with line and column for a syntax error)."""
    return parse_yaml(read_text(path), str(path))


def cache_folder(name: str) -> Path | None:
    """``$XDG_CACHE_HOME/tacit/NAME`` (``~/.cache`` without it), where what is costly to make
    once per machine is kept (sphere sets, decimated meshes); None when ``TACIT_CACHE=off``."""
    if os.environ.get("TACIT_CACHE", "").lower() == "off":
        return None
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "tacit" / name
