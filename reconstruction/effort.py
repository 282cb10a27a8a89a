"""Joint-effort rows of the reconstruction NLP: the arm's inverse dynamics at every knot.

At every knot ``k`` the joint efforts ``tau_k = RNEA(q_k, v_k, a_k)`` (``robots.dynamics``, the
CasADi recursive Newton-Euler algorithm from the same Pinocchio model as the kinematics, with
the payload's point mass at the object frame) stay within ``effort_share`` of the URDF's effort
limits. The velocities and accelerations are the ones the NLP already constrains: ``a_k`` the
second difference ``2 (qd_k - qd_{k-1}) / (h_k + h_{k-1})`` of the velocity limits' rows and
``v_k`` the second-order central difference ``(h_k qd_{k-1} + h_{k-1} qd_k) / (h_{k-1} + h_k)``
(``numpy.gradient``'s on any spacing); at the two ends the interval's velocity and no
acceleration (the export's spline is at rest there). Joints without a limit in the URDF get no
row. Gravity is the world's turned into the base frame (a chosen base is upright).

The payload's mass, its position and gravity are parameters; the inertias are in the graph, so
:func:`effort_rows` returns a key for the solver cache.

Where the rows go (``OptimizerOptions.effort_rows``): the exact Hessian of the inverse dynamics
at every knot makes the NLP several times slower to build, and a replay within its velocity
and acceleration limits rarely comes near an effort limit, so by default ("active") the first
solve has none; the solution's efforts at the knots are then computed (``pinocchio.rnea`` on
the same differences) and, where one exceeds ``effort_share`` of its limit, rows are added at
those knots and their neighbours and the problem solved again from that solution
(:func:`enforce_efforts`). "all" puts rows at every knot from the start.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from tacit.core.errors import InputError
from tacit.robots.dynamics import GRAVITY, base_gravity, dynamics_of, model_key, payload_site

if TYPE_CHECKING:
    from collections.abc import Callable

    from tacit.features.constraints.knots import KnotContext
    from tacit.reconstruction.problem import OptimizerOptions, Problem
    from tacit.reconstruction.solve import Result
    from tacit.robots.registry import Robot

# how the rows are laid out: "active" only at the knots a solve without them would exceed
# (then solved again), "all" at every knot, "none" never
EFFORT_MODES = ("active", "all", "none")
EFFORT_ROUNDS = 3  # [1] at most this many re-solves adding effort rows
EFFORT_SPREAD = 2  # [knots] rows also this many knots either side of an excess


def knot_states(qd: ca.MX, qdd: ca.MX, h: np.ndarray, ctx: KnotContext) -> tuple[ca.MX, ca.MX]:
    """Velocities and accelerations (nq, K) at the knots from the interval velocities ``qd``
    (nq, K-1) and the interior second differences ``qdd`` (nq, K-2) (see the module docs)."""
    nq = qd.shape[0]
    w_before = ctx.global_param("effort_weight_before", h[1:] / (h[:-1] + h[1:]))
    w_after = ctx.global_param("effort_weight_after", h[:-1] / (h[:-1] + h[1:]))
    inner = qd[:, :-1] * ca.repmat(w_before.T, nq, 1) + qd[:, 1:] * ca.repmat(w_after.T, nq, 1)
    v = ca.horzcat(qd[:, 0], inner, qd[:, -1])
    a = ca.horzcat(ca.MX.zeros(nq, 1), qdd, ca.MX.zeros(nq, 1))
    return v, a


def knot_efforts_numeric(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same velocities and accelerations (K, nq) as :func:`knot_states`, in NumPy, for a
    solution ``q`` (K, nq) at knots ``t`` (the benchmark's and the tests' view of the rows)."""
    h = np.diff(t)
    qd = np.diff(q, axis=0) / h[:, None]
    qdd = 2 * np.diff(qd, axis=0) / (h[1:] + h[:-1])[:, None]
    inner = (h[1:, None] * qd[:-1] + h[:-1, None] * qd[1:]) / (h[:-1] + h[1:])[:, None]
    v = np.vstack([qd[:1], inner, qd[-1:]])
    a = np.vstack([np.zeros((1, q.shape[1])), qdd, np.zeros((1, q.shape[1]))])
    return v, a


def effort_rows(
    ctx: KnotContext,
    robot: Robot,
    x_q: ca.MX,
    qd: ca.MX,
    qdd: ca.MX,
    h: np.ndarray,
    options: OptimizerOptions,
    knots: np.ndarray | None = None,
    upright: bool = False,
) -> str:
    """Add ``|tau_k| <= effort_share * limit`` for every joint with a limit at the knots
    ``knots`` (indices; None: as ``options.effort_rows`` says, "all" every knot, otherwise
    none); return the key of what the rows put in the graph. ``upright``: the base is chosen by
    the optimiser (upright, gravity along the world's -z in its frame)."""
    share, payload = options.effort_share, options.payload
    if not 0 < share <= 1:
        raise InputError(f"effort_share must be in (0, 1], got {share}", "effort_share")
    if not (np.isfinite(payload) and payload >= 0):
        raise InputError(f"expected a payload of 0 kg or more, got {payload!r}", "--payload")
    if options.effort_rows not in EFFORT_MODES:
        raise InputError(f"effort_rows must be one of {', '.join(EFFORT_MODES)}, got "
                         f"{options.effort_rows!r}", "effort_rows")  # fmt: skip
    if knots is None:
        knots = np.arange(x_q.shape[1]) if options.effort_rows == "all" else np.zeros(0, int)
    knots = np.asarray(knots, int)
    if not len(knots):
        return "effort:none"
    dyn = dynamics_of(robot)
    v, a = knot_states(qd, qdd, h, ctx)
    index = knots.tolist()
    x_q, v, a, k_count = x_q[:, index], v[:, index], a[:, index], len(index)
    _, point = payload_site(robot)
    g = np.asarray(GRAVITY, float) if upright else base_gravity(robot.base)
    tau = dyn.rnea.map(k_count)(
        x_q, v, a,
        ca.repmat(ctx.global_param("gravity", g), 1, k_count),
        ctx.global_param("payload_mass", float(payload)),
        ctx.global_param("payload_point", point),
    )  # fmt: skip
    limited = np.flatnonzero(np.isfinite(dyn.effort_limit))
    if len(limited):
        bound = share * dyn.effort_limit[limited]
        rows = tau[limited.tolist(), :]
        ctx.between(rows, -np.repeat(bound[:, None], k_count, 1),
                    np.repeat(bound[:, None], k_count, 1))  # fmt: skip
    return f"effort:{model_key(robot)}:{tuple(int(j) for j in limited)}:{tuple(index)}"


def knots_over(problem: Problem, x: np.ndarray, robot: Robot) -> np.ndarray:
    """Indices of the knots where the solution ``x`` of ``problem`` asks a joint for more than
    ``effort_share`` of its limit (``pinocchio.rnea`` on the rows' own differences)."""
    from tacit.reconstruction.export import effort_limits, efforts

    options = problem.options
    placed = robot.placed(base=problem.base_pose(x))
    q = problem.joint_positions(x)
    v, a = knot_efforts_numeric(problem.t, q)
    tau = efforts(placed, q, v, a, options.payload)
    bound = options.effort_share * effort_limits(robot) * (1.0 + 1e-6)
    return np.flatnonzero(np.any(np.abs(tau) > bound, axis=1))


def enforce_efforts(
    problem: Problem,
    result: Result,
    robot: Robot,
    build: Callable[[np.ndarray], Problem],
    show_progress: bool = False,
) -> tuple[Problem, Result, int]:
    """``effort_rows="active"``: while the solution asks more than ``effort_share`` of a limit
    at some knots, add the effort rows there (and at :data:`EFFORT_SPREAD` knots either side)
    and solve again from it, at most :data:`EFFORT_ROUNDS` times. The rows cost much to build
    (the inverse dynamics' exact Hessian at every knot): most replays never need one. Returns
    the last problem, its result and the number of knots with effort rows."""
    from dataclasses import replace

    from tacit.reconstruction.solve import solve

    if problem.options.effort_rows != "active":
        return problem, result, problem.knots if problem.options.effort_rows == "all" else 0
    active = np.zeros(0, int)
    for _ in range(EFFORT_ROUNDS):
        over = knots_over(problem, result.x, robot)
        if not len(over) or not result.success:
            break
        spread = (over[:, None] + np.arange(-EFFORT_SPREAD, EFFORT_SPREAD + 1)).ravel()
        spread = spread[(spread >= 0) & (spread < problem.knots)]
        active = np.union1d(active, spread)
        previous = result
        problem = build(active)
        result = solve(problem, problem.joint_positions(result.x), show_progress=show_progress)
        result = replace(
            result,
            solve_time=previous.solve_time + result.solve_time,
            iterations=previous.iterations + result.iterations,
            phases=previous.phases + result.phases,
        )
    return problem, result, len(active)
