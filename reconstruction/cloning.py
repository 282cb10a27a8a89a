"""Naive demonstration cloning: what "replay the demonstration" means without task knowledge.

Every raw demonstrated object pose (noise and all, at the demonstration's own timestamps) is
turned into an ee target ``ee2world = object2world * (object2ee)^-1`` and reached by damped
least-squares IK on the Pinocchio model, warm-started from the previous sample; the first
sample starts from the robot's home configuration with a longer budget. Joint limits are kept
by clamping each step, and a small null-space pull toward mid-range keeps redundant arms away
from them (``robots.ik``, the robot's own IK). The result tracks the demonstration as closely as
the arm allows and knows nothing about the task: an edited spec cannot change it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.robots.ik import DLSSolver, IKConfig, ee_targets, solve_ik
from tacit.robots.registry import Robot

__all__ = ["CloneResult", "CloningConfig", "clone", "ee_targets", "solve_ik"]

# Cloning is damped least-squares IK sample by sample: its settings are the IK's.
CloningConfig = IKConfig


@dataclass(frozen=True, eq=False)
class CloneResult:
    """Joint trajectory of the clone.

    t: (N,) [s] demonstration timestamps from the demo's first sample (spec time).
    q: (N, nq) [rad] joint positions in model order.
    position_error: (N,) [m] distance of the ee to its target. orientation_error: (N,) [rad].
    iterations: (N,) IK iterations used. solve_time: [s] wall time of the whole clone.
    """

    t: np.ndarray
    q: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    iterations: np.ndarray
    solve_time: float

    @property
    def residual(self) -> np.ndarray:
        """Per-sample residual ``(position_error [m], orientation_error [rad])`` as (N, 2)."""
        return np.stack([self.position_error, self.orientation_error], axis=-1)


def clone(
    robot: Robot,
    demo: Trajectory,
    config: CloningConfig | None = None,
    q_start: np.ndarray | None = None,
) -> CloneResult:
    """Track the raw demonstrated object poses of ``demo`` with the robot's ee (through the grasp).

    Only valid samples are tracked (the raw CSV has no filled-in samples); the result keeps their
    timestamps, counted from the demonstration's first sample like the spec's times.
    ``q_start`` (nq,) seeds the first solve instead of the home configuration.
    """
    config = config or CloningConfig()
    keep = np.asarray(demo.valid, bool) & np.all(np.isfinite(demo.position), axis=1)
    if keep.sum() < 2:
        raise InputError("fewer than 2 valid demonstration samples to clone", demo.source)
    t = demo.t[keep] - demo.t[0]  # spec times count from the start of the demonstration
    object2world = demo.poses[np.flatnonzero(keep)].as_matrix()
    targets = ee_targets(robot, object2world)

    start = time.perf_counter()
    solver = DLSSolver(robot, config)
    n = len(t)
    q_out = np.empty((n, robot.nq))
    pos_err = np.empty(n)
    rot_err = np.empty(n)
    iters = np.empty(n, dtype=int)
    q = np.clip(
        robot.q_home if q_start is None else np.asarray(q_start, float), solver.lower, solver.upper
    )
    for i in range(n):  # sequential by nature: each solve warm-starts from the previous one
        target = pin.SE3(targets[i])
        budget = config.first_iterations if i == 0 else config.iterations
        q, iters[i] = solver.solve(q, target, budget)
        err, _ = solver.error(q, target)
        q_out[i] = q
        pos_err[i] = np.linalg.norm(err[:3])
        rot_err[i] = np.linalg.norm(err[3:])
    # log6's linear part is in the target frame, its norm is the ee position error only when the
    # rotation error is small; report the exact distance instead.
    ee = robot.ee_placements(q_out)
    pos_err = np.linalg.norm(ee[:, :3, 3] - (robot.base.homogeneous @ targets)[:, :3, 3], axis=1)
    return CloneResult(t, q_out, pos_err, rot_err, iters, time.perf_counter() - start)
