"""Where a URDF's meshes are: example-robot-data's robots folder, and ``package://`` and
``file://`` URIs resolved the way ROS tools resolve them (a folder named after the package, or
whose ``package.xml`` names it, above the URDF; ``ROS_PACKAGE_PATH``; ``AMENT_PREFIX_PATH``;
example-robot-data's share prefix)."""

from __future__ import annotations

import importlib.metadata
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from tacit.core.errors import InputError

_ROBOTS_SUBDIR = Path("share") / "example-robot-data" / "robots"


def robots_dir() -> Path:
    """The example-robot-data ``robots`` folder (``<prefix>/share/example-robot-data/robots``)."""
    candidates: list[Path] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        candidates.append(Path(dist.locate_file("cmeel.prefix")) / _ROBOTS_SUBDIR)
    except importlib.metadata.PackageNotFoundError:
        pass
    candidates += [Path(p) / "cmeel.prefix" / _ROBOTS_SUBDIR for p in sys.path if p]
    candidates.append(Path(pin.__file__).resolve().parents[4] / _ROBOTS_SUBDIR)
    for path in candidates:
        if path.is_dir():
            return path
    raise InputError(
        "example-robot-data is not installed (looked for cmeel.prefix/share/example-robot-data/"
        "robots beside site-packages); install it with `pip install example-robot-data`",
        "robot",
    )


def package_roots(name: str, urdf: Path) -> list[Path]:
    """Candidate folders of ROS package ``name`` for a URDF at ``urdf``, in search order.

    As ROS tools look for them: a folder above the URDF named ``name`` (or whose
    ``package.xml`` says ``<name>name</name>``); ``ROS_PACKAGE_PATH`` entries (the entry itself
    when so named, else ``entry/name``); ``AMENT_PREFIX_PATH`` prefixes (``prefix/share/name``);
    example-robot-data's share prefix (``<prefix>/share/name``, and its ``robots/name``).
    Only existing folders are returned.
    """
    found: list[Path] = []
    for parent in urdf.parents:
        if parent.name == name or _package_xml_name(parent) == name:
            found.append(parent)
    for entry in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        root = Path(entry).expanduser()
        found += [root] if root.name == name else [root / name]
    for entry in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        found.append(Path(entry).expanduser() / "share" / name)
    try:
        robots = robots_dir()
    except InputError:  # example-robot-data absent: the other places may still have it
        pass
    else:
        found += [robots.parents[1] / name, robots / name]
    unique: list[Path] = []
    for path in found:
        if path.is_dir() and path not in unique:
            unique.append(path)
    return unique


def _package_xml_name(folder: Path) -> str | None:
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        return (ET.parse(manifest).getroot().findtext("name") or "").strip() or None
    except (ET.ParseError, OSError):
        return None


def resolve_mesh(uri: str, urdf: Path) -> tuple[Path | None, str]:
    """The file a URDF mesh ``filename`` names, or ``None`` and why it cannot be found.

    ``package://NAME/rest``: ``rest`` in the first of :func:`package_roots` that has it;
    ``file://path`` and plain paths: absolute, or relative to the URDF's folder.
    """
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        roots = package_roots(name, urdf)
        for root in roots:
            if (root / rest).is_file():
                return Path(os.path.abspath(root / rest)), ""
        if not roots:
            return None, (
                f"mesh {uri}: package '{name}' not found (looked above the URDF, in "
                "ROS_PACKAGE_PATH, AMENT_PREFIX_PATH and example-robot-data's share folder)"
            )
        return None, f"mesh {uri}: no file '{rest}' in package '{name}' ({roots[0]})"
    path = Path(uri[len("file://") :] if uri.startswith("file://") else uri).expanduser()
    if not path.is_absolute():
        path = urdf.parent / path
    if path.is_file():
        return Path(os.path.abspath(path)), ""
    return None, f"mesh {uri}: file not found ({path})"


def _resolve_meshes(xml: str, urdf: Path) -> tuple[str, tuple[str, ...]]:
    """The URDF with every mesh ``filename`` made an absolute path, and one reason per mesh
    that cannot be found (those keep their original ``filename``)."""
    root = ET.fromstring(xml)
    missing: list[str] = []
    changed = False
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        if not uri:
            continue
        path, reason = resolve_mesh(uri, urdf)
        if path is None:
            if reason not in missing:
                missing.append(reason)
        elif str(path) != uri:
            mesh.set("filename", str(path))
            changed = True
    return (ET.tostring(root, encoding="unicode") if changed else xml), tuple(missing)
