"""Where the robot stands: a base given by the user, or one chosen for the task (``--base auto``).

A demonstration recorded elsewhere (another robot's base frame, a motion-capture room) is not in
the default world, where the base is at the origin and the task in front of it. ``--base
x,y,z,qx,qy,qz,qw`` places the base (base2world) by hand; ``--base auto`` chooses it:

Rule (``PlacementConfig``; docs/formats.md, "Base placement")
-------------------------------------------------------------
- **Upright**: the base's z axis is the world's; its position and its yaw about z are chosen.
- **Standing on the lowest support surface known**: a plane of the spec (a surface contact's)
  or of the scene (``--scene``) whose normal is within ``support_tilt`` of the world z, that
  lies below the demonstration (its lowest point at most ``support_slack`` above it), the
  lowest of those at the task; the base's origin on that plane (its height follows a tilted
  plane). Without one: at or below the demonstration's lowest point (and not more than the
  arm's reach below it).
- **The whole task reachable with margin**: every place the task holds the object to (start,
  goal, waypoints, surface paths; ``Constraint.demands``) within ``reach_margin`` of the arm's
  reach from its shoulder (``robots.reach``), and so is the replay at every knot.
- **Clear of the demonstrated path**: the base's vertical axis at least ``clearance`` from every
  demonstrated point (and every place), horizontally.

How
---
1. Whether any base can serve: the smallest ball about a shoulder that stands by the rule and
   holds every place (a small convex problem, SLSQP). Larger than the margin allows: no base
   can, and the constraint whose places widen it most (leaving it out shrinks the ball the most)
   is named (``InputError``, exit 2).
2. A cheap search: a grid of base positions about the task, each standing by the rule and
   facing the task's centre; those that reach every place with margin and stand clear are
   ranked by how near the comfortable middle of the reach (``comfort``) the task lies; the best
   ``candidates``, at least ``spacing`` apart (:func:`_spread`), are tried by IK
   (:func:`_trial`) along the task's keys (:func:`keys_of`: every place, and the demonstrated
   path between them at ``trial_rate``), holding what the spec holds there (the pose; under an
   axis hold the position and the axis, the rotation the spec leaves free turned toward
   :func:`attitude_reference`), from up to ``branches`` start configurations. The first
   candidate that follows every key (1 cm, 5 deg) without a joint jumping faster than its
   velocity limit between keys is the base; its configurations seed the warm start
   (:meth:`BasePlan.joint_path`).
3. With ``optimise`` (off by default), the base's x, y, z and yaw are decision variables of the
   same NLP (:class:`BaseVariables`): the reach and clearance rows at every knot, the support
   plane as an equality row, started at the guess. Measured on the benchmark's moved tasks,
   this made the solves 4.6 times longer at the median and left the base at the edge of the
   reach margin, so the search's base stands by default.

The NLP side is :class:`BaseVariables`, which ``reconstruction.problem.build_problem`` asks for
the base placement's symbols: parameters for a fixed base (one compiled solver for every base),
decision variables and their rows for a chosen one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import pinocchio as pin

from tacit.core.errors import InputError
from tacit.features.constraints.base import Attitude, AxisAttitude, JudgeConfig, Place

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.constraints.knots import Aims, KnotContext
    from tacit.features.spec import TaskSpec
    from tacit.robots.reach import Reach
    from tacit.robots.registry import Robot

AUTO = "auto"
EE = "ee"


@dataclass(frozen=True)
class PlacementConfig:
    """How ``--base auto`` chooses the base (units in the comments)."""

    reach_margin: float = 0.9  # [1] of the arm's reach from the shoulder the task may use
    clearance: float = 0.15  # [m] base axis to every demonstrated point (at most reach / 4)
    comfort: float = 0.55  # [1] of the reach from the shoulder the search prefers the task at
    support_tilt: float = math.radians(15.0)  # [rad] a support's normal from the world z
    support_slack: float = 0.02  # [m] a support may lie this far above the lowest point
    grid: int = 41  # [1] candidate positions per side of the search grid
    candidates: int = 12  # [1] best candidates tried by IK at the task's poses
    spacing: float = 0.1  # [m] candidates tried by IK at least this far apart (see _spread)
    branches: int = 3  # [1] start configurations the IK trial follows the path from
    path_rate: float = 5.0  # [Hz] demonstrated points the base keeps clear of
    trial_rate: float = 2.0  # [Hz] demonstrated poses the IK trial follows between the places
    ik_position: float = 0.01  # [m] the IK trial reaches each pose this closely ...
    ik_orientation: float = math.radians(5.0)  # [rad] ... and this closely where it counts
    key_jump: float = 0.1  # [rad] a joint may change between keys beyond its velocity limit's
    optimise: bool = False  # base x, y, z, yaw decision variables of the NLP (else the guess)
    optimise_yaw: bool = True  # with ``optimise``: the yaw too (else the search's)


@dataclass(frozen=True)
class Support:
    """The plane the base stands on: unit ``normal`` (3,), a ``point`` (3,) [m] on it, and
    ``what`` it is (for metrics.json and messages)."""

    normal: np.ndarray
    point: np.ndarray
    what: str

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The plane's z [m] at world (x, y) (its normal is near z: never vertical)."""
        n, p = self.normal, self.point
        return p[2] - (n[0] * (x - p[0]) + n[1] * (y - p[1])) / n[2]


def base_pose(x: float, y: float, z: float, yaw: float) -> pin.SE3:
    """base2world of an upright base at (x, y, z) [m] turned by ``yaw`` [rad] about z."""
    return pin.SE3(pin.utils.rotate("z", float(yaw)), np.array([x, y, z], float))


@dataclass(frozen=True, eq=False)
class BasePlan:
    """What ``--base auto`` decided before the solve, and what the NLP keeps to.

    guess: (4,) ``x, y, z`` [m] and ``yaw`` [rad] of the base found by the search; support: the
    plane it stands on (None: ``z_min <= z <= z_max``); clear_points (M, 2) [m]: world xy the
    base axis keeps ``clearance`` [m] from; limit [m]: the largest distance from the shoulder
    to the object (the reach with margin, plus the grasp's offset); search_time [s]."""

    guess: np.ndarray
    support: Support | None
    z_min: float
    z_max: float
    clear_points: np.ndarray
    clearance: float
    reach: Reach
    limit: float
    optimise: bool
    search_time: float
    tried: int = 0  # candidates tried by IK
    optimise_yaw: bool = True
    q_start: np.ndarray | None = None  # (nq,) [rad] where the IK trial started the path from
    # (times (M,) [s], object2world rotations (M, 3, 3)) along the path the trial followed
    followed: tuple[np.ndarray, np.ndarray] | None = None
    followed_q: np.ndarray | None = None  # (M, nq) [rad] the configurations it followed it with

    def joint_path(self, t: np.ndarray) -> np.ndarray | None:
        """The configurations the trial followed the path with, at times ``t`` (K,) [s]
        (between its keys by PCHIP, per joint; clamped to its first and last key), (K, nq);
        None when it did not follow the path. The warm start's seeds, knot by knot."""
        if self.followed is None or self.followed_q is None:
            return None
        from scipy.interpolate import PchipInterpolator

        times = self.followed[0]
        keep = np.r_[True, np.diff(times) > 1e-9]
        if keep.sum() < 2:
            return np.repeat(self.followed_q[:1], len(t), axis=0)
        spline = PchipInterpolator(times[keep], self.followed_q[keep], axis=0)
        return spline(np.clip(np.asarray(t, float), times[keep][0], times[keep][-1]))

    def followed_path(self, reference: Trajectory) -> Trajectory:
        """``reference`` with the orientations the IK trial followed the path with (between
        its keys by Slerp): the warm start's guide. The rotation about a held axis is free,
        and so is the orientation where nothing holds it; the demonstrated one (another
        robot's wrist, a person's hand) may not suit this arm at all (its wrist at a limit),
        while the trial's is one this arm holds, continuous from the start to the goal. The
        positions, and the reference the free knots are pulled to, stay the demonstration's."""
        if self.followed is None:
            return reference
        from dataclasses import replace

        from scipy.spatial.transform import Rotation, Slerp

        times, rotations = self.followed
        keep = np.r_[True, np.diff(times) > 1e-9]
        if keep.sum() < 2:
            return reference
        slerp = Slerp(times[keep], Rotation.from_matrix(rotations[keep]))
        t = np.clip(reference.t, times[keep][0], times[keep][-1])
        return replace(reference, quat=slerp(t).as_quat())

    @property
    def pose(self) -> pin.SE3:
        return base_pose(*self.guess)

    def describe(self) -> dict[str, Any]:
        """The rule as applied, for ``metrics.json`` (``placement``)."""
        return {
            "base": AUTO,
            "stands_on": self.support.what if self.support is not None else (
                f"at or below the demonstration's lowest point (z <= {self.z_max:.4g} m)"
            ),
            "reach": self.reach.radius,
            "reach_limit": self.limit,
            "clearance": self.clearance,
            "optimised": self.optimise,
            "candidates_tried": self.tried,
            "follows_the_path": self.followed is not None,
            "search_time": self.search_time,
        }  # fmt: skip


# ----- the places, the path and the support --------------------------------------------------
@dataclass(frozen=True)
class Places:
    """Every place the task holds the object to (``Constraint.demands``' ``Place``s, the
    anchors'), flat: one row per point with its tolerance and owner."""

    points: np.ndarray  # (M, 3) [m]
    tolerance: np.ndarray  # (M,) [m]
    owner: np.ndarray  # (M,) constraint ids
    kinds: dict[str, str]


def places_of(spec: TaskSpec, aims: Aims, judge: JudgeConfig) -> Places:
    from tacit.reconstruction.feasibility import owned_demands

    points, tol, owner, kinds = [], [], [], {}
    for o in owned_demands(spec, aims, judge):
        if isinstance(o.demand, Place):
            for p in o.demand.points:
                points.append(p)
                tol.append(o.demand.tolerance)
                owner.append(o.id)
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
    spec: TaskSpec, surfaces: Any, points: np.ndarray, config: PlacementConfig
) -> Support | None:
    """The lowest support surface known below ``points`` (M, 3) [m] (see the module rule)."""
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
            best = (at, support)
    return None if best is None else best[1]


def _path_points(guide: Trajectory, rate: float) -> np.ndarray:
    """Positions (M, 3) [m] of the guide (the demonstration, or the spec's anchor path) at
    ``rate`` [Hz], its valid samples."""
    t = np.arange(guide.t[0], guide.t[-1] + 1e-9, 1.0 / rate)
    position, _ = guide.sample(t)
    return position[np.all(np.isfinite(position), axis=1)]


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
) -> BasePlan:
    """Choose the base for ``spec`` on ``robot`` (see the module rule and steps 1-2).

    guide: the demonstrated path (the smoothed demonstration in spec time, or the spec's anchor
    path); surfaces: the scene's (``surfaces.json`` entries or ``perception.surfaces.Surface``),
    or None. Raises ``InputError`` when no base can serve the task, naming the constraint that
    limits it."""
    from tacit.robots.reach import reach_of

    config = config or PlacementConfig()
    start = time.perf_counter()
    reach = reach_of(robot)
    places = places_of(spec, aims, judge)
    path = _path_points(guide, config.path_rate)
    everything = np.concatenate([places.points, path])
    support = support_of(spec, surfaces, everything, config)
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
    guess, trial, tried, failed = _try_by_ik(robot, keys, candidates, config, ik_seed)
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
        followed=_followed(robot, guess, keys, trial),
        followed_q=trial.q_path,
        optimise_yaw=config.optimise_yaw,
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
    from which it cannot either: trying the next twelve of them wasted the whole budget on one
    spot (a real pouring demo whose 49th candidate was the first the arm could follow)."""
    kept: list[np.ndarray] = []
    rest: list[np.ndarray] = []
    for c in candidates:
        near = any(np.hypot(*(c[:2] - k[:2])) < spacing for k in kept)
        (rest if near else kept).append(c)
    return kept + rest


@dataclass(frozen=True)
class _Key:
    """A pose the arm must reach at ``t`` [s]: the ee at ``ee2world`` (4, 4), how much of its
    orientation counts (``hold``: "pose" where an attitude of the spec holds the orientation,
    "axis" where an axis hold holds one axis: ``axis`` (3,) in the ee frame within ``angle``
    [rad] of the world ``direction`` (3,), "toward" where the orientation is free), the
    constraint (or anchor) it comes from, and whether it is a place of the task (else a sample
    of the demonstrated path between them). Under "axis" and "toward" the rotation of
    ``ee2world`` is the attitude reference (:func:`attitude_reference`): the IK turns toward
    it as far as what counts allows (a secondary task), never at the cost of what counts."""

    t: float
    ee2world: np.ndarray
    hold: str
    angle: float
    owner: str
    place: bool = True
    axis: np.ndarray | None = None
    direction: np.ndarray | None = None


def _project(
    rotation: np.ndarray,
    holds: list[Attitude | AxisAttitude],
    then: list[Attitude | AxisAttitude] = (),
) -> np.ndarray:
    """The rotation (3, 3) nearest ``rotation`` that keeps ``holds`` (Wahba's problem, SciPy's
    ``align_vectors``): an attitude's own orientation, else each held axis on its direction
    (weight ``1e3``), the axis holds of ``then`` (the next holds) as far as those allow
    (``1e2``), and the rest of the rotation as near ``rotation``'s axes as it can be (``1``):
    a turn about a held axis is thereby chosen to be ready for the next holds, and ``rotation``
    only settles what is still free (the smallest turn alone would swing the other axes)."""
    from scipy.spatial.transform import Rotation

    for h in holds:
        if isinstance(h, Attitude):
            return Rotation.from_quat(h.orientation).as_matrix()
    axes = [(h, 1e3) for h in holds] + [(h, 1e2) for h in then if isinstance(h, AxisAttitude)]
    if not axes:
        return np.asarray(rotation, float)
    world = np.vstack([np.asarray(rotation, float).T] + [h.direction for h, _ in axes])
    body = np.vstack([np.eye(3)] + [h.axis for h, _ in axes])
    weights = np.r_[np.ones(3), [w for _, w in axes]]
    turn, _ = Rotation.align_vectors(world, body, weights=weights)
    return turn.as_matrix()


def attitude_reference(
    holds: list[Attitude | AxisAttitude], times: np.ndarray, start: np.ndarray
) -> np.ndarray:
    """Object2world rotations (N, 3, 3) at ``times`` (N,) [s] (sorted) that keep every attitude
    the spec holds there and turn smoothly between them, for the IK trial to turn the rotation
    the spec leaves free (about a held axis, between holds) ahead of time rather than at once
    when the next hold starts. ``start`` (3, 3): the rotation before any hold (the start's).

    The times fall into segments over which the same holds apply. Backward from the last, each
    segment's end rotation is the next segment's start projected onto its holds
    (:func:`_project`, the smallest turn); forward from the first, its start rotation is the
    previous segment's end projected alike; within a segment the rotation is the Slerp from
    its start to its end over the segment's time (both keep its holds, so does the Slerp)."""
    from scipy.spatial.transform import Rotation, Slerp

    times = np.asarray(times, float)
    active = [
        tuple(i for i, h in enumerate(holds) if h.t_start - 1e-9 <= t <= h.t_end + 1e-9)
        for t in times
    ]
    segments = []  # (first index, last index, holds)
    for k, a in enumerate(active):
        if segments and segments[-1][2] == a:
            segments[-1][1] = k
        else:
            segments.append([k, k, a])
    ends = [None] * len(segments)
    after = np.asarray(start, float)
    for i in range(len(segments) - 1, -1, -1):  # the last segment ends as it starts
        held = [holds[j] for j in segments[i][2]]
        then = [] if i == len(segments) - 1 else [holds[j] for j in segments[i + 1][2]]
        ends[i] = _project(after, held, then)
        after = ends[i]
    out = np.empty((len(times), 3, 3))
    before = np.asarray(start, float)
    for i, (k0, k1, held_ids) in enumerate(segments):
        held = [holds[j] for j in held_ids]
        first = _project(before, held)
        span = times[k1] - times[k0]
        if span <= 1e-9:
            out[k0 : k1 + 1] = ends[i]
        else:
            slerp = Slerp([times[k0], times[k1]], Rotation.from_matrix([first, ends[i]]))
            out[k0 : k1 + 1] = slerp(times[k0 : k1 + 1]).as_matrix()
        before = ends[i]
    return out


def keys_of(
    spec: TaskSpec,
    robot: Robot,
    guide: Trajectory,
    aims: Aims,
    judge: JudgeConfig,
    config: PlacementConfig | None = None,
    per_owner: int = 6,
) -> list[_Key]:
    """The poses the task pins, in time order: every place (at most ``per_owner`` of each
    constraint, evenly in time), and the demonstrated path at ``config.trial_rate`` [Hz]
    between them, each with what the spec holds of its orientation there (the tightest hold)
    and the attitude reference (:func:`attitude_reference`) where that leaves some free."""
    from scipy.spatial.transform import Rotation

    from tacit.reconstruction.feasibility import owned_demands

    config = config or PlacementConfig()
    demands = owned_demands(spec, aims, judge)
    holds = [o for o in demands if isinstance(o.demand, Attitude | AxisAttitude)]
    grasp = robot.grasp.homogeneous
    object2ee_inv = robot.grasp.inverse().homogeneous
    reference = {}  # key time [s] -> the attitude reference there (3, 3)

    def key(t: float, p: np.ndarray, owner: str, place: bool) -> _Key:
        held = [a for a in holds if a.demand.t_start - 1e-9 <= t <= a.demand.t_end + 1e-9]
        pose = np.eye(4)
        pose[:3, 3] = p
        pose[:3, :3] = reference[t]
        if not held:
            return _Key(t, pose @ object2ee_inv, "toward", math.pi, owner, place)
        tight = min(held, key=lambda a: a.demand.tolerance)
        owner = owner if place else tight.id
        d = tight.demand
        if isinstance(d, Attitude):
            pose[:3, :3] = Rotation.from_quat(d.orientation).as_matrix()
            return _Key(t, pose @ object2ee_inv, "pose", d.tolerance, owner, place)
        axis = grasp[:3, :3] @ np.asarray(d.axis, float)  # the object's axis in the ee frame
        return _Key(t, pose @ object2ee_inv, "axis", d.tolerance, owner, place, axis,
                    np.asarray(d.direction, float))  # fmt: skip

    places = []  # (t, point, owner, place)
    for o in demands:
        if not isinstance(o.demand, Place):
            continue
        t_all = np.asarray(o.demand.t, float)
        pick = np.unique(np.linspace(0, len(t_all) - 1, min(per_owner, len(t_all))).round())
        for k in pick.astype(int):
            places.append((float(t_all[k]), np.asarray(o.demand.points[k], float), o.id, True))
    times = np.arange(guide.t[0], guide.t[-1] + 1e-9, 1.0 / config.trial_rate)
    positions, _ = guide.sample(times)
    for t, p in zip(times, positions, strict=True):
        if np.all(np.isfinite(p)):
            places.append((float(t), p, "the demonstrated path", False))
    at = np.array(sorted({p[0] for p in places}))
    first = Rotation.from_quat(guide.sample(at[:1])[1][0]).as_matrix()
    rotations = attitude_reference([h.demand for h in holds], at, first)
    reference.update(zip(at.tolist(), rotations, strict=True))
    keys = [key(*p) for p in places]
    return sorted(keys, key=lambda k: (k.t, not k.place))


@dataclass(frozen=True)
class _Trial:
    """What IK made of the keys from one base: the owner of the first place it cannot reach
    (None: every place reached), whether it followed the demonstrated path between them
    (warm-started key to key), the configuration (nq,) it started from, the configurations
    (n_keys, nq) it followed the path with, and whether that path is smooth (no jump to another
    configuration: no joint faster than its velocity limit between keys)."""

    failed: str | None
    follows: bool
    q_start: np.ndarray | None = None
    q_path: np.ndarray | None = None
    smooth: bool = True  # no joint moved between keys faster than its velocity limit allows


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class _Reacher:
    """Damped least-squares IK of one placed robot at the keys: the whole pose where the spec
    holds the orientation, the position and one axis under an axis hold, the position alone
    elsewhere (what counts: the primary task). Where that leaves the rotation free, a secondary
    task in its null space turns it toward the key's attitude reference, and a pull toward
    mid-range in what is left keeps a redundant arm away from its limits. Errors and Jacobians
    in the base frame (``LOCAL_WORLD_ALIGNED``)."""

    damping = 1e-4  # [m^2]
    axis_weight = 0.2  # [m] per unit of axis error (as the clone weighs rotations)
    max_step = 0.3  # [rad] largest joint change per iteration
    null_space_gain = 0.1  # [1/iteration]
    settled = 1e-3  # [rad] a step this small ends the solve once the primary task is met
    turn_damping = 1e-2  # [m^2] of the turn toward the reference: gentle where it is ill-posed
    turn_iterations = 15  # [1] at most per key once what counts is met (the next goes on)

    def __init__(self, robot: Robot, config: PlacementConfig, rng: np.random.Generator):
        self.robot, self.config, self.rng = robot, config, rng
        self.model, self.data = robot.model, robot.model.createData()
        self.frame = robot.ee_frame_id
        self.lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
        self.hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
        self.mid, self.span = 0.5 * (self.lo + self.hi), self.hi - self.lo
        self.world2base = robot.base.inverse().homogeneous

    def _error(self, key: _Key, q: np.ndarray, jacobian: bool):
        """(primary error, whether the key is reached, primary Jacobian, secondary error,
        secondary Jacobian); the Jacobians None without ``jacobian``, the secondary None where
        the primary task holds the whole orientation."""
        pin.framesForwardKinematics(self.model, self.data, q)
        ee = self.data.oMf[self.frame]
        target = self.world2base @ key.ee2world
        e = [target[:3, 3] - ee.translation]
        ok = np.linalg.norm(e[0]) <= self.config.ik_position
        rot = self.axis_weight * pin.log3(target[:3, :3] @ ee.rotation.T)  # world-aligned
        if key.hold == "pose":
            e.append(rot)
            ok &= np.linalg.norm(rot) <= self.axis_weight * min(
                key.angle, self.config.ik_orientation
            )
        elif key.hold == "axis":
            a = ee.rotation @ key.axis
            d = self.world2base[:3, :3] @ key.direction
            e.append(self.axis_weight * (d - a))
            ok &= math.acos(float(np.clip(a @ d, -1.0, 1.0))) <= 0.5 * key.angle
        second = None if key.hold == "pose" else rot
        if not jacobian:
            return np.concatenate(e), bool(ok), None, second, None
        j = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        rows = [j[:3]]
        if key.hold == "pose":
            rows.append(self.axis_weight * j[3:])
        elif key.hold == "axis":
            rows.append(self.axis_weight * -_skew(ee.rotation @ key.axis) @ j[3:])
        j2 = None if second is None else self.axis_weight * j[3:]
        return np.concatenate(e), bool(ok), np.vstack(rows), second, j2

    def _pinv(self, jac: np.ndarray, damping: float | None = None) -> np.ndarray:
        damping = self.damping if damping is None else damping
        return jac.T @ np.linalg.inv(jac @ jac.T + damping * np.eye(len(jac)))

    def solve(self, key: _Key, q: np.ndarray, iterations: int) -> np.ndarray | None:
        """Joint positions reaching ``key`` from ``q`` within the trial's tolerances, or None:
        turned toward the attitude reference, or where that turn drives a joint into its limit
        and the key is missed so, reaching what counts alone."""
        out = self._solve(key, q, iterations, turn=True)
        if out is None and key.hold != "pose":
            out = self._solve(key, q, iterations, turn=False)
        return out

    def _step(self, q, e, jac, e2, j2) -> tuple[np.ndarray, np.ndarray]:
        """(the tasks' step (nv,), the step with the pull from the limits): the primary task,
        the turn toward the reference in its null space, the pull in what both leave. A joint
        the step would drive past its limit is held still and the step computed again without
        it (rather than clipped afterwards, which throws the arm off its tasks and, at a wrist
        limit, into another configuration)."""
        free = np.ones(len(q), bool)
        for _ in range(len(q)):
            hold = np.diag(free.astype(float))
            jac_free = jac @ hold
            pinv = self._pinv(jac_free)
            dq = pinv @ e
            null = hold - pinv @ jac_free
            if e2 is not None:
                j2n = j2 @ null
                pinv2 = self._pinv(j2n, self.turn_damping)
                dq = dq + null @ (pinv2 @ (e2 - j2 @ dq))
                null = null @ (np.eye(len(q)) - pinv2 @ j2n)
            pull = self.null_space_gain * (self.mid - q) / (0.5 * self.span) ** 2
            total = dq + null @ pull
            scale = min(1.0, self.max_step / max(np.max(np.abs(total)), 1e-12))
            after = q + scale * total
            over = free & ((after > self.hi) | (after < self.lo))
            if not over.any():
                return dq, total
            free &= ~over
        return dq, total

    def _solve(self, key: _Key, q: np.ndarray, iterations: int, turn: bool) -> np.ndarray | None:
        q = np.clip(np.asarray(q, float), self.lo, self.hi)
        for it in range(iterations):
            e, ok, jac, e2, j2 = self._error(key, q, jacobian=True)
            dq, total = self._step(q, e, jac, e2 if turn else None, j2)
            if ok and np.linalg.norm(e) < 1e-4:
                if np.max(np.abs(dq)) < self.settled or it >= self.turn_iterations:
                    return q  # the next key goes on turning from here
            peak = np.max(np.abs(total))
            if peak > self.max_step:
                total = total * (self.max_step / peak)
            q = np.clip(pin.integrate(self.model, q, total), self.lo, self.hi)
        return q if self._error(key, q, jacobian=False)[1] else None

    def seeds(self, count: int) -> list[np.ndarray]:
        return [self.robot.q_home] + [self.rng.uniform(self.lo, self.hi) for _ in range(count)]

    def margin(self, q: np.ndarray) -> float:
        """The smallest distance to a joint limit, relative to the joint's range [1]."""
        return float(np.min(np.minimum(q - self.lo, self.hi - q) / self.span))

    def anywhere(self, key: _Key) -> np.ndarray | None:
        for seed in self.seeds(3):
            q = self.solve(key, seed, 300)
            if q is not None:
                return q
        return None


def _trial(
    robot: Robot, keys: list[_Key], config: PlacementConfig, rng: np.random.Generator
) -> _Trial:
    """IK along the keys in time order from this robot's base. The first key from home and
    random seeds: up to ``branches`` distinct solutions, farthest from the joint limits first;
    from each, every next key warm-started from the last. The first branch that follows the
    whole path wins; if none does, each place is tried on its own (from home and random
    seeds): reachable places, the path not followed."""
    reacher = _Reacher(robot, config, rng)
    first = []
    for seed in reacher.seeds(2 * config.branches):
        q = reacher.solve(keys[0], seed, 300)
        if q is not None and all(np.abs(q - other).max() > 0.1 for other in first):
            first.append(q)
        if len(first) >= config.branches:
            break
    if not first:
        return _Trial(keys[0].owner if keys[0].place else _first_place(keys), False)
    first.sort(key=lambda q: -reacher.margin(q))
    times = np.array([k.t for k in keys])
    # [rad] the most each joint may change between keys: its velocity limit over the time
    # between them, and a little for keys at about the same time
    speed = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 10.0)
    allowed = np.diff(times)[:, None] * speed[None, :] + config.key_jump
    jumpy = None
    for q0 in first:
        path = [q0]
        for key in keys[1:]:
            q = reacher.solve(key, path[-1], 100)
            if q is None:
                break
            path.append(q)
        else:
            q_path = np.array(path)
            if np.all(np.abs(np.diff(q_path, axis=0)) <= allowed):
                return _Trial(None, True, q0, q_path)
            jumpy = jumpy or _Trial(None, True, q0, q_path, smooth=False)
    if jumpy is not None:
        return jumpy
    for key in keys[1:]:
        if key.place and reacher.anywhere(key) is None:
            return _Trial(key.owner, False)
    return _Trial(None, False, first[0])


def _followed(
    robot: Robot, guess: np.ndarray, keys: list[_Key], trial: _Trial
) -> tuple[np.ndarray, np.ndarray] | None:
    """Key times (M,) and the object's rotations (M, 3, 3) along the path the trial followed
    from ``guess`` (None when it did not follow it): what the spec holds, and where it leaves
    the rotation free the turn toward the attitude reference the arm managed."""
    if trial.q_path is None:
        return None
    placed = robot.placed(base=base_pose(*guess))
    return np.array([k.t for k in keys]), placed.object_placements(trial.q_path)[:, :3, :3]


def _first_place(keys: list[_Key]) -> str:
    return next((k.owner for k in keys if k.place), keys[0].owner)


def _try_by_ik(
    robot: Robot,
    keys: list[_Key],
    candidates: list[np.ndarray],
    config: PlacementConfig,
    ik_seed: int,
) -> tuple[np.ndarray | None, _Trial | None, int, dict[str, int]]:
    """The first candidate from which IK reaches every place and follows the path between them
    (:func:`_trial`), else the first that reaches every place, with its trial; how many were
    tried; and per owner how often it was the first place out of reach (None: no candidate
    reaches them all)."""
    rng = np.random.default_rng(ik_seed)
    failed: dict[str, int] = {}
    reaching = following = None
    tried = 0
    for candidate in candidates[: max(1, config.candidates)]:
        tried += 1
        trial = _trial(robot.placed(base=base_pose(*candidate)), keys, config, rng)
        if trial.failed is None and trial.follows and trial.smooth:
            return candidate, trial, tried, failed
        if trial.failed is None and trial.follows:
            following = following or (candidate, trial)
        elif trial.failed is None:
            reaching = reaching or (candidate, trial)
        else:
            failed[trial.failed] = failed.get(trial.failed, 0) + 1
    chosen = following or reaching
    if chosen is None:
        return None, None, tried, failed
    return chosen[0], chosen[1], tried, failed


# ----- 3. the NLP side -----------------------------------------------------------------------
class BaseVariables:
    """The base placement in the NLP: ``position`` (3, 1) and ``rotation`` (3, 3) symbols for the
    kinematics, and for a chosen base its decision variables ``symbol`` (4: x, y, z [m], yaw
    [rad]) with bounds ``lb``/``ub`` and start ``guess``.

    A fixed base (``plan`` None) is two parameters holding ``robot.base``; a chosen one is
    upright (``R = Rz(yaw)``), and :meth:`attach` adds its rows: the object within
    ``plan.limit`` of the shoulder at every knot, the base axis ``plan.clearance`` from every
    point of ``plan.clear_points``, and the base on the support plane."""

    def __init__(self, robot: Robot, plan: BasePlan | None):
        self.robot, self.plan = robot, plan
        if plan is None:
            self.symbol = ca.MX(0, 1)
            self.position = ca.MX.sym("base_p", 3)
            self.rotation = ca.MX.sym("base_R", 3, 3)
            self.lb = self.ub = self.guess = np.zeros(0)
            return
        self.symbol = ca.MX.sym("base", 4)
        x, y, z, yaw = (self.symbol[i] for i in range(4))
        c, s = ca.cos(yaw), ca.sin(yaw)
        self.position = ca.vertcat(x, y, z)
        self.rotation = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        g = plan.guess
        span = plan.reach.radius
        z_lo, z_hi = (-np.inf, np.inf) if plan.support is not None else (plan.z_min, plan.z_max)
        self.lb = np.array([g[0] - span, g[1] - span, z_lo, g[3] - math.pi])
        self.ub = np.array([g[0] + span, g[1] + span, z_hi, g[3] + math.pi])
        if not plan.optimise_yaw:  # the search's yaw (joint 1 turns the arm about it anyway)
            self.lb[3] = self.ub[3] = g[3]
        self.guess = np.clip(g.astype(float), self.lb, self.ub)

    @property
    def size(self) -> int:
        return int(self.symbol.numel())

    def signature(self) -> tuple:
        if self.plan is None:
            return ("base", "fixed")
        return ("base", AUTO, len(self.plan.clear_points), self.plan.support is not None)

    def attach(self, ctx: KnotContext, position: ca.MX) -> None:
        """Parameters (a fixed base) or rows (a chosen one) on the knot context; ``position``
        (3, K): the object's positions at the knots."""
        if self.plan is None:
            ctx.adopt_param(self.position, self.robot.base.translation)
            ctx.adopt_param(self.rotation, self.robot.base.rotation)
            return
        plan = self.plan
        k_count = position.shape[1]
        shoulder = self.position + ca.mtimes(self.rotation, ca.DM(plan.reach.shoulder))
        d = position - ca.repmat(shoulder, 1, k_count)
        limit = ctx.global_param("base.reach_limit", plan.limit)
        ctx.leq(ca.sum1(d**2) / limit**2 - 1.0)  # relative: well scaled for IPOPT
        points = ctx.global_param("base.clear_points", plan.clear_points.T)  # (2, M)
        clearance = ctx.global_param("base.clearance", plan.clearance)
        gap = points - ca.repmat(self.position[:2], 1, points.shape[1])
        ctx.leq(1.0 - ca.sum1(gap**2) / clearance**2)
        if plan.support is not None:
            normal = ctx.global_param("base.support_normal", plan.support.normal)
            point = ctx.global_param("base.support_point", plan.support.point)
            ctx.between(ca.dot(normal, self.position - point), 0.0, 0.0)

    def pose(self, x: np.ndarray) -> pin.SE3:
        """base2world of a solution ``x`` (the decision vector; its last ``size`` entries)."""
        if self.plan is None:
            return pin.SE3(self.robot.base)
        v = np.asarray(x, float).reshape(-1)[-4:]
        return base_pose(*v)
