"""Steps 1 and 2 of ``--base auto``: whether any base can serve the task (the smallest ball
about a shoulder standing by the rule), then the grid search ranked by comfort and tried by IK."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.core.errors import InputError
from tacit.features.constraints.base import JudgeConfig
from tacit.reconstruction.placement.attitude import keys_of
from tacit.reconstruction.placement.plan import BasePlan, PlacementConfig, Support, base_pose
from tacit.reconstruction.placement.supports import (
    Places,
    lowered,
    path_points,
    places_of,
    support_of,
)
from tacit.reconstruction.placement.trial import rotations_followed, try_by_ik

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.constraints.knots import Aims
    from tacit.features.spec import TaskSpec
    from tacit.perception.world import World
    from tacit.reconstruction.collision.rows import CollisionSettings
    from tacit.robots.reach import Reach
    from tacit.robots.registry import Robot


# ----- 1. can any base serve? ----------------------------------------------------------------
def _enclosing(
    points: np.ndarray,
    tol: np.ndarray,
    shoulder: np.ndarray,
    support: Support | None,
    z_range: tuple[float, float],
) -> tuple[float, np.ndarray]:
    """The smallest ``r`` [m] such that a base standing by the rule has every point within
    ``r + tol`` of its shoulder (``shoulder`` (3,): its offset in the base frame, on the base's
    z axis up to a small horizontal part that yaw turns and is ignored here); and that base's
    (x, y, z)."""
    from scipy.optimize import minimize

    h = float(shoulder[2])
    centre = points.mean(axis=0)

    def z_of(v):
        return float(support.height(v[0], v[1])) if support is not None else v[2]

    def distances(v):
        s = np.array([v[0], v[1], z_of(v) + h])
        return np.linalg.norm(points - s, axis=1) - tol

    z0 = float(np.clip(centre[2] - h, *z_range))
    x0 = np.array([centre[0], centre[1], z0, float(distances([*centre[:2], z0]).max())])
    bounds = [(None, None), (None, None), z_range if support is None else (None, None),
              (0.0, None)]  # fmt: skip
    sol = minimize(
        lambda v: v[3],
        x0,
        jac=lambda v: np.array([0.0, 0.0, 0.0, 1.0]),
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": lambda v: v[3] - distances(v)}],
        options={"maxiter": 200, "ftol": 1e-9},
    )
    v = sol.x
    return float(distances(v).max()), np.array([v[0], v[1], z_of(v)])


def _no_base_serves(
    places: Places, reach: Reach, support, z_range, limit: float, robot: Robot, rule: str
) -> InputError:
    """The error naming the constraint whose places widen the smallest ball the most."""
    radius, _ = _enclosing(places.points, places.tolerance, reach.shoulder, support, z_range)
    owners = list(dict.fromkeys(places.owner))
    shrink = {}
    for o in owners:
        keep = places.owner != o
        if keep.sum() == 0:
            shrink[o] = radius
            continue
        without, _ = _enclosing(
            places.points[keep], places.tolerance[keep], reach.shoulder, support, z_range
        )
        shrink[o] = radius - without
    ranked = sorted(owners, key=lambda o: -shrink[o])
    first = ranked[0]
    others = [o for o in ranked[1:] if shrink[o] > 1e-3]
    also = f" (also limiting: {', '.join(others)})" if others else ""
    return InputError(
        f"constraint {first} ({places.kinds[first]}) cannot be held: no base placement of "
        f"{robot.name} ({rule}) reaches it and the rest of the task: the task needs "
        f"{radius:.3g} m from the shoulder, the arm reaches {reach.radius:.3g} m "
        f"({limit:.3g} m with the margin kept); without {first} it needs "
        f"{max(radius - shrink[first], 0.0):.3g} m{also}",
        "<spec>",
    )


# ----- 2. the search -------------------------------------------------------------------------
def plan_base(
    spec: TaskSpec,
    robot: Robot,
    guide: Trajectory,
    surfaces: Any,
    aims: Aims,
    judge: JudgeConfig,
    config: PlacementConfig | None = None,
    ik_seed: int = 0,
    world: World | None = None,
    collisions: CollisionSettings | None = None,
    carried: tuple[str, np.ndarray] | None = None,
) -> BasePlan:
    """Choose the base for ``spec`` on ``robot`` (see the module rule and steps 1-2).

    guide: the demonstrated path (the smoothed demonstration in spec time, or the spec's anchor
    path); surfaces: the scene's (``surfaces.json`` entries or ``perception.surfaces.Surface``),
    or None; world: the scene's obstacles (None: none), which the IK trial keeps the arm's
    spheres clear of as the collision rows will (``collisions``' margins; ``carried``: the
    ``--object``), together with the plane each candidate stands on. Raises ``InputError`` when
    no base can serve the task, naming the constraint that limits it."""
    from tacit.reconstruction.collision.rows import CollisionSettings
    from tacit.reconstruction.placement.clearance import TrialWorld
    from tacit.robots.reach import reach_of

    config = config or PlacementConfig()
    start = time.perf_counter()
    reach = reach_of(robot)
    places = places_of(spec, aims, judge)
    path = path_points(guide, config.path_rate)
    everything = np.concatenate([places.points, path])
    support = support_of(spec, surfaces, everything, config, level=True)
    lowest = float(everything[:, 2].min())
    z_range = (lowest - reach.radius, lowest)
    grasp = float(np.linalg.norm(robot.grasp.translation))
    limit = config.reach_margin * reach.radius + grasp
    clearance = min(config.clearance, 0.25 * reach.radius)
    rule = (
        f"standing on {support.what}"
        if support is not None
        else f"at or below the demonstration's lowest point z = {lowest:.3g} m"
    )

    radius, _ = _enclosing(places.points, places.tolerance, reach.shoulder, support, z_range)
    if radius > limit:
        raise _no_base_serves(places, reach, support, z_range, limit, robot, rule)

    candidates = _grid(places, path, reach, support, z_range, limit, clearance, config)
    if not candidates:
        owner = _farthest_owner(places, reach, support, z_range)
        raise InputError(
            f"constraint {owner} ({places.kinds[owner]}) cannot be held: no base placement of "
            f"{robot.name} ({rule}) stands {clearance:.3g} m clear of the demonstrated path "
            f"and reaches it and the rest of the task within {limit:.3g} m of the shoulder",
            "<spec>",
        )
    candidates = _spread(candidates, config.spacing)
    keys = keys_of(spec, robot, guide, aims, judge, config)
    trial_world = TrialWorld.of(robot, spec, world, collisions or CollisionSettings(), carried)

    def lower(candidate: np.ndarray, by: float) -> np.ndarray | None:
        """The candidate ``by`` [m] lower on the guessed level, None where a place would be
        out of reach from there or the rule's range ends."""
        out = np.array(candidate, float)
        out[2] -= by
        shoulder = reach.shoulder_in_world(base_pose(*out).homogeneous)
        d = np.linalg.norm(places.points - shoulder, axis=1) - places.tolerance
        return out if out[2] >= z_range[0] and d.max() <= limit else None

    guess, trial, tried, failed = try_by_ik(
        robot, keys, candidates, config, ik_seed, trial_world,
        lower if support is not None and support.guessed else None, aims.margin,
    )  # fmt: skip
    if guess is None:
        kinds = {**places.kinds}
        owner = max(failed, key=lambda o: failed[o])
        others = sorted(o for o in failed if o != owner)
        also = f" (also out of reach from some: {', '.join(others)})" if others else ""
        raise InputError(
            f"constraint {owner} ({kinds.get(owner, owner)}) cannot be held: from none of the "
            f"{tried} base placements of {robot.name} tried ({rule}, every place within "
            f"{limit:.3g} m of the shoulder) can the arm reach it with the pose it needs "
            f"(first out of reach from {failed[owner]} of them){also}",
            "<spec>",
        )
    if support is not None and support.guessed and guess[2] < support.point[2] - 1e-9:
        support = lowered(support, float(guess[2]))
    return BasePlan(
        guess=guess,
        support=support,
        z_min=z_range[0],
        z_max=z_range[1],
        clear_points=everything[:, :2].copy(),
        clearance=clearance,
        reach=reach,
        limit=limit,
        optimise=config.optimise,
        search_time=time.perf_counter() - start,
        tried=tried,
        q_start=trial.q_start,
        followed=rotations_followed(robot, guess, keys, trial),
        followed_q=trial.q_path,
        optimise_yaw=config.optimise_yaw,
        trial_clearance=trial.clearance,
        trial_edge=trial.edge if trial.follows else None,
    )


def _farthest_owner(places: Places, reach: Reach, support, z_range) -> str:
    _, base = _enclosing(places.points, places.tolerance, reach.shoulder, support, z_range)
    s = base + np.array([0.0, 0.0, reach.height])
    d = np.linalg.norm(places.points - s, axis=1) - places.tolerance
    return str(places.owner[int(np.argmax(d))])


def _grid(
    places: Places,
    path: np.ndarray,
    reach: Reach,
    support: Support | None,
    z_range: tuple[float, float],
    limit: float,
    clearance: float,
    config: PlacementConfig,
) -> list[np.ndarray]:
    """Candidate bases (x, y, z, yaw), best first: standing by the rule, facing the task's
    centre, every place within ``limit`` of the shoulder, clear of the path."""
    centre = places.points.mean(axis=0)
    span = reach.radius * config.reach_margin + float(
        np.linalg.norm(places.points[:, :2] - centre[:2], axis=1).max()
    )
    axis = np.linspace(-span, span, config.grid)
    gx, gy = np.meshgrid(centre[0] + axis, centre[1] + axis, indexing="ij")
    x, y = gx.ravel(), gy.ravel()
    h = reach.height
    if support is not None:
        z = support.height(x, y)
    else:  # the shoulder level with the places' middle height, within the rule's range
        z = np.full_like(x, float(np.clip(centre[2] - h, *z_range)))
    yaw = np.arctan2(centre[1] - y, centre[0] - x)
    # the shoulder, its small horizontal offset turned by the yaw
    off = reach.shoulder[:2]
    sx = x + np.cos(yaw) * off[0] - np.sin(yaw) * off[1]
    sy = y + np.sin(yaw) * off[0] + np.cos(yaw) * off[1]
    shoulder = np.stack([sx, sy, z + h], axis=1)  # (G, 3)
    d = np.linalg.norm(places.points[None] - shoulder[:, None], axis=2)  # (G, M)
    ok = (d - places.tolerance).max(axis=1) <= limit
    xy = np.concatenate([places.points[:, :2], path[:, :2]])
    clear = np.linalg.norm(xy[None] - np.stack([x, y], 1)[:, None], axis=2).min(axis=1)
    ok &= clear >= clearance
    if not ok.any():
        return []
    dp = np.linalg.norm(path[None] - shoulder[:, None], axis=2) if len(path) else d
    every = np.concatenate([d, dp], axis=1) / reach.radius
    cost = np.mean((every - config.comfort) ** 2, axis=1)
    order = [int(i) for i in np.argsort(np.where(ok, cost, np.inf)) if ok[i]]
    return [np.array([x[i], y[i], z[i], yaw[i]]) for i in order]


def _spread(candidates: list[np.ndarray], spacing: float) -> list[np.ndarray]:
    """The candidates (best first) reordered so that each is at least ``spacing`` [m] from every
    better one kept (greedily, in their order), then the rest in their order. The grid's best
    are neighbours, and a base from which the arm cannot follow the task usually has neighbours
    from which it cannot either: trying them in grid order can spend the whole budget of
    candidates on one spot."""
    kept: list[np.ndarray] = []
    rest: list[np.ndarray] = []
    for c in candidates:
        near = any(np.hypot(*(c[:2] - k[:2])) < spacing for k in kept)
        (rest if near else kept).append(c)
    return kept + rest
