"""The optimiser's warm start: joint positions at the knots the solve starts from.

IK of the smoothed demonstration (without one, of a path through the spec's own anchors,
:func:`anchor_path`) at the knot times, each knot from the last (or, for a base the search
chose, from the configuration its IK trial followed the path with), smoothed in joint space
(:func:`smooth_joints`, Savitzky-Golay on any knot spacing) over no more than a constraint
allows near its interval, then moved by what the constraints add (a shake's shift) through
the arm's Jacobian within its acceleration limits (:func:`warm_start`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation, Slerp

from tacit.core.trajectory import Trajectory
from tacit.reconstruction.problem import Problem, joint_limits

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.reconstruct import ReconstructionConfig
    from tacit.robots.registry import Robot


def anchor_path(spec: TaskSpec, t: np.ndarray) -> Trajectory:
    """A path through the spec's own anchors at times ``t`` (K,): start, the constraints'
    keyframes (``Constraint.path_keys``: waypoints held over their dwell, contact paths,
    orientation holds), goal; positions linear, orientations by Slerp. The warm start without a
    demo."""
    p_keys = [
        (0.0, np.asarray(spec.start.position)),
        (float(spec.duration), np.asarray(spec.goal.position)),
    ]
    r_keys = [
        (0.0, np.asarray(spec.start.orientation)),
        (float(spec.duration), np.asarray(spec.goal.orientation)),
    ]
    for c in spec.constraints:
        positions, orientations = c.path_keys()
        p_keys += positions
        r_keys += orientations
    p_t = [k[0] for k in p_keys]
    order = np.argsort(p_t, kind="stable")
    pt = np.asarray(p_t, float)[order]
    px = np.asarray([k[1] for k in p_keys], float)[order]
    position = np.stack([np.interp(t, pt, px[:, j]) for j in range(3)], axis=-1)
    r_t = [k[0] for k in r_keys]
    order = np.argsort(r_t, kind="stable")
    rt = np.asarray(r_t, float)[order]
    rq = np.asarray([k[1] for k in r_keys], float)[order]
    keep = np.r_[True, np.diff(rt) > 1e-9]  # Slerp needs strictly increasing times
    rt, rq = rt[keep], rq[keep]
    if len(rt) < 2:
        quat = np.tile(rq[0], (len(t), 1))
    else:
        quat = Slerp(rt, Rotation.from_quat(rq))(np.clip(t, rt[0], rt[-1])).as_quat()
    return Trajectory(t, position, quat, source="spec anchors")


# ----- IK seeds -----------------------------------------------------------------------------
def start_configuration(
    robot: Robot, object2world: np.ndarray, config: ReconstructionConfig
) -> np.ndarray:
    """Joint positions (nq,) reaching the object pose ``object2world`` (4, 4): from the home
    configuration, else the best of ``ik_restarts`` seeded random seeds inside the limits."""
    from tacit.robots.ik import IKConfig, ee_targets, solve_ik

    ee2world = robot.base.homogeneous @ ee_targets(robot, object2world)[0]
    weight = IKConfig().orientation_weight  # [m/rad], as the clone weighs them

    def score(sol):
        return sol[1] + weight * sol[2]  # [m] + [m/rad] * [rad]

    best = solve_ik(robot, ee2world)
    if score(best) < 1e-4:
        return best[0]
    rng = np.random.default_rng(config.ik_seed)
    lo, hi = robot.lower, robot.upper
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    for _ in range(config.ik_restarts):
        sol = solve_ik(robot, ee2world, q0=rng.uniform(lo, hi))
        if score(sol) < score(best):
            best = sol
    return best[0]


def first_pose(traj: Trajectory) -> np.ndarray:
    return traj.poses[np.array([0])].as_matrix()


def smooth_joints(t: np.ndarray, q: np.ndarray, window: float | np.ndarray) -> np.ndarray:
    """Joint positions ``q`` (K, nq) at knot times ``t`` (K,) [s] smoothed by a local quadratic
    least-squares fit over ``window`` [s] (one number, or one per knot (K,)): IK of a sampled path
    has acceleration spikes that would cost IPOPT iterations to remove.

    This is Savitzky-Golay's filter on any knot spacing: each knot's value is the quadratic
    fitted to the knots within half a window either side of it, evaluated there; near the ends
    the window is that of the first (last) knot whose window fits inside ``[t[0], t[-1]]``, as
    ``savgol_filter(..., mode="interp")`` does, and on uniform knots the result is exactly that
    filter's with the odd window of ``2 int(window / 2 / dt) + 1`` knots. A knot whose window
    holds fewer than 5 knots (or is longer than the trajectory) keeps its value."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    half = 0.5 * np.broadcast_to(np.asarray(window, float), t.shape)  # [s]
    eps = 1e-9 * max(float(t[-1] - t[0]), 1.0)  # [s] so that windows of whole steps are whole
    # a window is cut by an end when it would hold a knot beyond it, the grid continued at its
    # end spacing (on uniform knots: when it would hold fewer knots than a whole one)
    before, after = 2 * t[0] - t[1], 2 * t[-1] - t[-2]  # [s] those knots
    out = q.copy()
    for k in range(len(t)):
        r = half[k] + eps
        centre = k
        if t[k] - before <= r:  # shifted inside, as savgol's "interp" mode
            centre = int(np.searchsorted(t, before + r, side="right"))
        elif after - t[k] <= r:
            centre = int(np.searchsorted(t, after - r)) - 1
        if not 0 <= centre < len(t) or t[centre] - before <= r or after - t[centre] <= r:
            continue  # the window is longer than the knots
        lo = int(np.searchsorted(t, t[centre] - r))
        hi = int(np.searchsorted(t, t[centre] + r, side="right"))
        if hi - lo < 5:
            continue
        d = t[lo:hi] - t[centre]
        scale = max(float(np.max(np.abs(d))), 1e-12)  # [s] conditions the quadratic's basis
        basis = np.vander(d / scale, 3, increasing=True)  # (n, 3)
        coef = np.linalg.lstsq(basis, q[lo:hi], rcond=None)[0]  # (3, nq)
        x = (t[k] - t[centre]) / scale
        out[k] = coef[0] + x * coef[1] + x * x * coef[2]
    return out


def warm_start_windows(spec: TaskSpec, t: np.ndarray, window: float) -> np.ndarray:
    """The joint-smoothing window (K,) [s] at each knot ``t`` (K,) [s]: ``window``, but near a
    constraint that allows less (``Constraint.warm_start_window``: a quarter period of a shake)
    no longer than what keeps the window out of its interval, and at least that allowance: a
    knot ``d`` seconds from the interval gets ``max(limit, min(window, 2 d))``. Smoothing thus
    fades out toward the interval instead of stopping at a step."""
    t = np.asarray(t, float)
    out = np.full(len(t), float(window))
    for c in spec.constraints:
        limit = c.warm_start_window()
        if limit is None or limit >= window:
            continue
        distance = np.maximum(np.maximum(c.t_start - t, t - c.t_end), 0.0)  # [s]
        out = np.minimum(out, np.maximum(limit, np.minimum(window, 2.0 * distance)))
    return out


def warm_start(
    problem: Problem,
    spec: TaskSpec,
    robot: Robot,
    reference: Trajectory | None,
    config: ReconstructionConfig,
    q_start: np.ndarray | None = None,
    seeds: np.ndarray | None = None,
) -> np.ndarray:
    """Joint positions (K, nq) at the knots: IK of the smoothed demonstration (or, without one,
    of the spec's anchor path), smoothed in joint space (:func:`smooth_joints`, any knot
    spacing) over no more than a constraint allows near its interval
    (:func:`warm_start_windows`), then moved by what the constraints add
    (``Constraint.warm_start_shift``: a shake) through the arm's Jacobian
    (``robots.ik.object_shift_joints``): the object's orientation kept, the joints weighed by
    their acceleration limits, and the whole shift scaled down until its own joint
    accelerations stay within ``config.warm_start_shift_share`` of every limit. The warm start
    then shakes at the spec's frequency but, where the full shake would exceed the limits, at a
    fraction of its amplitude; the optimiser adds the rest (IK of the path plus the full shift
    can exceed the joints' acceleration limits).

    The IK is cloning's, each knot warm-started from the last (from ``q_start``, else from the
    IK of the first pose); with ``seeds`` (K, nq) [rad] (a chosen base: the configurations its
    IK trial followed the path with, ``BasePlan.joint_path``) each knot starts from its own
    seed instead, so that it cannot drift away into another configuration or a joint limit."""
    from tacit.reconstruction.cloning import clone
    from tacit.robots.ik import object_shift_joints

    guide = (
        Trajectory(problem.t, *reference.sample(problem.t))
        if reference is not None
        else anchor_path(spec, problem.t)
    )
    windows = warm_start_windows(spec, problem.t, config.warm_start_window)
    if seeds is not None:
        q = smooth_joints(problem.t, track_from_seeds(robot, guide, seeds), windows)
    else:
        if q_start is None:  # else: the start the base placement's trial followed the path from
            q_start = start_configuration(robot, first_pose(guide), config)
        warm = clone(robot, guide, q_start=q_start)
        q = smooth_joints(problem.t, warm.q, windows)
    shift = np.zeros((problem.knots, 3))
    for c in spec.constraints:
        extra = c.warm_start_shift(problem.t)
        if extra is not None:
            shift += extra
    if not np.any(shift):
        return q
    a_max = joint_limits(robot, problem.options)[3]  # [rad/s^2]
    dq = object_shift_joints(robot, q, shift, weight=1.0 / a_max**2)
    ratio = float((np.abs(second_differences(problem.t, dq)).max(axis=0) / a_max).max())  # [1]
    return q + dq * min(1.0, config.warm_start_shift_share / max(ratio, 1e-12))


def second_differences(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Joint accelerations (K - 2, nq) of ``q`` (K, nq) at the inner knots ``t`` (K,) [s], on any
    spacing: the optimiser's ``2 (qd_k - qd_{k-1}) / (h_k + h_{k-1})``."""
    h = np.diff(t)
    qd = np.diff(q, axis=0) / h[:, None]
    return (qd[1:] - qd[:-1]) * (2.0 / (h[1:] + h[:-1]))[:, None]


def track_from_seeds(robot: Robot, path: Trajectory, seeds: np.ndarray) -> np.ndarray:
    """Joint positions (K, nq) reaching the object poses of ``path`` (K samples), each by
    cloning's damped least-squares IK from its own seed (``seeds`` (K, nq) [rad]) with the
    per-sample budget of a warm-started clone."""
    from tacit.robots.ik import DLSSolver, IKConfig, ee_targets

    ik = IKConfig()
    solver = DLSSolver(robot, ik)
    targets = ee_targets(robot, path.poses.as_matrix())
    out = np.empty((len(targets), robot.nq))
    for k, (target, seed) in enumerate(zip(targets, seeds, strict=True)):
        seed = np.clip(np.asarray(seed, float), solver.lower, solver.upper)
        out[k] = solver.solve(seed, pin.SE3(target), ik.iterations)[0]
    return out
