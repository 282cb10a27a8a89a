"""The poses the IK trial follows (:func:`keys_of`) and, where the spec leaves the rotation
free, the attitude it turns toward (:func:`attitude_reference`, Wahba's problem per segment)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tacit.features.constraints.base import Hold, JudgeConfig
from tacit.reconstruction.feasibility import owned_demands
from tacit.reconstruction.placement.plan import PlacementConfig

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.constraints.knots import Aims
    from tacit.features.spec import TaskSpec
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class Key:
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


def _project(rotation: np.ndarray, holds: list[Hold], then: list[Hold] = ()) -> np.ndarray:
    """The rotation (3, 3) nearest ``rotation`` that keeps ``holds`` (Wahba's problem, SciPy's
    ``align_vectors``): the first whole orientation held, else each held axis on its direction
    (weight ``1e3``), the axes ``then`` (the next holds) hold as far as those allow (``1e2``),
    and the rest of the rotation as near ``rotation``'s axes as it can be (``1``): a turn about
    a held axis is thereby chosen to be ready for the next holds, and ``rotation`` only settles
    what is still free (the smallest turn alone would swing the other axes)."""
    from scipy.spatial.transform import Rotation

    for h in holds:
        orientation = h.held_orientation()
        if orientation is not None:
            return Rotation.from_quat(orientation).as_matrix()
    axes = [(*pair, 1e3) for h in holds for pair in h.held_axes()]
    axes += [(*pair, 1e2) for h in then for pair in h.held_axes()]
    if not axes:
        return np.asarray(rotation, float)
    world = np.vstack([np.asarray(rotation, float).T] + [d for _, d, _ in axes])
    body = np.vstack([np.eye(3)] + [a for a, _, _ in axes])
    weights = np.r_[np.ones(3), [w for _, _, w in axes]]
    turn, _ = Rotation.align_vectors(world, body, weights=weights)
    return turn.as_matrix()


def attitude_reference(holds: list[Hold], times: np.ndarray, start: np.ndarray) -> np.ndarray:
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
) -> list[Key]:
    """The poses the task pins, in time order: every place (at most ``per_owner`` of each
    constraint, evenly in time), and the demonstrated path at ``config.trial_rate`` [Hz]
    between them, each with what the spec holds of its orientation there (the tightest hold)
    and the attitude reference (:func:`attitude_reference`) where that leaves some free."""
    from scipy.spatial.transform import Rotation

    config = config or PlacementConfig()
    demands = owned_demands(spec, aims, judge)
    holds = [o for o in demands if o.demand.holds_attitude]
    grasp = robot.grasp.homogeneous
    object2ee_inv = robot.grasp.inverse().homogeneous
    reference = {}  # key time [s] -> the attitude reference there (3, 3)

    def key(t: float, p: np.ndarray, owner: str, place: bool) -> Key:
        held = [a for a in holds if a.demand.t_start - 1e-9 <= t <= a.demand.t_end + 1e-9]
        pose = np.eye(4)
        pose[:3, 3] = p
        pose[:3, :3] = reference[t]
        if not held:
            return Key(t, pose @ object2ee_inv, "toward", math.pi, owner, place)
        tight = min(held, key=lambda a: a.demand.tolerance)
        owner = owner if place else tight.id
        d = tight.demand
        orientation = d.held_orientation()
        if orientation is not None:
            pose[:3, :3] = Rotation.from_quat(orientation).as_matrix()
            return Key(t, pose @ object2ee_inv, "pose", d.tolerance, owner, place)
        held_axis, direction = d.held_axes()[0]  # a Key keeps one axis
        axis = grasp[:3, :3] @ np.asarray(held_axis, float)  # the object's axis in the ee frame
        return Key(t, pose @ object2ee_inv, "axis", d.tolerance, owner, place, axis,
                    np.asarray(direction, float))  # fmt: skip

    places = []  # (t, point, owner, place)
    for o in demands:
        pins = o.demand.pins(o.id)
        if not pins:
            continue
        pick = np.unique(np.linspace(0, len(pins) - 1, min(per_owner, len(pins))).round())
        places += [(pins[k].t, pins[k].point, o.id, True) for k in pick.astype(int)]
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
