"""Joint-effort rows of the reconstruction NLP: the arm's inverse dynamics at every knot.

At every knot ``k`` the joint efforts ``tau_k = RNEA(q_k, v_k, a_k)`` (``robots.dynamics``, the
CasADi recursive Newton-Euler algorithm from the same Pinocchio model as the kinematics, with
the payload's point mass at the object frame) stay within ``effort_share`` of the URDF's effort
limits. The velocities and accelerations are the NLP's own finite differences (the central
difference of the interval velocities, the second difference of its acceleration rows), each
plus a fixed offset: the one interpolation through the knots
(``reconstruction.interpolation.KnotSpline``, what ``tacit export`` sends and the judge
measures) minus those differences, at the solution the rows were added on. The differences keep
each row local (three knots: a sparse, cheap Hessian; the spline's own derivatives at a knot
depend on every knot); the offsets make the rows constrain the efforts the controller will be
given, which a fast motion's differences underestimate (a shake's above all).
Joints without a limit in the URDF get no row. Gravity is the world's turned into the base
frame (a chosen base is upright).

The payload's mass, its position and gravity are parameters; the inertias are in the graph, so
:func:`effort_rows` returns a key for the solver cache.

Where the rows go (``OptimizerOptions.effort_rows``): the exact Hessian of the inverse dynamics
at every knot makes the NLP much costlier to build, and a replay within its velocity
and acceleration limits rarely comes near an effort limit, so by default ("active") the first
solve has none; the solution's efforts along the spline are then computed (``pinocchio.rnea``
at the knots and at :data:`DENSE_RATE`) and, where one exceeds ``effort_share`` of its limit,
rows are added at the nearest knots and their neighbours, with the offsets of that solution,
and the problem solved again from it
(:func:`enforce_efforts`). "all" puts rows at every knot from the start.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from tacit.core.errors import InputError
from tacit.reconstruction.derivatives import MappedRows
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
EFFORT_ROUNDS = 5  # [1] at most this many re-solves adding effort rows or updating offsets
# [1] of a limit: rows whose offsets (from the previous solution) put their efforts further than
# this from the spline's at the new one are solved again with fresh offsets (same knots: the
# compiled solver is reused)
EFFORT_GAP = 0.005
# [1] an update moves the offsets of the knots that already had rows this share of the way to
# the new solution's: taken whole, the offsets and the solution chase each other (each solve
# answers the last offsets by moving the spline against them) and the gap grows again after a
# few rounds; half way, it shrinks every round
EFFORT_RELAXATION = 0.5
EFFORT_SPREAD = 2  # [knots] rows also this many knots either side of an excess
DENSE_RATE = 100.0  # [Hz] the spline is checked at this rate too (between the knots)


@dataclass(frozen=True, eq=False)
class EffortRows:
    """Where the effort rows go and what they add to the NLP's differences: ``knots`` (M,)
    indices, ``velocity`` and ``acceleration`` offsets (M, nq) [rad/s, rad/s^2]: the spline's
    derivatives minus the differences at those knots, at the solution the rows were added on."""

    knots: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def towards(self, fresh: EffortRows, share: float) -> EffortRows:
        """``fresh``'s knots and offsets, where this already had a knot moved ``share`` of the
        way from this one's offsets to ``fresh``'s."""
        mine = {int(k): i for i, k in enumerate(self.knots)}
        v, a = fresh.velocity.copy(), fresh.acceleration.copy()
        for i, k in enumerate(fresh.knots):
            j = mine.get(int(k))
            if j is not None:
                v[i] = share * v[i] + (1 - share) * self.velocity[j]
                a[i] = share * a[i] + (1 - share) * self.acceleration[j]
        return EffortRows(fresh.knots, v, a)


def knot_states(qd: ca.MX, qdd: ca.MX, h: np.ndarray, ctx: KnotContext) -> tuple[ca.MX, ca.MX]:
    """Velocities and accelerations (nq, K) at the knots from the interval velocities ``qd``
    (nq, K-1) and the interior second differences ``qdd`` (nq, K-2): the central difference
    ``(h_k qd_{k-1} + h_{k-1} qd_k) / (h_{k-1} + h_k)``, and at the ends the interval's
    velocity and no acceleration."""
    nq = qd.shape[0]
    w_before = ctx.global_param("effort_weight_before", h[1:] / (h[:-1] + h[1:]))
    w_after = ctx.global_param("effort_weight_after", h[:-1] / (h[:-1] + h[1:]))
    inner = qd[:, :-1] * ca.repmat(w_before.T, nq, 1) + qd[:, 1:] * ca.repmat(w_after.T, nq, 1)
    v = ca.horzcat(qd[:, 0], inner, qd[:, -1])
    a = ca.horzcat(ca.MX.zeros(nq, 1), qdd, ca.MX.zeros(nq, 1))
    return v, a


def knot_differences(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`knot_states` in NumPy: (K, nq) velocities and accelerations of knots ``q``."""
    h = np.diff(t)
    qd = np.diff(q, axis=0) / h[:, None]
    qdd = 2 * np.diff(qd, axis=0) / (h[1:] + h[:-1])[:, None]
    inner = (h[1:, None] * qd[:-1] + h[:-1, None] * qd[1:]) / (h[:-1] + h[1:])[:, None]
    zero = np.zeros((1, q.shape[1]))
    return np.vstack([qd[:1], inner, qd[-1:]]), np.vstack([zero, qdd, zero])


def spline_offsets(t: np.ndarray, q: np.ndarray, knots: np.ndarray) -> EffortRows:
    """Rows at ``knots`` whose states are the spline's at the solution ``q`` (K, nq)."""
    from tacit.reconstruction.interpolation import KnotSpline

    knots = np.asarray(knots, int)
    exact = KnotSpline.through(t, q).at(t[knots])
    v, a = knot_differences(t, q)
    return EffortRows(knots, exact.qd - v[knots], exact.qdd - a[knots])


def effort_rows(
    ctx: KnotContext,
    robot: Robot,
    x_q: ca.MX,
    qd: ca.MX,
    qdd: ca.MX,
    h: np.ndarray,
    options: OptimizerOptions,
    effort: EffortRows | None = None,
    upright: bool = False,
    mapped: list[MappedRows] | None = None,
) -> str:
    """Add ``|tau_k| <= effort_share * limit`` for every joint with a limit at the knots of
    ``effort`` (None: as ``options.effort_rows`` says, "all" every knot with no offsets,
    otherwise none); return the key of what the rows put in the graph. ``upright``: the base
    is chosen by the optimiser (upright, gravity along the world's -z in its frame).
    ``mapped``: gets the rows as :class:`reconstruction.derivatives.MappedRows` (one knot's
    inverse dynamics of its joints, velocities and accelerations), whose derivatives are then
    built on one knot."""
    share, payload = options.effort_share, options.payload
    if not 0 < share <= 1:
        raise InputError(f"effort_share must be in (0, 1], got {share}", "effort_share")
    if not (np.isfinite(payload) and payload >= 0):
        raise InputError(f"expected a payload of 0 kg or more, got {payload!r}", "--payload")
    if options.effort_rows not in EFFORT_MODES:
        raise InputError(f"effort_rows must be one of {', '.join(EFFORT_MODES)}, got "
                         f"{options.effort_rows!r}", "effort_rows")  # fmt: skip
    nq, k_all = x_q.shape
    if effort is None:
        knots = np.arange(k_all) if options.effort_rows == "all" else np.zeros(0, int)
        effort = EffortRows(knots, np.zeros((len(knots), nq)), np.zeros((len(knots), nq)))
    if not len(effort.knots):
        return "effort:none"
    dyn = dynamics_of(robot)
    index = [int(k) for k in effort.knots]
    k_count = len(index)
    v, a = knot_states(qd, qdd, h, ctx)
    v = v[:, index] + ctx.global_param("effort_velocity_offset", effort.velocity.T)
    a = a[:, index] + ctx.global_param("effort_acceleration_offset", effort.acceleration.T)
    x_q = x_q[:, index]
    _, point = payload_site(robot)
    g = np.asarray(GRAVITY, float) if upright else base_gravity(robot.base)
    parameters = ca.vertcat(
        ctx.global_param("gravity", g),
        ctx.global_param("payload_mass", float(payload)),
        ctx.global_param("payload_point", point),
    )
    limited = np.flatnonzero(np.isfinite(dyn.effort_limit))
    if len(limited):
        bound = share * dyn.effort_limit[limited]
        efforts = limited_efforts(dyn.rnea, robot.nq, [int(j) for j in limited])
        arguments = ca.vertcat(x_q, v, a)
        if mapped is not None:
            mapped.append(MappedRows(ctx.row_count, efforts, arguments, parameters))
        rows = efforts.map(k_count)(arguments, parameters)
        ctx.between(rows, -np.repeat(bound[:, None], k_count, 1),
                    np.repeat(bound[:, None], k_count, 1))  # fmt: skip
    return f"effort:{model_key(robot)}:{tuple(int(j) for j in limited)}:{tuple(index)}"


def limited_efforts(rnea: ca.Function, nq: int, limited: list[int]) -> ca.Function:
    """``(w = (q, v, a) (3 nq,), (g (3,), m, c (3,))) -> tau[limited]``: one knot's efforts of
    the joints with a limit, from its state and the payload."""
    w, par = ca.SX.sym("w", 3 * nq), ca.SX.sym("payload", 7)
    tau = rnea(w[:nq], w[nq : 2 * nq], w[2 * nq :], par[:3], par[3], par[4:7])
    return ca.Function("limited_efforts", [w, par], [tau[limited]])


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
    build: Callable[[EffortRows], Problem],
    solve: Callable[[Problem, np.ndarray], Result],
) -> tuple[Problem, Result, dict]:
    """``effort_rows="active"``: while the solution asks more than ``effort_share`` of a limit
    at some knots, add the effort rows there (and at :data:`EFFORT_SPREAD` knots either side)
    and solve again from it; while the rows' offsets are stale by more than :data:`EFFORT_GAP`,
    solve again with fresh ones; at most :data:`EFFORT_ROUNDS` times. ``build`` makes the
    problem with those rows, ``solve(problem, q_start)`` solves it. The rows cost much to build
    (the inverse dynamics' exact Hessian at every knot): most replays never need one. Returns
    the last problem, its result and ``{"effort_knots": the number of knots with rows,
    "effort_rows_gap": the largest difference, over those knots and the joints, between the
    rows' efforts and the spline's at the solution, as a share of the limit (None: no rows)}``."""
    from dataclasses import replace

    if problem.options.effort_rows != "active":
        count = problem.knots if problem.options.effort_rows == "all" else 0
        return problem, result, {"effort_knots": count, "effort_rows_gap": None}
    active = np.zeros(0, int)
    rows = None
    for _ in range(EFFORT_ROUNDS):
        if not result.success:
            break
        over = knots_over(problem, result.x, robot)
        stale = rows is not None and rows_gap(problem, result.x, robot, rows) > EFFORT_GAP
        if not len(over) and not stale:
            break
        spread = (over[:, None] + np.arange(-EFFORT_SPREAD, EFFORT_SPREAD + 1)).ravel()
        spread = spread[(spread >= 0) & (spread < problem.knots)]
        active = np.union1d(active, spread)
        previous = result
        fresh = spline_offsets(problem.t, problem.joint_positions(result.x), active)
        rows = fresh if rows is None else rows.towards(fresh, EFFORT_RELAXATION)
        problem = build(rows)
        result = solve(problem, problem.joint_positions(result.x))
        result = replace(
            result,
            solve_time=previous.solve_time + result.solve_time,
            iterations=previous.iterations + result.iterations,
            phases=previous.phases + result.phases,
        )
    gap = None if rows is None else rows_gap(problem, result.x, robot, rows)
    return problem, result, {"effort_knots": len(active), "effort_rows_gap": gap}


def rows_gap(problem: Problem, x: np.ndarray, robot: Robot, rows: EffortRows) -> float:
    """Largest |rows' efforts - spline's efforts| / limit at the solution ``x`` over the rows'
    knots and the joints with a limit, both by the NLP's CasADi RNEA."""
    from tacit.reconstruction.export import effort_limits

    placed = robot.placed(base=problem.base_pose(x))
    q = problem.joint_positions(x)
    v, a = knot_differences(problem.t, q)
    exact = spline_offsets(problem.t, q, rows.knots)
    k = rows.knots
    dyn, (_, point) = dynamics_of(placed), payload_site(placed)
    g, m = base_gravity(placed.base), problem.options.payload
    of_rows = dyn.evaluate(q[k], v[k] + rows.velocity, a[k] + rows.acceleration, g, m, point)
    of_spline = dyn.evaluate(q[k], v[k] + exact.velocity, a[k] + exact.acceleration, g, m, point)
    return float(np.max(np.abs(of_rows - of_spline) / effort_limits(robot)))
