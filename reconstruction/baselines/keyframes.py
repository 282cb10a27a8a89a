"""``keyframes``: keyframe-based learning from demonstration (Akgun et al., 2012).

The demonstration is reduced to its keyframes, the poses that matter: the spec's start (t = 0),
every approved waypoint, held for its dwell (``t_start`` to ``t_end``), and the spec's goal
(t = ``duration``), all at the demonstrated times. Consecutive keyframes are joined by a
minimum-jerk segment (Flash and Hogan): position ``p0 + s (p1 - p0)`` and orientation
``R0 exp(s log(R0^T R1))`` with ``s = 10 u^3 - 15 u^4 + 6 u^5``, ``u`` the fraction of the
segment's time, so the object is at rest at every keyframe. A waypoint without an orientation
keeps the demonstration's (smoothed) orientation at the middle of its dwell, as a recorded
keyframe would; without a demonstration, the orientation interpolated (Slerp, in time) between
the keyframes that have one. It holds waypoints, and knows nothing of contact, speed or how
the object is held in between. An edited spec (a waypoint or the goal moved) moves it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from tacit.core.trajectory import Trajectory
from tacit.features.constraints import Waypoint
from tacit.reconstruction.baselines.base import Baseline, BaselineInputs

EPS_T = 1e-9  # [s] keyframes closer in time than this are one


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """The minimum-jerk time scaling ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` (N,) of ``u`` in [0, 1]:
    s(0) = 0, s(1) = 1, zero velocity and acceleration at both ends."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    return u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def keyframes(spec, reference: Trajectory | None = None) -> tuple[np.ndarray, ...]:
    """The keyframes of a spec: times (M,) [s], positions (M, 3) [m], quaternions (M, 4)
    (object2world, scalar last), in time order; a waypoint's dwell is two keyframes of one pose.
    ``reference``: the smoothed demonstration, for waypoints without an orientation."""
    duration = float(spec.duration)
    keys: list[tuple[float, np.ndarray, np.ndarray | None]] = [
        (0.0, np.asarray(spec.start.position, float), np.asarray(spec.start.orientation, float))
    ]
    waypoints = sorted(
        (c for c in spec.constraints if isinstance(c, Waypoint)), key=lambda c: c.t_start
    )
    for w in waypoints:
        t0, t1 = float(np.clip(w.t_start, 0.0, duration)), float(np.clip(w.t_end, 0.0, duration))
        quat = None if w.orientation is None else np.asarray(w.orientation, float)
        if quat is None and reference is not None:
            quat = reference.sample(np.array([0.5 * (t0 + t1)]))[1][0]
        position = np.asarray(w.position, float)
        keys += [(t0, position, quat), (t1, position, quat)]
    keys.append(
        (duration, np.asarray(spec.goal.position, float), np.asarray(spec.goal.orientation, float))
    )
    keys.sort(key=lambda k: k[0])  # stable: at equal times the later-listed keyframe follows
    kept: list[tuple[float, np.ndarray, np.ndarray | None]] = []
    for key in keys:
        if kept and key[0] - kept[-1][0] <= EPS_T:  # one keyframe: the later pose wins
            kept[-1] = (key[0], key[1], kept[-1][2] if key[2] is None else key[2])
        else:
            kept.append(key)
    times = np.array([k[0] for k in kept])
    known = [i for i, k in enumerate(kept) if k[2] is not None]  # start and goal at least
    slerp = Slerp(times[known], Rotation.from_quat([kept[i][2] for i in known]))
    quats = slerp(times).as_quat()  # the given orientations, and the rest interpolated
    return times, np.array([k[1] for k in kept]), quats


def interpolate(
    times: np.ndarray, positions: np.ndarray, quats: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Poses at ``t`` (N,) [s] on minimum-jerk segments between keyframes ``times`` (M,),
    ``positions`` (M, 3), ``quats`` (M, 4); held before the first and after the last. Returns
    positions (N, 3) and quaternions (N, 4)."""
    t = np.asarray(t, float)
    if len(times) == 1:
        return np.tile(positions[0], (len(t), 1)), np.tile(quats[0], (len(t), 1))
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    s = minimum_jerk((t - times[seg]) / (times[seg + 1] - times[seg]))
    position = positions[seg] + s[:, None] * (positions[seg + 1] - positions[seg])
    rot = Rotation.from_quat(quats)
    step = (rot[:-1].inv() * rot[1:]).as_rotvec()  # (M-1, 3): each segment's rotation, shortest
    quat = (rot[seg] * Rotation.from_rotvec(s[:, None] * step[seg])).as_quat()
    return position, quat


class Keyframes(Baseline):
    """Minimum-jerk segments through start, waypoints (held) and goal."""

    name: ClassVar[str] = "keyframes"
    ORDER: ClassVar[int] = 30
    needs_demo: ClassVar[bool] = False
    summary: ClassVar[str] = (
        "keyframe LfD: start, every waypoint (held for its dwell), goal; minimum-jerk between"
    )

    def object_path(self, inputs: BaselineInputs) -> Trajectory:
        times, positions, quats = keyframes(inputs.spec, inputs.reference)
        position, quat = interpolate(times, positions, quats, inputs.t)
        return Trajectory(inputs.t, position, quat, source="keyframes")
