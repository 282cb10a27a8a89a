"""Cheap checks, before and around the solve, that a spec asks nothing impossible of the arm.

Every constraint states what holding it demands of any arm, in neutral terms
(``Constraint.demands``: places, paces, turns, headings, attitudes; the anchors' ``demands``
for the start and the goal). Here they are held against

1. the arm's reach (:func:`reach_failures`, a fixed base): every position a demand fixes
   (``Demand.pins``) inside the ball about the shoulder that the ee never leaves
   (``robots.reach``), widened by the grasp's offset and the place's tolerance;
2. each other (:func:`conflict_failures`, no robot): each demand against the positions every
   demand fixes (``Demand.against_pins``: a speed cap between two places that are too far apart
   for it in the time between them; a heading cone that the displacement between two places
   leaves, the slow motion the judge does not judge and both tolerances allowed), and two holds
   of the orientation that overlap in time and cannot both hold (``Hold.misfit``);
3. the joint velocity limits at the warm start's poses (:func:`speed_failures`): the speed a
   demand needs (``Demand.need``: a pace's, a turn's) above any that joint velocities within the
   optimiser's limits can give at every pose the warm start visits in its interval (the
   largest ``|J q_dot|`` over the box of joint speeds, at the box's vertices).

The demands answer these questions themselves (``features.constraints.base.demands``): nothing
here branches on a demand's type.

Each failure names the constraint that asks for the impossible, the words of the message
``constraint ID (KIND) cannot be held: ...`` that the relaxed solve would give otherwise, and
a severity (how far past the possible, relative); :func:`raise_failures` raises the worst as an
``InputError``, naming the others after it. What these checks cannot see (a speed that the
joints allow but not with the path's curvature and the acceleration limits) is left to the
relaxed solve, which ranks its slacks relative to each constraint's tolerance.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from tacit.core.errors import InputError
from tacit.features.constraints.base import Demand, Hold, JudgeConfig, inside

if TYPE_CHECKING:
    from tacit.features.constraints.knots import Aims
    from tacit.features.spec import TaskSpec
    from tacit.robots.registry import Robot

TIME_EPS = 1e-9  # [s]
T = TypeVar("T")


@dataclass(frozen=True)
class Failure:
    """One constraint that cannot be held: its ``id`` and ``kind``, ``why`` (the words after
    "cannot be held: "), ``severity`` [1] (how far past the possible, relative: the worst is
    named first)."""

    id: str
    kind: str
    why: str
    severity: float

    def message(self) -> str:
        return f"constraint {self.id} ({self.kind}) cannot be held: {self.why}"


@dataclass(frozen=True)
class Owned:
    """A demand and the constraint (or anchor) it comes from."""

    id: str
    kind: str
    demand: Demand


def owned_demands(spec: TaskSpec, aims: Aims, judge: JudgeConfig) -> list[Owned]:
    """Every demand of the spec with its owner: the start, the goal, then the constraints."""
    from tacit.reconstruction.anchors import anchors_of

    out: list[Owned] = []
    start, goal = anchors_of(spec)
    for anchor, t in ((start, 0.0), (goal, float(spec.duration))):
        out += [Owned(anchor.name, anchor.name, d) for d in anchor.demands(t, aims)]
    for c in spec.constraints:
        out += [Owned(c.id, c.kind, d) for d in c.demands(judge)]
    return out


def raise_failures(failures: list[Failure], where: str = "<spec>", hint: str = "") -> None:
    """``InputError`` naming the worst failure (then the other constraints that fail) at
    ``where``; nothing when there is none. ``hint``: a sentence appended (how to fix it)."""
    if not failures:
        return
    ranked = sorted(failures, key=lambda f: -f.severity)
    text = ranked[0].message()
    others = list(dict.fromkeys(f.id for f in ranked[1:] if f.id != ranked[0].id))
    if others:
        text += f" (also cannot be held: {', '.join(others)})"
    raise InputError(text + (f"; {hint}" if hint else ""), where)


# ----- 1. reach ------------------------------------------------------------------------------
def reach_failures(
    spec: TaskSpec, robot: Robot, aims: Aims, judge: JudgeConfig, margin: float = 1.0
) -> list[Failure]:
    """Places out of the arm's reach from its base (``robot.base``): further than ``margin``
    times the reach (+ the grasp's offset and the place's tolerance) from the shoulder."""
    from tacit.robots.reach import reach_of

    reach = reach_of(robot)
    shoulder = reach.shoulder_in_world(robot.base.homogeneous)
    limit = margin * reach.radius + float(np.linalg.norm(robot.grasp.translation))
    out = []
    worst: dict[str, tuple[float, float]] = {}
    kinds: dict[str, str] = {}
    for o in owned_demands(spec, aims, judge):
        pins = o.demand.pins(o.id)
        if not pins:
            continue
        d = np.linalg.norm(np.array([p.point for p in pins]) - shoulder, axis=1)
        beyond = d - np.array([p.tolerance for p in pins])
        k = int(np.argmax(beyond))
        excess, distance = float(beyond[k]) - limit, float(d[k])
        if excess > 0 and excess > worst.get(o.id, (-1.0, 0.0))[0]:
            worst[o.id] = (excess, distance)
            kinds[o.id] = o.kind
    for cid, (excess, distance) in worst.items():
        out.append(
            Failure(
                cid,
                kinds[cid],
                f"it is out of {robot.name}'s reach: {distance:.3g} m from the shoulder, which "
                f"reaches {limit:.3g} m, by {excess:.3g} m",
                excess / reach.radius,
            )
        )
    return out


# ----- 2. demands against each other ---------------------------------------------------------
def _overlap(a: Hold, b: Hold) -> bool:
    return a.t_start <= b.t_end + TIME_EPS and b.t_start <= a.t_end + TIME_EPS


def conflict_failures(spec: TaskSpec, aims: Aims, judge: JudgeConfig) -> list[Failure]:
    """Demands of two owners that cannot both hold (see the module docstring); the constraint
    that caps or steers the motion is named, not the places it runs between; of two attitudes,
    a constraint before an anchor, and the first in the spec between two constraints."""
    demands = owned_demands(spec, aims, judge)
    pins = sorted((p for o in demands for p in o.demand.pins(o.id)), key=lambda p: p.t)
    out: list[Failure] = []
    for o in demands:
        misfit = o.demand.against_pins(pins, judge)
        if misfit is not None:
            out.append(Failure(o.id, o.kind, misfit.why, misfit.severity))
    out += _attitude_failures(demands, spec)
    return out


def _attitude_failures(demands: list[Owned], spec: TaskSpec) -> list[Failure]:
    order = {"start": -2, "goal": -1} | {c.id: i for i, c in enumerate(spec.constraints)}
    held = [o for o in demands if o.demand.holds_attitude]
    out = []
    for a, b in itertools.combinations(held, 2):
        da, db = a.demand, b.demand
        if a.id == b.id or not _overlap(da, db):
            continue
        off, what = da.misfit(db, a.id, b.id)
        allowed = da.tolerance + db.tolerance
        if off <= allowed + 1e-9:
            continue
        # name a constraint before an anchor, the first of two constraints
        named = min((a, b), key=lambda o: (o.id in ("start", "goal"), order[o.id]))
        out.append(
            Failure(
                named.id,
                named.kind,
                what + f" while both hold ({max(da.t_start, db.t_start):.3g}-"
                f"{min(da.t_end, db.t_end):.3g} s), more than the {allowed:.3g} rad their "
                "tolerances allow",
                off / allowed - 1.0,
            )
        )
    return out


# ----- 3. joint velocity limits at the poses -------------------------------------------------
# the object Jacobian's rows, the unit and the words of each part of a demand's need
_PARTS = {
    "linear": (slice(0, 3), "m/s", "a speed"),
    "angular": (slice(3, 6), "rad/s", "an angular speed"),
}


def _vertex_speeds(jacobian: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """The largest ``|J q_dot|`` (K,) over the box ``|q_dot_i| <= limit_i`` for Jacobians
    (K, 3, nq): a convex function's maximum over a box is at one of its vertices."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=jacobian.shape[2])))
    vertices = signs * limit  # (2^nq, nq)
    return np.linalg.norm(jacobian @ vertices.T, axis=1).max(axis=1)


def speed_failures(
    spec: TaskSpec,
    robot: Robot,
    t: np.ndarray,
    q: np.ndarray,
    judge: JudgeConfig,
    velocity_limit: np.ndarray,
) -> list[Failure]:
    """Paces and turns faster than joint speeds within ``velocity_limit`` (nq,) [rad/s] allow
    at every pose ``q`` (K, nq) the replay's warm start visits at the knots ``t`` (K,) of
    their intervals (the object's Jacobian, ``robot.kinematics.object_jac``)."""
    wanted = [
        (c, d, need) for c in spec.constraints for d in c.demands(judge) if (need := d.need())
    ]
    if not wanted:
        return []
    jac = robot.kinematics.evaluate(np.asarray(q, float), "object_jac")  # (K, 6, nq)
    out = []
    for c, d, (need, part) in wanted:
        rows, unit, what = _PARTS[part]
        index = inside(t, d.t_start, d.t_end)
        best = float(_vertex_speeds(jac[index][:, rows, :], velocity_limit).max())
        if need > best * (1.0 + 1e-6):
            out.append(
                Failure(
                    c.id,
                    c.kind,
                    f"it needs {what} of at least {need:.3g} {unit}, and the joint velocity "
                    f"limits allow at most {best:.3g} {unit} at its poses",
                    need / best - 1.0,
                )
            )
    return out


# ----- the ends: the full pose where the arm can take it --------------------------------------
FULL_POSE_JOINTS = 6  # an arm with fewer joints cannot take an arbitrary pose
_ANCHOR_REFUSAL = (
    "constraint start (start) cannot be held",
    "constraint goal (goal) cannot be held",
)


def with_ends(run: Callable[[str], T], ends: str, joints: int) -> tuple[T, str, str | None]:
    """``run(mode)`` with the start and goal demanding the full pose (``mode`` ``full``) or
    their position only (``position``), as ``ends`` (``--ends``) chooses: ``full`` or
    ``position`` as given; ``auto`` the full pose where the arm can hold it, falling back to
    the position (and the attitude the approved holds there demand) for an arm of fewer than
    ``FULL_POSE_JOINTS`` joints, or when the full pose is refused at the start or the goal (no
    IK solution at any tried base, or the relaxed solve gives it up). Returns the result, the
    mode it ran with and the note that says why it fell back (None: it did not)."""
    if ends not in ("auto", "full", "position"):
        raise InputError(f"expected auto, full or position, got {ends!r}", "--ends")
    if ends != "auto":
        return run(ends), ends, None
    if joints < FULL_POSE_JOINTS:
        why = (
            f"the arm has {joints} joints (fewer than {FULL_POSE_JOINTS}: not every pose): the "
            "start and goal demand their position and the attitude the approved holds there "
            "demand (--ends full demands the whole pose)"
        )
        return run("position"), "position", why
    try:
        return run("full"), "full", None
    except InputError as err:
        if not err.reason.startswith(_ANCHOR_REFUSAL):
            raise
        refused = err.reason
    try:
        result = run("position")
    except InputError as err:
        reason = f"{err.reason} (and with the full pose at the ends: {refused})"
        raise InputError(reason, err.where) from err
    which, detail = refused.split(" ", 2)[1], refused.split(": ", 1)[-1]
    why = (
        f"the {which} cannot be held with its full demonstrated pose ({detail}): the start and "
        "goal demand their position and the attitude the approved holds there demand (--ends "
        "full refuses instead)"
    )
    return result, "position", why
