"""Point cloud files: read into a NumPy array of finite points, with the sensor position when
the file records one (an organised PCD's ``VIEWPOINT``)."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.perception.surfaces.ply import read_ply_points

# suffixes open3d.io.read_point_cloud understands
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts")


def read_cloud(path: str | os.PathLike) -> tuple[np.ndarray, tuple[float, float, float] | None]:
    """Read a point cloud file: ((N, 3) finite points [m], sensor position or None).

    A PLY of the common layouts is read with NumPy (``ply.read_ply_points``), every other file
    with Open3D. The sensor position comes from an organised PCD's ``VIEWPOINT`` header (an
    organised cloud comes straight from a depth sensor; PCL stores the sensor pose there, the
    origin by default). Open3D prints a warning and returns an empty cloud for a file it cannot
    parse: that, a missing file and a cloud without finite points are ``InputError``s naming
    the file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("scene file not found", str(path))
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InputError(
            f"unsupported scene file type {suffix or '(none)'}: expected a point cloud "
            f"({', '.join(CLOUD_SUFFIXES)}) or a surfaces .json",
            str(path),
        )
    points = read_ply_points(path) if suffix == ".ply" else None
    if points is None:
        points = _read_with_open3d(path)
    if len(points) == 0:
        raise InputError(
            f"not a readable {suffix[1:].upper()} point cloud, or it holds no points", str(path)
        )
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        raise InputError("the point cloud holds no finite points", str(path))
    viewpoint = _pcd_viewpoint(path) if suffix == ".pcd" else None
    return points, viewpoint


def _read_with_open3d(path: Path) -> np.ndarray:
    """(N, 3) points of any cloud file Open3D reads (empty when it cannot parse it)."""
    import open3d as o3d

    previous = o3d.utility.get_verbosity_level()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    try:
        with _quiet_stderr():  # the PLY reader prints its complaints from C
            cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False)
    except (RuntimeError, ValueError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read point cloud ({err})", str(path)) from err
    finally:
        o3d.utility.set_verbosity_level(previous)
    return np.asarray(cloud.points, dtype=float)


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence file descriptor 2 (C libraries' own messages) for the duration of the block."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _pcd_viewpoint(path: Path) -> tuple[float, float, float] | None:
    """The VIEWPOINT translation of an organised PCD (HEIGHT > 1), else None."""
    header: dict[str, list[str]] = {}
    try:
        with open(path, "rb") as handle:
            for _ in range(20):
                line = handle.readline().decode("ascii", errors="replace").strip()
                if not line or line.startswith("#"):
                    continue
                key, *values = line.split()
                header[key.upper()] = values
                if key.upper() == "DATA":
                    break
        height = int(header.get("HEIGHT", ["1"])[0])
        viewpoint = [float(v) for v in header.get("VIEWPOINT", ["0", "0", "0"])[:3]]
    except (OSError, ValueError, IndexError):
        return None
    return tuple(viewpoint) if height > 1 else None  # type: ignore[return-value]
