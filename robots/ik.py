"""Damped least-squares inverse kinematics of a robot's ee frame (Pinocchio).

IK step (Pinocchio's ``log6`` error with its ``Jlog6`` correction, ee frame LOCAL)::

    e  = log6(ee2base_target^-1 * ee2base(q))             (6,) [m, rad], weighted by W
    Je = Jlog6(e) * J_local(q)                              (6, nv)
    dq = -Je^T (Je Je^T + lambda I)^-1 e + (I - Je^+ Je) k (q_mid - q)

Joint limits are kept by clamping each step, and a small null-space pull toward mid-range keeps
redundant arms away from them. :class:`DLSSolver` keeps the state for many solves (naive
cloning warm-starts each sample from the previous one); :func:`solve_ik` is one solve.

:class:`HoldIK` solves for targets that hold only part of the pose (the position, an axis) and
turn what is left free toward a reference in the null space: the IK trial of ``--base auto``
(``reconstruction.placement.trial``) follows the task's keys with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from tacit.robots.registry import Robot

try:  # NumPy's own inverse without its Python-level checks: the same LAPACK call, the same
    # numbers, a third of the time; the IK inverts 3x3 to 6x6 matrices tens of thousands of
    # times in a base search (cairo pouring: 95,000)
    from numpy.linalg import _umath_linalg

    def _inv(a: np.ndarray) -> np.ndarray:
        return _umath_linalg.inv(a, signature="d->d")

except (ImportError, AttributeError):  # pragma: no cover - another NumPy's layout
    _inv = np.linalg.inv

_EYE = {n: np.eye(n) for n in range(1, 13)}  # identities, made once (read only)
for _unit in _EYE.values():
    _unit.flags.writeable = False


def _eye(n: int) -> np.ndarray:
    return _EYE[n] if n in _EYE else np.eye(n)


def _norm(v: np.ndarray) -> float:
    """``np.linalg.norm`` of a vector, as it computes it (the square root of ``v . v``)."""
    return math.sqrt(float(v.dot(v)))


@dataclass(frozen=True)
class IKConfig:
    """Damped least-squares IK settings."""

    damping: float = 1e-4  # [m^2] lambda of the damped pseudo-inverse
    orientation_weight: float = 0.2  # [m/rad] rotation error counts like this many metres
    iterations: int = 8  # [1] per sample, warm-started from the previous sample
    first_iterations: int = 300  # [1] for the first sample, from the home configuration
    tolerance: float = 1e-5  # [m] weighted twist error at which a sample counts as solved
    max_step: float = 0.3  # [rad|m] largest joint change per iteration (infinity norm)
    null_space_gain: float = 0.02  # [1/iteration] pull toward mid-range inside the null space


class DLSSolver:
    """Reusable IK state for one robot (model, data, limits, weights)."""

    def __init__(self, robot: Robot, config: IKConfig):
        self.robot, self.config = robot, config
        self.model = robot.model
        self.data = robot.model.createData()
        self.frame = robot.ee_frame_id
        self.lower, self.upper = robot.lower, robot.upper
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        self.mid = np.where(finite, 0.5 * (self.lower + self.upper), 0.0)
        self.span = np.where(finite, self.upper - self.lower, 2.0 * np.pi)
        self.weight = np.r_[np.ones(3), np.full(3, config.orientation_weight)]

    def error(self, q: np.ndarray, target2base: pin.SE3) -> tuple[np.ndarray, pin.SE3]:
        pin.framesForwardKinematics(self.model, self.data, q)
        target2ee = target2base.actInv(self.data.oMf[self.frame])  # ee in target frame
        return pin.log6(target2ee).vector, target2ee

    def solve(self, q: np.ndarray, target2base: pin.SE3, iterations: int) -> tuple[np.ndarray, int]:
        cfg = self.config
        nv = self.model.nv
        for it in range(iterations):
            err, target2ee = self.error(q, target2base)
            werr = self.weight * err
            if _norm(werr) < cfg.tolerance:
                return q, it
            jac = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL)
            jac = self.weight[:, None] * (pin.Jlog6(target2ee) @ jac)
            gram_inv = _inv(jac @ jac.T + cfg.damping * _eye(6))
            pinv = jac.T @ gram_inv
            dq = -pinv @ werr
            pull = cfg.null_space_gain * (self.mid - q) / (0.5 * self.span) ** 2
            dq += (_eye(nv) - pinv @ jac) @ pull
            peak = np.max(np.abs(dq))
            if peak > cfg.max_step:
                dq *= cfg.max_step / peak
            q = np.clip(pin.integrate(self.model, q, dq), self.lower, self.upper)
        return q, iterations


def solve_ik(
    robot: Robot,
    ee2world: pin.SE3 | np.ndarray,
    q0: np.ndarray | None = None,
    config: IKConfig | None = None,
    iterations: int | None = None,
) -> tuple[np.ndarray, float, float]:
    """Joint positions (nq,) [rad] that put the ee at ``ee2world`` (SE3 or 4x4), within limits.

    Returns ``(q, position_error [m], orientation_error [rad])``; starts from ``q0`` (default the
    robot's home configuration).
    """
    config = config or IKConfig()
    solver = DLSSolver(robot, config)
    target = ee2world if isinstance(ee2world, pin.SE3) else pin.SE3(np.asarray(ee2world))
    target2base = robot.base.actInv(target)
    q = np.clip(robot.q_home if q0 is None else np.asarray(q0, float), solver.lower, solver.upper)
    q, _ = solver.solve(q, target2base, iterations or config.first_iterations)
    err, _ = solver.error(q, target2base)
    return q, float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))


def ee_targets(robot: Robot, object2world: np.ndarray) -> np.ndarray:
    """``ee2base = base^-1 * object2world * (object2ee)^-1`` (N, 4, 4) from object poses."""
    object2world = np.asarray(object2world, dtype=float).reshape(-1, 4, 4)
    world2base = robot.base.inverse().homogeneous
    ee2object = robot.grasp.inverse().homogeneous
    return world2base @ object2world @ ee2object


def object_shift_joints(
    robot: Robot, q: np.ndarray, shift: np.ndarray, weight: np.ndarray | None = None
) -> np.ndarray:
    """Joint displacements (K, nq) [rad | m] that move the object's origin by ``shift`` (K, 3)
    [m, world] at joint positions ``q`` (K, nq), its orientation kept, to first order.

    At every row with a shift, the damped weighted minimum-norm solution of ``J dq = (shift, 0)``
    (``J`` the object origin's 6 x nq world Jacobian): ``dq = W^-1 J^T (J W^-1 J^T + d I)^-1
    (shift, 0)``, which minimises ``sum_i weight_i dq_i^2`` (default: every joint alike), ``d``
    being ``IKConfig.damping`` times the mean diagonal of ``J W^-1 J^T``. With
    ``weight = 1 / a_max^2`` it minimises ``sum_i (dq_i / a_max_i)^2``: a shift's joint
    accelerations measured against the limits ``a_max``. Rows without a shift are zero."""
    q = np.atleast_2d(np.asarray(q, float))
    shift = np.asarray(shift, float).reshape(len(q), 3)
    nv = robot.model.nv
    w_inv = np.ones(nv) if weight is None else 1.0 / np.asarray(weight, float)
    damping = IKConfig().damping
    model, data, frame = robot.model, robot.model.createData(), robot.ee_frame_id
    base_rotation = robot.base.rotation
    object2ee = robot.grasp.translation
    out = np.zeros((len(q), nv))
    for k in np.flatnonzero(np.linalg.norm(shift, axis=1) > 0.0):
        jac = pin.computeFrameJacobian(model, data, q[k], frame, pin.LOCAL_WORLD_ALIGNED)
        lever = data.oMf[frame].rotation @ object2ee  # [m] ee origin to object origin, base
        linear = jac[:3] - pin.skew(lever) @ jac[3:]  # the object origin's velocity, base
        jac_object = np.vstack([base_rotation @ linear, base_rotation @ jac[3:]])  # world
        target = np.r_[shift[k], np.zeros(3)]  # [m, rad] the orientation kept
        m = len(target)
        weighted = jac_object * w_inv[None, :]
        scale = float(np.trace(weighted @ jac_object.T)) / m  # damping relative to J W^-1 J^T
        gram = weighted @ jac_object.T + damping * scale * np.eye(m)
        out[k] = weighted.T @ np.linalg.solve(gram, target)
    return out


class HoldIK:
    """Damped least-squares IK of a placed robot at targets that hold part of the pose: the whole
    pose (``hold`` "pose"), the position and one axis ("axis": the ee's ``axis`` (3,) within
    ``angle`` / 2 of the world ``direction`` (3,)), or the position alone ("toward"): what
    counts, the primary task. Where that leaves the rotation free, a secondary task in its null
    space turns it toward the target's own rotation (that of its ``ee2world`` (4, 4)), and a
    pull toward mid-range in what is left keeps a redundant arm away from its limits. Errors
    and Jacobians in the base frame (``LOCAL_WORLD_ALIGNED``); a joint a step would drive past
    its limit is held still for that step.

    A target is any object with ``ee2world``, ``hold``, ``angle``, ``axis`` and ``direction``
    (``reconstruction.placement.attitude.Key``); reached means within ``position_tolerance``
    [m] and, where the orientation counts, ``orientation_tolerance`` [rad] (or the target's own
    ``angle`` if tighter)."""

    damping = 1e-4  # [m^2]
    axis_weight = 0.2  # [m] per unit of axis error (as the clone weighs rotations)
    max_step = 0.3  # [rad] largest joint change per iteration
    null_space_gain = 0.1  # [1/iteration]
    settled = 1e-3  # [rad] a step this small ends the solve once the primary task is met
    turn_damping = 1e-2  # [m^2] of the turn toward the reference: gentle where it is ill-posed
    turn_iterations = 15  # [1] at most per key once what counts is met (the next goes on)

    def __init__(
        self,
        robot: Robot,
        position_tolerance: float,
        orientation_tolerance: float,
        rng: np.random.Generator,
    ):
        self.robot, self.rng = robot, rng
        self.position_tolerance = float(position_tolerance)
        self.orientation_tolerance = float(orientation_tolerance)
        self.model, self.data = robot.model, robot.model.createData()
        self.frame = robot.ee_frame_id
        self.lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
        self.hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
        self.mid, self.span = 0.5 * (self.lo + self.hi), self.hi - self.lo
        self.world2base = robot.base.inverse().homogeneous

    def _error(self, key: Any, q: np.ndarray, jacobian: bool):
        """(primary error, whether the key is reached, primary Jacobian, secondary error,
        secondary Jacobian); the Jacobians None without ``jacobian``, the secondary None where
        the primary task holds the whole orientation."""
        pin.framesForwardKinematics(self.model, self.data, q)
        ee = self.data.oMf[self.frame]
        target = self.world2base @ key.ee2world
        e = [target[:3, 3] - ee.translation]
        ok = _norm(e[0]) <= self.position_tolerance
        rot = self.axis_weight * pin.log3(target[:3, :3] @ ee.rotation.T)  # world-aligned
        if key.hold == "pose":
            e.append(rot)
            ok &= _norm(rot) <= self.axis_weight * min(key.angle, self.orientation_tolerance)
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
            rows.append(self.axis_weight * -pin.skew(ee.rotation @ key.axis) @ j[3:])
        j2 = None if second is None else self.axis_weight * j[3:]
        return np.concatenate(e), bool(ok), np.vstack(rows), second, j2

    def _pinv(self, jac: np.ndarray, damping: float | None = None) -> np.ndarray:
        damping = self.damping if damping is None else damping
        return jac.T @ _inv(jac @ jac.T + damping * _eye(len(jac)))

    def solve(self, key: Any, q: np.ndarray, iterations: int) -> np.ndarray | None:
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
            if free.all():  # the usual case: nothing held, the products with I skipped
                hold, jac_free = _eye(len(q)), jac
            else:
                hold = np.diag(free.astype(float))
                jac_free = jac @ hold
            pinv = self._pinv(jac_free)
            dq = pinv @ e
            null = hold - pinv @ jac_free
            if e2 is not None:
                j2n = j2 @ null
                pinv2 = self._pinv(j2n, self.turn_damping)
                dq = dq + null @ (pinv2 @ (e2 - j2 @ dq))
                null = null @ (_eye(len(q)) - pinv2 @ j2n)
            pull = self.null_space_gain * (self.mid - q) / (0.5 * self.span) ** 2
            total = dq + null @ pull
            scale = min(1.0, self.max_step / max(np.max(np.abs(total)), 1e-12))
            after = q + scale * total
            over = free & ((after > self.hi) | (after < self.lo))
            if not over.any():
                return dq, total
            free &= ~over
        return dq, total

    def _solve(self, key: Any, q: np.ndarray, iterations: int, turn: bool) -> np.ndarray | None:
        q = np.clip(np.asarray(q, float), self.lo, self.hi)
        for it in range(iterations):
            e, ok, jac, e2, j2 = self._error(key, q, jacobian=True)
            dq, total = self._step(q, e, jac, e2 if turn else None, j2)
            if ok and _norm(e) < 1e-4:
                if np.max(np.abs(dq)) < self.settled or it >= self.turn_iterations:
                    return q  # the next key goes on turning from here
            peak = np.max(np.abs(total))
            if peak > self.max_step:
                total = total * (self.max_step / peak)
            q = np.clip(pin.integrate(self.model, q, total), self.lo, self.hi)
        return q if self._error(key, q, jacobian=False)[1] else None

    def shortfall(self, key: Any, q: np.ndarray) -> float:
        """How far ``q`` misses ``key``, as the largest share of its tolerance [1] over what
        counts (the position; the orientation or the axis where they count): 0 reached exactly,
        1 at the edge of being reached."""
        e, _, _, _, _ = self._error(key, q, jacobian=False)
        out = float(np.linalg.norm(e[:3])) / self.position_tolerance
        if key.hold == "pose":
            angle = float(np.linalg.norm(e[3:])) / self.axis_weight
            out = max(out, angle / min(key.angle, self.orientation_tolerance))
        elif key.hold == "axis":
            a = self.data.oMf[self.frame].rotation @ key.axis
            d = self.world2base[:3, :3] @ key.direction
            angle = math.acos(float(np.clip(a @ d, -1.0, 1.0)))
            out = max(out, angle / (0.5 * key.angle))
        return out

    def seeds(self, count: int) -> list[np.ndarray]:
        return [self.robot.q_home] + [self.rng.uniform(self.lo, self.hi) for _ in range(count)]

    def margin(self, q: np.ndarray) -> float:
        """The smallest distance to a joint limit, relative to the joint's range [1]."""
        return float(np.min(np.minimum(q - self.lo, self.hi - q) / self.span))

    def anywhere(self, key: Any) -> np.ndarray | None:
        for seed in self.seeds(3):
            q = self.solve(key, seed, 300)
            if q is not None:
                return q
        return None
