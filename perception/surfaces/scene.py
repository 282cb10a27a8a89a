"""The scene loader and the ``surfaces.json`` file: surfaces from a point cloud (extracted) or
from a surfaces / features JSON (read), written atomically."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import read_json, write_json
from tacit.perception.surfaces.clouds import read_cloud
from tacit.perception.surfaces.extraction import extract_surfaces
from tacit.perception.surfaces.facing import face_demo
from tacit.perception.surfaces.model import (
    SURFACES_FORMAT,
    SURFACES_VERSION,
    Surface,
    SurfaceConfig,
)


def read_surfaces(path: str | os.PathLike) -> list[Surface]:
    """Surfaces from a ``surfaces.json`` (``tacit.surfaces``) or a features file's ``surfaces``."""
    data = read_json(path)
    where = str(path)
    if not isinstance(data, dict):
        raise InputError('expected a JSON object with "format" and "surfaces"', where)
    fmt = data.get("format")
    if fmt not in (SURFACES_FORMAT, "tacit.features"):
        raise InputError(
            f'format: expected "{SURFACES_FORMAT}" (or "tacit.features"), got {fmt!r}', where
        )
    if fmt == SURFACES_FORMAT and data.get("version") != SURFACES_VERSION:
        raise InputError(
            f"version: expected {SURFACES_VERSION}, got {data.get('version')!r}", where
        )
    items = data.get("surfaces")
    if not isinstance(items, list):
        raise InputError("surfaces: expected a list of surfaces", where)
    surfaces = [Surface.from_dict(item, f"{where}: surfaces[{k}]") for k, item in enumerate(items)]
    ids = [s.id for s in surfaces]
    if len(set(ids)) != len(ids):
        raise InputError("surfaces: ids are not unique", where)
    return surfaces


def write_surfaces(
    path: str | os.PathLike,
    surfaces: Sequence[Surface],
    source: str | None = None,
    config: SurfaceConfig | None = None,
) -> None:
    """Write a ``tacit.surfaces`` file atomically."""
    data: dict[str, Any] = {"format": SURFACES_FORMAT, "version": SURFACES_VERSION}
    if source is not None:
        data["source"] = source
    if config is not None:
        data["parameters"] = config.to_dict()
    data["surfaces"] = [s.to_dict() for s in surfaces]
    write_json(path, data)


def load_scene(
    path: str | os.PathLike, config: SurfaceConfig | None = None, demo: np.ndarray | None = None
) -> list[Surface]:
    """Surfaces of a scene file: a point cloud (extracted) or a surfaces / features JSON (read).

    A PCD's sensor viewpoint is used for normal orientation unless ``config.viewpoint`` is set;
    with ``demo`` positions (M, 3) [m] every normal, read or extracted, faces the demonstration.
    Every problem with the file is an ``InputError`` that names it.
    """
    path = Path(path)
    if path.suffix.lower() == ".json":
        return face_demo(read_surfaces(path), demo)
    config = config or SurfaceConfig()
    points, viewpoint = read_cloud(path)
    if config.viewpoint is None and viewpoint is not None:
        config = replace(config, viewpoint=viewpoint)
    return extract_surfaces(points, config, demo)
