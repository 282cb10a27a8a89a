"""Joint-effort rows of the reconstruction NLP: the arm's inverse dynamics at every knot.

At every knot ``k`` the joint efforts ``tau_k = RNEA(q_k, v_k, a_k)`` (``robots.dynamics``, the
CasADi recursive Newton-Euler algorithm from the same Pinocchio model as the kinematics, with
the payload's point mass at the object frame) stay within ``effort_share`` of the URDF's effort
limits. The velocities and accelerations are those of the one interpolation through the knots
(``reconstruction.interpolation.KnotSpline``, what ``tacit export`` sends and the judge
measures), so the NLP constrains the efforts the controller will be given: the spline is
linear in the knots, its derivatives at knot ``k`` are fixed weights (parameters, from the knot
spacing) of the knots around it, cut to :data:`SPLINE_BAND` either side. Joints without a
limit in the URDF get no row. Gravity is the world's turned into the base frame (a chosen base
is upright).

The payload's mass, its position and gravity are parameters; the inertias are in the graph, so
:func:`effort_rows` returns a key for the solver cache.

Where the rows go (``OptimizerOptions.effort_rows``): the exact Hessian of the inverse dynamics
at every knot makes the NLP several times slower to build, and a replay within its velocity
and acceleration limits rarely comes near an effort limit, so by default ("active") the first
solve has none; the solution's efforts along the spline are then computed (``pinocchio.rnea``
at the knots and at :data:`DENSE_RATE`) and, where one exceeds ``effort_share`` of its limit,
rows are added at the nearest knots and their neighbours and the problem solved again from that
solution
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
# [knots] a knot's spline velocity and acceleration are taken from this many knots either side
# (the quintic's influence halves about every knot: 16 knots leave about 1e-5 of it)
SPLINE_BAND = 16
DENSE_RATE = 100.0  # [Hz] the spline is checked at this rate too (between the knots)


def spline_operators(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D1, D2)`` (K, K): the spline's velocities and accelerations at the knots are
    ``D1 @ q`` and ``D2 @ q`` for knot positions ``q`` (K, nq) (the interpolation is linear in
    the knots: the spline through the identity's columns)."""
    from tacit.reconstruction.interpolation import KnotSpline

    k_count = len(t)
    at = KnotSpline.through(t, np.eye(k_count)).at(t)
    return np.asarray(at.qd), np.asarray(at.qdd)


def banded(operator: np.ndarray, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows ``knots`` of ``operator`` cut to :data:`SPLINE_BAND` knots either side, each
    summing to zero: ``(weights (len(knots), 2 B + 1), first column of each band)``."""
    k_count = operator.shape[1]
    width = min(2 * SPLINE_BAND + 1, k_count)
    first = np.clip(knots - SPLINE_BAND, 0, k_count - width)
    columns = first[:, None] + np.arange(width)
    weights = np.take_along_axis(operator[knots], columns, axis=1)
    # the full rows sum to zero (a constant has no derivative): so do the cut ones, the cut
    # mass taken off the knot itself, so the error scales with how far the far knots move
    weights[np.arange(len(knots)), knots - first] -= weights.sum(axis=1)
    return weights, first


def knot_states_numeric(t: np.ndarray, q: np.ndarray, knots: np.ndarray | None = None):
    """The velocities and accelerations (len(knots), nq) the rows use at ``knots`` (default
    all) for knot positions ``q`` (K, nq): the spline's, through the banded operators."""
    knots = np.arange(len(t)) if knots is None else np.asarray(knots, int)
    out = []
    for operator in spline_operators(t):
        weights, first = banded(operator, knots)
        columns = first[:, None] + np.arange(weights.shape[1])
        out.append(np.einsum("kb,kbj->kj", weights, q[columns]))
    return out[0], out[1]


def effort_rows(
    ctx: KnotContext,
    robot: Robot,
    x_q: ca.MX,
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
    index = knots.tolist()
    k_count = len(index)
    t = np.r_[0.0, np.cumsum(h)]
    states = []
    for name, operator in zip(("velocity", "acceleration"), spline_operators(t), strict=True):
        weights, first = banded(operator, knots)
        w = ctx.global_param(f"effort_{name}_weights", weights)  # (k_count, width)
        states.append(ca.horzcat(*[
            ca.mtimes(x_q[:, int(f) : int(f) + weights.shape[1]], w[i, :].T)
            for i, f in enumerate(first)
        ]))  # fmt: skip
    v, a = states
    x_q = x_q[:, index]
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
    ``effort_share`` of its limit, or whose spline exceeds it between the knots
    (``pinocchio.rnea`` along the spline at the knots and at :data:`DENSE_RATE`)."""
    from tacit.reconstruction.export import effort_limits, efforts

    options = problem.options
    from tacit.reconstruction.interpolation import KnotSpline

    placed = robot.placed(base=problem.base_pose(x))
    q = problem.joint_positions(x)
    spline = KnotSpline.through(problem.t, q)
    s = spline.at(np.union1d(problem.t, spline.times(DENSE_RATE)))
    tau = efforts(placed, s.q, s.qd, s.qdd, options.payload)
    bound = options.effort_share * effort_limits(robot) * (1.0 + 1e-6)
    over = s.t[np.any(np.abs(tau) > bound, axis=1)]
    nearest = np.abs(problem.t[None, :] - over[:, None]).argmin(axis=1) if len(over) else over
    return np.unique(np.asarray(nearest, int))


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
