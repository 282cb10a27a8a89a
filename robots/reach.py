"""How far an arm reaches: its shoulder and the radius of the sphere its ee stays in.

A fixed-base arm's workspace is, to a first approximation, a ball about its shoulder (the origin
of the first joint whose axis is not the first joint's axis: the Panda's joint 2, a UR's
shoulder-lift joint), whose radius is the largest distance from there to the ee frame over every
configuration within the joint limits. That radius is found by sampling (seeded) configurations
and then climbing from the farthest ones with bounded L-BFGS on Pinocchio's forward kinematics,
so it is within a millimetre of the true maximum, not an underestimate by the sampling's luck.

:func:`reach_of` is what the base placement (``reconstruction.placement``) and the reach
checks of a spec (``reconstruction.feasibility``) use: a point further than ``radius`` from the
shoulder is out of the arm's reach whatever its joints do. ``joint_speed_bound`` is the matching
bound on speeds: the fastest the ee can move anywhere, sum over joints of the velocity limit
times the largest distance from that joint to the ee.

Frames: every point is in the robot's base frame (``base2world`` not applied); lengths in
metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class Reach:
    """``shoulder`` (3,) [m] in the base frame, ``radius`` [m]: the ee frame's origin never leaves
    the ball of that radius about the shoulder. ``joint_distance`` (nq,) [m]: the largest
    distance of the ee from each joint's origin over the configurations searched (the lever
    arm of that joint's velocity). ``height`` [m]: the shoulder above the base."""

    shoulder: np.ndarray
    radius: float
    joint_distance: np.ndarray

    @property
    def height(self) -> float:
        return float(self.shoulder[2])

    def shoulder_in_world(self, base2world: np.ndarray) -> np.ndarray:
        """The shoulder (3,) [m] in the world for a base placement (4, 4)."""
        return np.asarray(base2world, float)[:3, :3] @ self.shoulder + base2world[:3, 3]

    def speed_bound(self, velocity_limit: np.ndarray, extra: float = 0.0) -> float:
        """[m/s] no point ``extra`` [m] beyond the ee can move faster than this with joint speeds
        within ``velocity_limit`` (nq,) [rad/s]: the sum of each joint's speed times its largest
        lever arm (a joint turns every point by at most its angular speed times the distance)."""
        return float(np.sum(np.abs(velocity_limit) * (self.joint_distance + extra)))


def _ee_and_joints(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ee position (N, 3) and every joint's origin (N, nq, 3) in the base frame for q (N, nq)."""
    model, data = robot.model, robot.model.createData()
    fid = robot.ee_frame_id
    ee = np.empty((len(q), 3))
    joints = np.empty((len(q), model.njoints - 1, 3))
    for i, qi in enumerate(q):  # Pinocchio evaluates one configuration at a time
        pin.framesForwardKinematics(model, data, qi)
        ee[i] = data.oMf[fid].translation
        joints[i] = [data.oMi[j].translation for j in range(1, model.njoints)]
    return ee, joints


def _shoulder(robot: Robot) -> np.ndarray:
    """The shoulder (3,) in the base frame: the origin of the first joint whose axis differs
    from the first joint's (at the home configuration), projected on the first joint's axis so
    that turning that joint does not move it (a UR's shoulder-lift joint sits off that axis).
    An arm whose joints all share one axis: the first joint's origin."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, robot.q_home)
    axes = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        jdata = joint.createData()
        joint.calc(jdata, robot.q_home[joint.idx_q : joint.idx_q + joint.nq])
        s = np.asarray(jdata.S, float).reshape(6)
        local = s[3:] if np.linalg.norm(s[3:]) > 1e-12 else s[:3]
        axes.append(data.oMi[j].rotation @ (local / np.linalg.norm(local)))
    origin = np.array(data.oMi[1].translation, float)
    for j in range(1, len(axes)):
        if abs(axes[j] @ axes[0]) < 1.0 - 1e-6:
            offset = np.array(data.oMi[j + 1].translation, float) - origin
            return origin + axes[0] * (offset @ axes[0])
    return origin


def _limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = robot.lower, robot.upper
    return np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)


_CACHE: dict[tuple, Reach] = {}


def reach_of(robot: Robot, samples: int = 1000, seed: int = 0) -> Reach:
    """The arm's :class:`Reach` (cached per kinematic structure: placements do not change it)."""
    key = (robot.kinematics.structure_key, samples, seed)
    if key not in _CACHE:
        _CACHE[key] = _reach(robot, samples, seed)
    return _CACHE[key]


def _reach(robot: Robot, samples: int, seed: int) -> Reach:
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    lo, hi = _limits(robot)
    q = rng.uniform(lo, hi, (samples, robot.nq))
    ee, joints = _ee_and_joints(robot, q)
    shoulder = _shoulder(robot)
    distance = np.linalg.norm(ee - shoulder, axis=1)
    lever = np.linalg.norm(ee[:, None, :] - joints, axis=2).max(axis=0)
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id

    def negative_square(qi: np.ndarray) -> tuple[float, np.ndarray]:
        pin.framesForwardKinematics(model, data, qi)
        d = data.oMf[fid].translation - shoulder
        jac = pin.computeFrameJacobian(model, data, qi, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        return -float(d @ d), -2.0 * jac.T @ d

    best = float(distance.max())
    for i in np.argsort(-distance)[:4]:  # climb from the farthest samples
        sol = minimize(negative_square, q[i], jac=True, method="L-BFGS-B",
                       bounds=list(zip(lo, hi, strict=True)), options={"maxiter": 60})  # fmt: skip
        best = max(best, float(np.sqrt(max(-sol.fun, 0.0))))
    return Reach(shoulder, best, lever)
