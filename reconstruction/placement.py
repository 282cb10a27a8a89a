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
   ``candidates`` are tried by IK along the demonstrated path (``reconstruction.cloning``) and
   the first that tracks it (1 cm, 5 deg) is the guess.
3. With ``optimise`` (the default), the base's x, y, z and yaw are decision variables of the
   same NLP (:class:`BaseVariables`): the reach and clearance rows at every knot, the support
   plane as an equality row, started at the guess. Without it the guess is the base.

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

from core.errors import InputError
from features.constraints.base import JudgeConfig, Place

if TYPE_CHECKING:
    from core.trajectory import Trajectory
    from features.constraints.knots import Aims, KnotContext
    from features.spec import TaskSpec
    from robots.reach import Reach
    from robots.registry import Robot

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
    candidates: int = (
        12  # [1] best candidates tried by IK at the task's poses along the demonstrated path
    )
    path_rate: float = 5.0  # [Hz] demonstrated points for the clearance rows and the IK trial
    ik_position: float = 0.01  # [m] the IK trial tracks the path this closely ...
    ik_orientation: float = math.radians(5.0)  # [rad] ... and this closely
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
    from reconstruction.feasibility import owned_demands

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
        f"{radius - shrink[first]:.3g} m{also}",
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
    from robots.reach import reach_of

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
    keys = keys_of(spec, robot, guide, aims, judge)
    guess, tried, failed = _try_by_ik(robot, keys, candidates, config, ik_seed)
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


@dataclass(frozen=True)
class _Key:
    """A pose the arm must reach: ``t`` [s], ``ee2world`` (4, 4) target of the ee, whether its
    orientation counts (``oriented``: the spec holds the object's orientation there), the
    angle allowed [rad], and the constraint (or anchor) it comes from."""

    t: float
    ee2world: np.ndarray
    oriented: bool
    angle: float
    owner: str


def keys_of(
    spec: TaskSpec,
    robot: Robot,
    guide: Trajectory,
    aims: Aims,
    judge: JudgeConfig,
    per_owner: int = 6,
) -> list[_Key]:
    """The poses the task pins, in time order: every place (at most ``per_owner`` of each
    constraint, evenly in time) with the orientation an attitude of the spec holds there
    (its tightest), else the guide's orientation and the position alone."""
    from scipy.spatial.transform import Rotation

    from features.constraints.base import Attitude
    from reconstruction.feasibility import owned_demands

    demands = owned_demands(spec, aims, judge)
    attitudes = [o.demand for o in demands if isinstance(o.demand, Attitude)]
    object2ee_inv = robot.grasp.inverse().homogeneous
    keys = []
    for o in demands:
        if not isinstance(o.demand, Place):
            continue
        t_all = np.asarray(o.demand.t, float)
        pick = np.unique(np.linspace(0, len(t_all) - 1, min(per_owner, len(t_all))).round())
        for k in pick.astype(int):
            t, p = float(t_all[k]), np.asarray(o.demand.points[k], float)
            held = [a for a in attitudes if a.t_start - 1e-9 <= t <= a.t_end + 1e-9]
            pose = np.eye(4)
            pose[:3, 3] = p
            if held:
                tight = min(held, key=lambda a: a.tolerance)
                pose[:3, :3] = Rotation.from_quat(tight.orientation).as_matrix()
                angle, oriented = tight.tolerance, True
            else:
                quat = guide.sample(np.array([t]))[1][0]
                pose[:3, :3] = Rotation.from_quat(quat).as_matrix()
                angle, oriented = math.pi, False
            keys.append(_Key(t, pose @ object2ee_inv, oriented, angle, o.id))
    return sorted(keys, key=lambda k: k.t)


def _serves(
    robot: Robot, keys: list[_Key], config: PlacementConfig, rng: np.random.Generator
) -> str | None:
    """None when damped least-squares IK reaches every key from this robot's base (warm-started
    key to key in time order, from home or a few random seeds when that fails); else the owner
    of the first key it cannot reach."""
    from robots.ik import DLSSolver, IKConfig

    oriented = DLSSolver(robot, IKConfig(iterations=60))
    free = DLSSolver(robot, IKConfig(iterations=60, orientation_weight=0.0))
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    world2base = robot.base.inverse()
    q = robot.q_home.copy()
    for key in keys:
        target = world2base * pin.SE3(key.ee2world)
        solver = oriented if key.oriented else free
        seeds = [q, robot.q_home] + [rng.uniform(lo, hi) for _ in range(3)]
        for seed in seeds:
            qk, _ = solver.solve(np.clip(seed, lo, hi), target, 300 if seed is not q else 60)
            err, _ = solver.error(qk, target)
            ok_p = np.linalg.norm(robot.ee_placements(qk)[0, :3, 3] - key.ee2world[:3, 3])
            ok_r = np.linalg.norm(err[3:])
            if ok_p <= config.ik_position and (
                not key.oriented or ok_r <= min(key.angle, config.ik_orientation)
            ):
                q = qk
                break
        else:
            return key.owner
    return None


def _try_by_ik(
    robot: Robot,
    keys: list[_Key],
    candidates: list[np.ndarray],
    config: PlacementConfig,
    ik_seed: int,
) -> tuple[np.ndarray | None, int, dict[str, int]]:
    """The first candidate from which IK reaches every key (:func:`_serves`), how many were
    tried, and per owner how often it was the first key out of reach (None: no candidate)."""
    rng = np.random.default_rng(ik_seed)
    failed: dict[str, int] = {}
    tried = 0
    for candidate in candidates[: max(1, config.candidates)]:
        tried += 1
        owner = _serves(robot.placed(base=base_pose(*candidate)), keys, config, rng)
        if owner is None:
            return candidate, tried, failed
        failed[owner] = failed.get(owner, 0) + 1
    return None, tried, failed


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
