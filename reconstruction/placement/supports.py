"""The places the task holds the object to, the demonstrated path, and the plane the base
stands on (the rule's "standing on the lowest support surface known")."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.features.constraints.base import JudgeConfig
from tacit.reconstruction.feasibility import owned_demands
from tacit.reconstruction.placement.plan import PlacementConfig, Support

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.constraints.knots import Aims
    from tacit.features.spec import TaskSpec


@dataclass(frozen=True)
class Places:
    """Every place the task holds the object to (the positions the demands of the constraints
    and the anchors fix, ``Demand.pins``), flat: one row per point with its tolerance and
    owner; ``kinds``: each owner's kind."""

    points: np.ndarray  # (M, 3) [m]
    tolerance: np.ndarray  # (M,) [m]
    owner: np.ndarray  # (M,) constraint ids
    kinds: dict[str, str]


def places_of(spec: TaskSpec, aims: Aims, judge: JudgeConfig) -> Places:
    """The task's :class:`Places` at the judge's tolerances (the anchors' at ``aims``')."""
    points, tol, owner, kinds = [], [], [], {}
    for o in owned_demands(spec, aims, judge):
        pins = o.demand.pins(o.id)
        for p in pins:
            points.append(p.point)
            tol.append(p.tolerance)
            owner.append(p.owner)
        if pins:
            kinds[o.id] = o.kind
    return Places(np.asarray(points, float), np.asarray(tol), np.asarray(owner), kinds)


def _planes(spec: TaskSpec, surfaces: Any) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(normal, point, what) of every plane known: the spec's surface contacts, the scene's."""
    out = []
    for c in spec.constraints:
        plane = getattr(c, "plane", None)
        if plane is not None:
            out.append((np.asarray(plane.normal), np.asarray(plane.point), f"{c.id}'s plane"))
    for i, s in enumerate(surfaces or []):
        get = s.get if isinstance(s, dict) else lambda k, s=s: getattr(s, k)
        sid = get("id") or f"surface {i}"
        out.append((np.asarray(get("normal"), float), np.asarray(get("point"), float),
                    f"surface {sid} of the scene"))  # fmt: skip
    return out


def support_of(
    spec: TaskSpec,
    surfaces: Any,
    points: np.ndarray,
    config: PlacementConfig,
    level: bool = False,
) -> Support | None:
    """The lowest support surface known below ``points`` (M, 3) [m] (see the package rule),
    never lower than that surface lies under the task (``Support.floor``). Without one: with
    ``level``, the level of the lowest point (the object rests on or passes over whatever it
    touches there), else None. That level is a guess (``Support.guessed``): the search lowers
    it where the arm holding the object there reaches below it (:func:`lowered`)."""
    lowest = float(points[:, 2].min())
    centre = points.mean(axis=0)
    best = None
    for normal, point, what in _planes(spec, surfaces):
        n = normal / np.linalg.norm(normal)
        if n[2] < math.cos(config.support_tilt):  # facing up, near level
            continue
        support = Support(n, point, what)
        at = float(support.height(centre[0], centre[1]))
        if at <= lowest + config.support_slack and (best is None or at < best[0]):
            under = support.height(points[:, 0], points[:, 1])  # the plane under the task
            best = (at, replace(support, floor=float(np.min(under))))
    if best is not None:
        return best[1]
    if not level:
        return None
    return Support(
        np.array([0.0, 0.0, 1.0]),
        np.array([float(centre[0]), float(centre[1]), lowest]),
        f"the level of the demonstration's lowest point (z = {lowest:.3g} m; no surface "
        "known, --scene gives the table itself)",
        guessed=True,
    )


def lowered(support: Support, z: float) -> Support:
    """The guessed level ``support`` lowered to ``z`` [m], saying so."""
    lowest = float(support.point[2])
    return replace(
        support,
        point=np.array([support.point[0], support.point[1], z]),
        what=f"a level {lowest - z:.3g} m below the demonstration's lowest point (z = "
        f"{lowest:.3g} m), under the arm as the IK trial held the task (no surface known, "
        "--scene gives the table itself)",
    )


def path_points(guide: Trajectory, rate: float) -> np.ndarray:
    """Positions (M, 3) [m] of the guide (the demonstration, or the spec's anchor path) at
    ``rate`` [Hz], its valid samples."""
    t = np.arange(guide.t[0], guide.t[-1] + 1e-9, 1.0 / rate)
    position, _ = guide.sample(t)
    return position[np.all(np.isfinite(position), axis=1)]
