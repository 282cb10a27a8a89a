"""Which side of a surface is free: the side the demonstration moves on.

A demonstration happens in free space, so a surface's normal is turned towards the side the
object moves over, whatever the cloud or the sensor suggested (``demo_side``, ``face_demo``).
Works on ``Surface`` objects and on surfaces-format dicts alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

FACING_MARGIN = 0.05  # [m] demo samples this far outside a surface's extent still vote
FACING_DEADBAND = 0.001  # [m] samples this close to the plane do not vote


def demo_side(surface: Any, points: np.ndarray) -> int:
    """+1 when ``points`` (N, 3) [m] lie mostly on the side ``surface``'s normal points to,
    -1 when mostly behind it, 0 when they do not say (none over the extent).

    Only samples over the surface (inside its extent grown by ``FACING_MARGIN``; a surface
    without an extent counts all) and off the plane by more than ``FACING_DEADBAND`` vote; the
    majority decides. A demonstration happens in the free space, so where the object moves over
    a surface is its free side, whatever the cloud or the sensor suggested (a table that is not
    level in the robot's frame, a wall, a board seen from behind).
    """
    get = surface.get if isinstance(surface, dict) else lambda k, d=None: getattr(surface, k, d)
    normal = np.asarray(get("normal"), float).reshape(3)
    point = np.asarray(get("point"), float).reshape(3)
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    rel = points - point
    over = np.ones(len(points), bool)
    axes, extent = get("axes"), get("extent")
    if axes is not None and extent is not None:
        uv = rel @ np.asarray(axes, float).reshape(2, 3).T
        ext = np.asarray(extent, float).reshape(2, 2)
        over = np.all((uv >= ext[:, 0] - FACING_MARGIN) & (uv <= ext[:, 1] + FACING_MARGIN), 1)
    d = rel[over] @ normal
    above = int(np.count_nonzero(d > FACING_DEADBAND))
    below = int(np.count_nonzero(d < -FACING_DEADBAND))
    return 0 if above == below else (1 if above > below else -1)


def face_demo(surfaces: Sequence[Any], points: np.ndarray | None) -> list[Any]:
    """Every surface turned so that its free side is the side the demonstration is on.

    ``surfaces``: ``Surface`` objects or surfaces-format dicts (returned as the same type, a
    dict's other keys kept); ``points`` (N, 3) [m] the demo's positions (None: unchanged).
    Surfaces inferred from the motion itself (``inferred`` true) already face it: kept as they are.
    """
    if points is None:
        return list(surfaces)
    out = []
    for surface in surfaces:
        inferred = (
            surface.get("inferred", False)
            if isinstance(surface, dict)
            else getattr(surface, "inferred", False)
        )
        if inferred or demo_side(surface, points) >= 0:
            out.append(surface)
        elif not isinstance(surface, dict):  # a Surface
            out.append(surface.flipped())
        else:
            doc = dict(surface)
            doc["normal"] = [-float(v) for v in surface["normal"]]
            if surface.get("axes") is not None:
                a, b = (np.asarray(v, float) for v in surface["axes"])
                doc["axes"] = [a.tolist(), (-b).tolist()]
                if surface.get("extent") is not None:
                    (u0, u1), (v0, v1) = surface["extent"]
                    doc["extent"] = [[u0, u1], [-v1, -v0]]
            out.append(doc)
    return out
