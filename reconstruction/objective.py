"""The reconstruction NLP's objective: smooth joints, a weak pull toward the demonstration
where nothing was approved, and the slacks' price."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.constraints.knots import dot

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.constraints.base import JudgeConfig
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.problem import OptimizerOptions


@dataclass(frozen=True)
class Knots:
    """The symbolic quantities at the knots: times ``t`` (K,) [s], object positions ``pos``
    (3, K), rotations ``rv`` (9, K), joint velocities ``qd`` (nq, K-1) and accelerations
    ``qdd`` (nq, K-2) by finite differences."""

    t: np.ndarray
    pos: Any
    rv: Any
    qd: Any
    qdd: Any


@dataclass(frozen=True)
class Objective:
    """The objective ``f`` and what it decided: the knots no constraint covers (``free``), those
    pulled toward the demonstration, the slacks' owners in order, the slacks and their scales."""

    f: Any
    free: np.ndarray
    pulled: list[int]
    owners: list
    slacks: Any
    scale: np.ndarray


def objective(
    ctx: KnotContext,
    spec: TaskSpec,
    options: OptimizerOptions,
    judge: JudgeConfig,
    reference: Trajectory | None,
    knots: Knots,
    covered: np.ndarray,
) -> Objective:
    """Smoothness and velocity at every knot, the weak pull toward the smoothed demonstration at
    the knots no constraint covers (never the first or last), and every slack counted in its
    constraint's tolerances (``slack_scales``): the relaxed problem gives up least, relative to
    what each allows, and its slacks rank alike; the tightest tolerance weighs ``slack_weight``
    (larger weights cost IPOPT many refactorisations)."""
    t, h, nq = knots.t, np.diff(knots.t), knots.qd.shape[0]
    duration = float(t[-1])
    weight = np.r_[h[0] / 2, (h[1:] + h[:-1]) / 2, h[-1] / 2]  # (K,) [s] time per knot
    free = ~covered
    free[0] = free[-1] = False
    pulled = [int(k) for k in np.flatnonzero(free)] if reference is not None else []

    def param(name: str, value: Any) -> ca.MX:
        return ctx.global_param(name, value)

    per_time = param("per_duration_joint", 1.0 / (duration * nq))
    f = (
        param("smoothness_weight", options.smoothness_weight)
        * ca.sum1(ca.sum2(knots.qdd**2 * ca.repmat(param("knot_time", weight[1:-1]).T, nq, 1)))
        * per_time
        + param("velocity_weight", options.velocity_weight)
        * ca.sum1(ca.sum2(knots.qd**2 * ca.repmat(param("spacing", h).T, nq, 1)))
        * per_time
    )
    if pulled:
        ref_p, ref_r = _reference_at(reference, t[pulled])
        pull_p = ca.sum1((knots.pos[:, pulled] - param("reference_p", ref_p)) ** 2)
        pull_r = 1.0 - 0.5 * (dot(knots.rv[:, pulled], param("reference_R", ref_r)) - 1.0)
        pull = (
            param("pull_position_weight", options.pull_position_weight) * pull_p
            + param("pull_orientation_weight", options.pull_orientation_weight) * pull_r
        )
        time = param("pulled_time", weight[pulled] / duration).T
        f = f + ca.sum2(pull * time)
    owners = list(ctx.owners.values())
    slacks = ca.vertcat(*[o.slack for o in owners])
    scale = slack_scales(spec, owners, options, judge)
    weights = param("slack_weights", options.slack_weight * scale.min() / scale)
    return Objective(f + ca.dot(weights, slacks), free, pulled, owners, slacks, scale)


def slack_scales(
    spec: TaskSpec, owners: list, options: OptimizerOptions, judge: JudgeConfig
) -> np.ndarray:
    """One tolerance of every owner (anchors and constraints, in slack order) in its slack's
    unit: the anchors' ``start_tolerance`` [m], each constraint's ``slack_scale``."""
    constraints = {c.id: c for c in spec.constraints}
    scale = []
    for o in owners:
        c = constraints.get(o.id)
        if c is None or (o.id in ("start", "goal") and o.kind == o.id):
            scale.append(options.start_tolerance)
        else:
            scale.append(max(float(c.slack_scale(judge)), 1e-9))
    return np.asarray(scale, float)


def _reference_at(reference: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference positions (3, K) and rotations (9, K, column-major vec) at the knot times."""
    k_count = len(t)
    position, quat = reference.sample(t)
    rot = Rotation.from_quat(quat).as_matrix()  # (K, 3, 3)
    return position.T, rot.transpose(0, 2, 1).reshape(k_count, 9).T
