"""The reconstruction problem: direct transcription of a task spec over joint-position knots.

``build_problem(spec, robot, options, reference, cache)`` is a pure function of its inputs (the
cache only saves compiling): it lays the spec out on knots ``t`` (K,) over ``[0, duration]``
and returns a :class:`Problem` holding an IPOPT ``nlpsol`` and the numbers to call it with;
``reconstruction.solve`` solves it and judges the result.

Formulation
-----------
Decision variables: the joint positions ``q_k`` (nq) at every knot, one slack ``s_c >= 0`` per
constraint (in that constraint's unit) and the extra variables a kind asks for (a shake's centre
and phase). The object pose at every knot is the robot's CasADi forward kinematics
(``robots.kinematics``), mapped over the knots, with the base placement (base2world) a
*parameter* (decision variables when the optimiser places the base:
``reconstruction.placement``); the grasp (object2ee) is part of the graph's structure (numeric:
its zeros make the Hessian cheaper).

The loop is short: the start and goal anchors (``features.constraints.anchor``), then every
constraint of the spec writes its own rows (``Constraint.rows``, one module per kind in
``features.constraints``) against a :class:`features.constraints.knots.KnotContext`: the object's
symbolic motion at the knots, the judge's own finite differences, a parameter factory and the
constraint's slack. Every row is ``g(q) <= aim * tolerance + s_c``, the tolerance being the one
the independent judge applies and ``aim`` (``margin`` = 0.7 of it, 90 % of a speed limit, ...)
a parameter too. What the rows constrain is what the judge measures: the same knots, the same
differences, the margin applied to the judge's own quantity.

Always hard (no slack): joint efforts within ``effort_share`` of the URDF's limits at every knot
(``reconstruction.effort``: the CasADi RNEA with the payload), joint position limits (bounds),
joint velocity limits (URDF) and
acceleration limits (the robot's, e.g. the Panda datasheet's, else ``acceleration_limit``) as
linear rows on the finite differences ``(q_{k+1} - q_k) / h_k`` and ``2 ((q_{k+1} - q_k) / h_k -
(q_k - q_{k-1}) / h_{k-1}) / (h_k + h_{k-1})`` (the knot spacings ``h`` are parameters, so
non-uniform knots need nothing else), rest at both ends.

Objective (means over time and joints): ``smoothness_weight * mean |qdd|^2 + velocity_weight *
mean |qd|^2 + pull at free knots + slack_weight * sum s_c``. The pull is a weak attraction to the
smoothed demonstration (position and orientation of the object) only at the knots that no
constraint covers, so where nothing was approved the arm is free (the paper's point).

While solving, every slack is fixed at zero (``Problem.x_ub``; IPOPT drops fixed variables): the
answer holds every constraint at its aim. Only to diagnose a spec that cannot be held are the
slacks freed (``relaxed_bounds``); those that stay positive name the culprits.

Why ``nlpsol`` rather than ``Opti``: the FK is one SX ``Function`` mapped over the knots and the
whole NLP is expanded to SX (``expand=True``), so IPOPT's exact sparse Jacobians and Hessians are
flat SX code, CasADi's fastest evaluation path. Every number (spec values, tolerances, aims,
weights, knot spacings, the reference, the base placement) is an NLP *parameter*, so one
compiled solver is right for every spec of the same layout: pass a :class:`SolverCache` to reuse
it (batch work, interactive edits); the cache is keyed on what fixes the graph's structure only.
"""

from __future__ import annotations

import hashlib
import math
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from tacit.core import defaults
from tacit.core.errors import InputError
from tacit.features.constraints.base import (
    JudgeConfig,
    ObjectMotion,
    Verdict,
    check_interval,
    inside,
)
from tacit.features.constraints.knots import Extra, KnotContext
from tacit.features.spec import TaskSpec
from tacit.reconstruction.anchors import anchors_of
from tacit.reconstruction.derivatives import LiftedRows, MappedRows, derivative_functions
from tacit.reconstruction.effort import EffortRows, effort_rows
from tacit.reconstruction.ipopt import IterationCallback, ipopt_options
from tacit.reconstruction.layout import knot_times
from tacit.reconstruction.objective import Knots, objective
from tacit.reconstruction.placement import BaseVariables

if TYPE_CHECKING:
    import pinocchio as pin

    from tacit.core.trajectory import Trajectory
    from tacit.reconstruction.collision.rows import CollisionRows
    from tacit.reconstruction.placement import BasePlan
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class OptimizerOptions:
    """Settings of the trajectory optimiser (units in the comments).

    The tolerances that decide whether a constraint is held are the judge's
    (:class:`features.constraints.JudgeConfig`); these are the optimiser's own aims inside them,
    its weights and its solver settings."""

    # The knot layout (``reconstruction.layout``): ``rate`` everywhere, finer only over the
    # interval of a constraint that needs more (``Constraint.min_knot_rate``: a shake's
    # ``knots_per_shake`` per period), the spacing growing by at most ``knot_growth`` per knot
    # from there to the base spacing; every spacing at most ``1 / rate``.
    rate: float = defaults.KNOT_RATE  # [Hz] knot rate when ``knots`` is not given
    knots: int | None = None  # number of uniform knots K; overrides ``rate`` and refinement
    knots_per_shake: float = 10.0  # [knots / period] sampling over a shaking constraint
    knot_growth: float = 1.25  # [1] largest ratio of neighbouring knot spacings in a blend
    refine_knots: bool = True  # False: uniform at the highest rate any constraint needs
    # The objective is O(1) for a typical replay (0.1 rad/s^2 RMS acceleration costs 1, so does
    # a 1 cm mean deviation from the demonstration at the free knots): IPOPT's gradient scaling
    # then keeps the smoothness term well above its tolerance next to the slack penalty.
    smoothness_weight: float = 100.0  # [cost] / [(rad/s^2)^2], mean over time and joints
    velocity_weight: float = 0.1  # [cost] / [(rad/s)^2]: damps drift in the null space
    pull_position_weight: float = 1e4  # [cost] / [m^2], mean over the free knots
    pull_orientation_weight: float = 100.0  # [cost] / [1 - cos(angle)] at free knots
    slack_weight: float = 1e4  # [cost] / [constraint unit] (L1, exact penalty)
    margin: float = 0.7  # [1] fraction of each tolerance the optimiser aims for
    speed_margin: float = 0.9  # [1] fraction of a speed limit the optimiser aims for
    start_tolerance: float = 0.01  # [m] start and goal position
    start_orientation_tolerance: float = math.radians(5.0)  # [rad] start and goal orientation
    ends: str = "full"  # the start and goal demand the full pose, or "position" (--ends)
    # a refusal of the full pose at the ends is followed by a solve with their position only
    # (--ends auto): a relaxed solution that misses only the ends is not solved hard again
    ends_fallback: bool = False
    constant_speed_tolerance: float = 0.05  # [1] relative band aimed at (tighter spec bands win)
    shaking_tolerance: float = 0.1  # [1] path error about the sinusoid, fraction of amplitude
    joint_margin: float = 1e-3  # [rad | m] kept from the joint position limits
    velocity_margin: float = 0.95  # [1] fraction of the joint velocity limits used
    acceleration_limit: float = 10.0  # [rad/s^2] when the robot gives none (Robot's)
    effort_share: float = 0.9  # [1] of the URDF's effort limits the joint efforts may use
    payload: float = 0.0  # [kg] the carried object, a point mass at the object frame
    effort_rows: str = "active"  # where the effort rows go (reconstruction.effort): active|all|none
    rest_at_ends: bool = True  # zero joint velocity over the first and last knot interval
    max_iter: int = 1000  # IPOPT iterations
    tol: float = 1e-6  # IPOPT tolerance
    verbose: bool = False  # IPOPT's own output
    # IPOPT started from a previous solution and its multipliers (``--warm-start``; the
    # solver then takes them as given, ``warm_start_init_point``): a solver of its own
    warm_start: bool = False
    # the object's poses at the knots as decision variables of their own, equal to the
    # kinematics by hard rows (``lifted``): the task's rows are then functions of the poses,
    # and the Hessian IPOPT asks for is far cheaper to build; "none": the rows on the kinematics
    poses: str = "lifted"

    def __post_init__(self) -> None:
        if self.knots is not None and self.knots < 3:
            raise InputError(f"knots must be at least 3, got {self.knots}", "--knots")
        if not self.rate > 0:
            raise InputError(f"rate must be positive [Hz], got {self.rate}", "--rate")
        if not self.knot_growth > 1:
            raise InputError(f"knot_growth must be above 1, got {self.knot_growth}", "knot_growth")
        if not 0 < self.margin <= 1:
            raise InputError(f"margin must be in (0, 1], got {self.margin}", "margin")
        if self.poses not in ("lifted", "none"):
            raise InputError(f"poses must be lifted or none, got {self.poses!r}", "poses")


@dataclass(frozen=True)
class Owner:
    """One constraint (or anchor) of a built problem: its id, kind, slack index and rows."""

    id: str
    kind: str
    slack: int  # index among the slacks
    rows: tuple[int, ...]  # indices into the row vector g


@dataclass(frozen=True)
class ConstraintVerdict:
    """The judge's verdict on one constraint (or anchor) of a solution, with its slack."""

    id: str
    kind: str
    verdict: Verdict
    slack: float  # [constraint unit]


class SolverCache:
    """Compiled IPOPT solvers keyed by what fixes an NLP's structure (the kinematic tree and ee
    frame, the knot count, each constraint's layout, IPOPT's settings): since every number is a
    parameter, a cached solver is right for any spec of that structure.

    Pass one cache to every ``build_problem`` that may share solvers (a batch over demos, an
    interactive edit loop); it keeps the ``size`` most recently used. ``hits`` and ``misses``
    count lookups."""

    def __init__(self, size: int = 4):
        self.size = int(size)
        self._entries: OrderedDict[tuple, tuple[ca.Function, IterationCallback]] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def clear(self) -> None:
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)

    def get(
        self, key: tuple, build: Callable[[], tuple[ca.Function, IterationCallback]]
    ) -> tuple[ca.Function, IterationCallback]:
        if key in self._entries:
            self.hits += 1
            self._entries.move_to_end(key)
            return self._entries[key]
        self.misses += 1
        entry = self._entries[key] = build()
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return entry


# [1] solvers this thread keeps for callers that pass no cache (TACIT_SOLVER_CACHE; 0: none)
SHARED_CACHE_SIZE = 2
_THREAD = threading.local()


def shared_cache() -> SolverCache:
    """This thread's solver cache, used when a caller passes none: a later problem of the same
    structure in this process (the next reconstruction in a notebook or a test run, a batch's
    next demo in one worker) takes the compiled solver instead of building it again. It keeps
    ``TACIT_SOLVER_CACHE`` solvers (default :data:`SHARED_CACHE_SIZE`; each holds the compiled
    derivatives, a few hundred MB for a long task); one per thread, since a solver's progress
    hook is not shared safely. With ``0``, a fresh cache each call (one optimisation's rounds
    still share theirs)."""
    size = int(os.environ.get("TACIT_SOLVER_CACHE", SHARED_CACHE_SIZE))
    if size <= 0:
        return SolverCache(size=2)
    cache = getattr(_THREAD, "cache", None)
    if cache is None or cache.size != size:
        cache = _THREAD.cache = SolverCache(size=size)
    return cache


@dataclass(frozen=True, eq=False)
class Problem:
    """A built transcription, ready to solve: everything ``solve`` needs, nothing solved yet.

    t: (K,) [s] knot times from 0 to the spec's duration. ``x_lb``/``x_ub`` bound the decision
    vector ``[vec(q) (nq K, knot-major), slacks (one per owner), extras, poses, base]`` (the
    poses: the object's positions (3, K) and rotations (9, K), column-major, when
    ``OptimizerOptions.poses`` lifts them; the base when it is chosen); ``g_lb``/``g_ub`` the
    rows; ``p`` the parameter values (``p_at_tolerance``: every aim at 1, the rows then being the
    judge's tolerances). ``owners`` lists the anchors and constraints in slack order.
    """

    spec: TaskSpec
    solver: ca.Function
    callback: Any  # IterationCallback: advances a progress bar per IPOPT iteration
    pose_function: ca.Function  # (x, p) -> (positions (3, K), rotations (9, K)) object2world
    rows_function: ca.Function  # (x, p) -> g (the rows, for tests and diagnosis)
    t: np.ndarray
    nq: int
    joint_names: tuple[str, ...]
    x_lb: np.ndarray
    x_ub: np.ndarray
    g_lb: np.ndarray
    g_ub: np.ndarray
    p: np.ndarray
    p_at_tolerance: np.ndarray
    owners: tuple[Owner, ...]
    slack_max: np.ndarray  # (n_slack,) slack bounds while diagnosing (x_ub fixes them at 0)
    extras: tuple[tuple[Extra, int], ...]  # each constraint's extra variables and their offset
    n_extra: int
    options: OptimizerOptions
    judge: JudgeConfig
    free_knots: np.ndarray  # (K,) bool: knots no constraint covers (pulled to the reference)
    slack_scale: np.ndarray  # (n_slack,) one tolerance of each owner in its slack's unit
    placement: BaseVariables  # the base: fixed (parameters) or chosen (decision variables)
    source: str = "<spec>"
    objective_function: ca.Function | None = None  # (x, p) -> the objective (tests, diagnosis)
    # a digest of what fixes the NLP's structure (the solver cache's key): a previous
    # solution warm-starts this problem only if it was solved with the same
    structure: str = ""
    cached: bool = False  # the solver came from the cache (else it was built for this problem)
    n_lifted: int = 0  # the lifted poses' entries in the decision vector (12 K, or 0)

    @property
    def knots(self) -> int:
        return len(self.t)

    @property
    def dt(self) -> float:
        """The median knot spacing [s] (the knots may be non-uniform)."""
        return float(np.median(np.diff(self.t)))

    @property
    def slack_ids(self) -> tuple[tuple[str, str], ...]:
        return tuple((o.id, o.kind) for o in self.owners)

    def initial_guess(self, q_init: np.ndarray) -> np.ndarray:
        """Decision vector from joint positions ``q_init`` (K, nq), clipped into the bounds; the
        extra variables started by their constraint's guess from the resulting object path."""
        q_init = np.asarray(q_init, dtype=float)
        if q_init.shape != (self.knots, self.nq):
            raise ValueError(f"q_init has shape {q_init.shape}, expected {(self.knots, self.nq)}")
        n_slack = len(self.owners)
        x0 = np.concatenate(
            [q_init.reshape(-1), np.zeros(n_slack), np.zeros(self.n_extra),
             np.zeros(self.n_lifted), self.placement.guess]
        )  # fmt: skip
        x0 = np.clip(x0, self.x_lb, self.x_ub)
        return self._dependent(x0, None)

    def _dependent(self, x: np.ndarray, extra: np.ndarray | None) -> np.ndarray:
        """``x`` with its extras (``extra``, else their constraints' guesses) and its lifted
        poses (the kinematics') set from its joint positions and base."""
        start = self.knots * self.nq + len(self.owners)
        if extra is not None:
            x[start : start + self.n_extra] = np.asarray(extra, float)
        if self.n_lifted or (self.extras and extra is None):
            p, rv = (np.asarray(v, float) for v in self.pose_function(x, self.p))
            if extra is None:
                for e, offset in self.extras:
                    x[start + offset : start + offset + e.symbol.numel()] = e.guess(p.T)
            if self.n_lifted:
                lifted = start + self.n_extra
                x[lifted : lifted + self.n_lifted] = np.r_[p.ravel("F"), rv.ravel("F")]
        return x

    def joint_positions(self, x: np.ndarray) -> np.ndarray:
        """Joint positions (K, nq) from a decision vector."""
        flat = np.asarray(x, dtype=float).reshape(-1)
        return flat[: self.knots * self.nq].reshape(self.knots, self.nq)

    def decision_vector(self, q: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
        """The decision vector of joint positions ``q`` (K, nq) as they are (not clipped), zero
        slacks and the extra variables ``extra`` (default: the constraints' guesses)."""
        q = np.asarray(q, dtype=float)
        x = np.concatenate(
            [q.reshape(-1), np.zeros(len(self.owners)), np.zeros(self.n_extra),
             np.zeros(self.n_lifted), self.placement.guess]
        )  # fmt: skip
        return self._dependent(x, extra)

    def base_pose(self, x: np.ndarray) -> pin.SE3:
        """base2world of a solution: the robot's own, or the one the optimiser chose."""
        return self.placement.pose(x)

    def relaxed_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x_lb, x_ub)`` with the slacks free up to ``slack_max``: for the diagnosis."""
        start = self.knots * self.nq
        x_ub = self.x_ub.copy()
        x_ub[start : start + len(self.owners)] = self.slack_max
        return self.x_lb, x_ub

    def slacks(self, x: np.ndarray) -> np.ndarray:
        start = self.knots * self.nq
        return np.asarray(x, dtype=float).reshape(-1)[start : start + len(self.owners)]

    def object_poses(self, x: np.ndarray) -> np.ndarray:
        """object2world (K, 4, 4) at the knots by the optimiser's own kinematics."""
        p, rv = self.pose_function(x, self.p)
        out = np.tile(np.eye(4), (self.knots, 1, 1))
        out[:, :3, 3] = np.asarray(p).T
        out[:, :3, :3] = np.asarray(rv).T.reshape(self.knots, 3, 3).transpose(0, 2, 1)
        return out

    def object_positions(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.pose_function(x, self.p)[0]).T

    def motion(self, x: np.ndarray) -> ObjectMotion:
        """The object's motion at the knots of a decision vector (the optimiser's kinematics)."""
        return ObjectMotion.from_poses(self.t, self.object_poses(x))

    def verdicts(self, x: np.ndarray) -> tuple[ConstraintVerdict, ...]:
        """Every anchor and constraint judged on the solution ``x``: the kinds' own judges (the
        ones the independent checker runs on Pinocchio's kinematics) on the optimiser's motion at
        the knots."""
        motion = self.motion(x)
        slack = self.slacks(x)
        out = []
        anchors = {a.name: a for a in anchors_of(self.spec)}
        constraints = {c.id: c for c in self.spec.constraints}
        for o in self.owners:
            if o.id in anchors and o.kind == o.id:
                verdict = anchors[o.id].judge(motion, self.options)
            else:
                c = constraints[o.id]
                verdict = c.judge(motion, inside(self.t, c.t_start, c.t_end), self.judge)
            out.append(ConstraintVerdict(o.id, o.kind, verdict, float(slack[o.slack])))
        return tuple(out)

    def rows_satisfied(self, x: np.ndarray, at_tolerance: bool = False, slack: float = 0.0):
        """Per owner id: whether all its rows hold on ``x`` (at the aims, or at the judge's
        tolerances with ``at_tolerance``), within ``slack`` in the rows' units."""
        p = self.p_at_tolerance if at_tolerance else self.p
        g = np.asarray(self.rows_function(x, p), float).reshape(-1)
        ok = (g >= self.g_lb - slack) & (g <= self.g_ub + slack)
        return {o.id: bool(ok[list(o.rows)].all()) for o in self.owners}


# ----- building -----------------------------------------------------------------------------
def task_rows(spec: TaskSpec, ctx: KnotContext) -> np.ndarray:
    """The anchors' and every constraint's rows, each kind writing its own; the knots (K,) bool
    that some constraint's interval covers."""
    covered = np.zeros(len(ctx.t), bool)
    for anchor in anchors_of(spec):
        anchor.rows(ctx)
    for i, c in enumerate(spec.constraints):
        where = f"constraints[{i}] ({c.id})"
        check_interval(c, where)
        covered |= inside(ctx.t, c.t_start, c.t_end)
        ctx.begin(c.id, c.kind, where)
        c.rows(ctx)
        ctx.slack()  # every constraint has one, used or not
        ctx.end()
    return covered


def row_owners(ctx: KnotContext, owners: list) -> tuple[dict[str, list[int]], dict[str, int]]:
    """Each owner's rows (indices into the row vector) and its slack's index."""
    starts = np.r_[0, np.cumsum([r.numel() for r in ctx.rows])]
    slack_index = {o.id: i for i, o in enumerate(owners)}
    owner_rows: dict[str, list[int]] = {o.id: [] for o in owners}
    for i, name in enumerate(ctx.row_owner):
        if name:
            owner_rows[name] += list(range(int(starts[i]), int(starts[i + 1])))
    return owner_rows, slack_index


def joint_rows(
    ctx: KnotContext, robot: Robot, x_q: ca.MX, t: np.ndarray, options: OptimizerOptions
) -> tuple[np.ndarray, np.ndarray, ca.MX, ca.MX]:
    """Joint velocity and acceleration rows by finite differences on any knot spacing, and rest
    at both ends; returns the position bounds (nq,) and the velocities (nq, K-1) and
    accelerations (nq, K-2) the effort rows and the objective use."""
    nq, k_count, h = x_q.shape[0], len(t), np.diff(t)
    q_lo, q_hi, v_max, a_max = joint_limits(robot, options)
    inv_h = ctx.global_param("inverse_spacing", 1.0 / h)  # (K-1, 1)
    qd = (x_q[:, 1:] - x_q[:, :-1]) * ca.repmat(inv_h.T, nq, 1)
    ctx.between(qd, np.repeat(-v_max[:, None], k_count - 1, 1),
                np.repeat(v_max[:, None], k_count - 1, 1))  # fmt: skip
    # second differences on any spacing: 2 (qd_k - qd_{k-1}) / (h_k + h_{k-1})
    inv_mid = ctx.global_param("inverse_mid_spacing", 2.0 / (h[1:] + h[:-1]))  # (K-2, 1)
    qdd = (qd[:, 1:] - qd[:, :-1]) * ca.repmat(inv_mid.T, nq, 1)
    ctx.between(qdd, np.repeat(-a_max[:, None], k_count - 2, 1),
                np.repeat(a_max[:, None], k_count - 2, 1))  # fmt: skip
    if options.rest_at_ends:
        ctx.between(ca.vertcat(x_q[:, 1] - x_q[:, 0], x_q[:, -1] - x_q[:, -2]), 0.0, 0.0)
    return q_lo, q_hi, qd, qdd


def structure_of(
    robot: Robot,
    ctx: KnotContext,
    pulled: list[int],
    options: OptimizerOptions,
    placement: BaseVariables,
    collision: CollisionRows | None,
    effort_key: Any,
    warm_structure: str | None,
) -> tuple[tuple, str, OptimizerOptions]:
    """What decides a compiled solver (the in-process cache's key), its 16-character digest
    (``Problem.structure``), and the options with ``warm_start`` set when a previous solution
    of this very structure is to start it."""
    signature = (
        robot.kinematics.structure_key,
        tuple(np.round(robot.grasp.homogeneous, 12).ravel()),
        len(ctx.t),
        ctx.signature(),
        tuple(pulled),
        options.rest_at_ends,
        (options.max_iter, options.tol, options.verbose, options.poses),
        placement.signature(),
        None if collision is None else collision.signature(),
        effort_key,
    )
    structure = hashlib.sha256(repr(signature).encode()).hexdigest()[:16]
    warm = warm_structure is not None and warm_structure == structure
    if warm != options.warm_start:
        options = replace(options, warm_start=warm)
    return (*signature, warm), structure, options


def compile_solver(
    x: ca.MX,
    p: ca.MX,
    f: ca.MX,
    g: ca.MX,
    options: OptimizerOptions,
    pose_rows: LiftedRows | None = None,
    mapped: list[MappedRows] | tuple = (),
) -> tuple[ca.Function, IterationCallback]:
    """IPOPT on the NLP, with the iteration hook that shows progress. With lifted poses
    (``pose_rows``) and rows that repeat at knots (``mapped``: the efforts) their derivatives
    are built on one knot (``reconstruction.derivatives``), the rest by CasADi."""
    callback = IterationCallback(x.numel(), g.numel(), p.numel())
    solver_options = ipopt_options(options)
    solver_options["iteration_callback"] = callback
    nlp = {"x": x, "p": p, "f": f, "g": g}
    if pose_rows is not None or mapped:
        nlp, functions = derivative_functions(x, p, f, g, pose_rows, tuple(mapped))
        solver_options.update(functions, expand=False)
    return ca.nlpsol("reconstruction", "ipopt", nlp, solver_options), callback


def build_problem(
    spec: TaskSpec,
    robot: Robot,
    options: OptimizerOptions | None = None,
    reference: Trajectory | None = None,
    cache: SolverCache | None = None,
    judge: JudgeConfig | None = None,
    base: BasePlan | None = None,
    collision: CollisionRows | None = None,
    warm_structure: str | None = None,
    effort: EffortRows | None = None,
) -> Problem:
    """Lay the spec out over knots and build the NLP; a pure function of its inputs.

    ``robot``: its CasADi kinematics, joint limits, base placement and grasp. ``reference``: the
    smoothed demonstration (object2world, spec time) the free knots are pulled toward; without
    one only smoothness. ``cache``: compiled solvers by structure (None compiles afresh).
    ``judge``: the tolerances that decide held. ``base``: a base the optimiser chooses
    (``--base auto``: x, y, z and yaw become variables, ``placement.BaseVariables``); None: the
    parameter ``robot.base``. ``collision``: hard rows keeping the arm's spheres clear of the
    world and of itself (``collision.rows.CollisionRows``). ``warm_structure``: a previous
    solution's ``Problem.structure``; when equal, the solver takes a starting point with
    multipliers (``reconstruction.resume``). ``effort``: the knots with effort rows and their
    offsets (``reconstruction.effort``); None: as ``options.effort_rows`` says.
    """
    options = options or OptimizerOptions()
    judge = judge or JudgeConfig()
    t = knot_times(spec, options)
    k_count = len(t)
    h = np.diff(t)  # (K-1,) [s] knot spacings

    x_q, placement, ctx, kinematic = knot_poses(robot, base, t, options, judge)
    pos, rv = kinematic  # the kinematics' poses (the context's, unless they are lifted)

    # --- the anchors and the constraints, each writing its own rows ---------------------------
    covered = task_rows(spec, ctx)
    if collision is not None:  # hard rows of their own kind, on the joint knots
        collision.rows(ctx, x_q, placement.position, placement.rotation)

    q_lo, q_hi, qd, qdd = joint_rows(ctx, robot, x_q, t, options)
    # joint efforts within effort_share of the URDF's limits (reconstruction.effort)
    mapped: list[MappedRows] = []  # rows whose derivatives are built on one knot
    effort_key = effort_rows(ctx, robot, x_q, qd, qdd, h, options, effort, base is not None, mapped)

    knots = Knots(t, ctx.position, ctx.rotation, qd, qdd)
    cost = objective(ctx, spec, options, judge, reference, knots, covered)
    owners = cost.owners

    lifted, pose_rows = [], None
    extras = ctx.extras
    n_extra = sum(e.symbol.numel() for e in extras)
    if ctx.position is not pos:  # the lifted poses equal the kinematics', hard
        lifted = [ca.vec(ctx.position), ca.vec(ctx.rotation)]
        first_row = ctx.row_count
        ctx.between(ca.vertcat(lifted[0] - ca.vec(pos), lifted[1] - ca.vec(rv)), 0.0, 0.0)
        first_lifted = int(x_q.numel()) + int(cost.slacks.numel()) + n_extra
        pose_rows = LiftedRows(
            row=first_row,
            lifted=first_lifted,
            base=first_lifted + 12 * k_count,
            nq=int(robot.nq),
            knots=k_count,
            pose=robot.kinematics.object_pose,
            base_symbol=placement.symbol,
            base_position=placement.position,
            base_rotation=placement.rotation,
            grasp=(robot.grasp.translation, robot.grasp.rotation),
        )
    x = ca.vertcat(ca.vec(x_q), cost.slacks, *[e.symbol for e in extras], *lifted, placement.symbol)
    p_all = ctx.parameter_symbol()
    g_all = ca.vertcat(*ctx.rows)
    signature, structure, options = structure_of(
        robot, ctx, cost.pulled, options, placement, collision, effort_key, warm_structure
    )
    cache = cache if cache is not None else shared_cache()
    misses = cache.misses
    solver, callback = cache.get(
        signature, lambda: compile_solver(x, p_all, cost.f, g_all, options, pose_rows, mapped)
    )

    owner_rows, slack_index = row_owners(ctx, owners)
    offsets = np.r_[0, np.cumsum([e.symbol.numel() for e in extras])][:-1]
    n_lifted = sum(v.numel() for v in lifted)
    x_lb, x_ub = decision_bounds(q_lo, q_hi, k_count, len(owners), n_extra + n_lifted, placement)
    return Problem(
        spec=spec,
        solver=solver,
        callback=callback,
        pose_function=ca.Function("poses", [x, p_all], [pos, rv]),
        rows_function=ca.Function("rows", [x, p_all], [g_all]),
        t=t,
        nq=int(robot.nq),
        joint_names=tuple(robot.joint_names),
        x_lb=x_lb,
        x_ub=x_ub,
        g_lb=np.concatenate(ctx.row_lb),
        g_ub=np.concatenate(ctx.row_ub),
        p=ctx.parameter_vector(),
        p_at_tolerance=ctx.parameter_vector(at_tolerance=True),
        owners=tuple(
            Owner(o.id, o.kind, slack_index[o.id], tuple(owner_rows[o.id])) for o in owners
        ),
        slack_max=np.array([o.slack_upper for o in owners], float),
        slack_scale=cost.scale,
        placement=placement,
        extras=tuple((e, int(off)) for e, off in zip(extras, offsets, strict=True)),
        n_extra=n_extra,
        options=options,
        judge=judge,
        free_knots=cost.free,
        objective_function=ca.Function("objective", [x, p_all], [cost.f]),
        structure=structure,
        cached=cache.misses == misses,
        n_lifted=n_lifted,
    )


def knot_poses(
    robot: Robot, base: BasePlan | None, t: np.ndarray, options: OptimizerOptions, judge
) -> tuple[ca.MX, BaseVariables, KnotContext, tuple[ca.MX, ca.MX]]:
    """The joint knots ``q`` (nq, K), the base (a parameter, or decision variables when the
    optimiser places the arm: ``reconstruction.placement``), the knot context over the
    object's poses at the knots, and the kinematics' poses (positions (3, K), rotations (9, K)).
    The grasp is part of the structure: its zeros make the Hessian cheaper.

    With ``options.poses`` ``lifted`` the context's poses are symbols of their own, which
    ``build_problem`` ties to the kinematics' by hard rows: a row over neighbouring knots (a
    speed, an angular velocity) is then a function of twelve numbers per knot rather than of
    the kinematics of three knots, and the derivatives CasADi builds for IPOPT shrink with it."""
    k_count = len(t)
    x_q = ca.MX.sym("q", int(robot.nq), k_count)
    placement = BaseVariables(robot, base)
    grasp = (ca.DM(robot.grasp.translation), ca.DM(robot.grasp.rotation))
    pose = robot.kinematics.object_pose.map(k_count)
    pos, rot_h = pose(x_q, placement.position, placement.rotation, *grasp)
    rv = ca.reshape(rot_h, 9, k_count)  # column k = vec(R_k)
    if options.poses == "lifted":
        ctx = KnotContext(
            t, ca.MX.sym("position", 3, k_count), ca.MX.sym("rotation", 9, k_count), options, judge
        )
    else:
        ctx = KnotContext(t, pos, rv, options, judge)
    placement.attach(ctx, ctx.position)
    return x_q, placement, ctx, (pos, rv)


def decision_bounds(
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    k_count: int,
    n_slack: int,
    n_extra: int,
    placement: BaseVariables,
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``[vec(q), slacks, extras, base]``: the joint limits at every knot, the slacks
    fixed at zero (IPOPT then removes them: the rows are hard at their aims), the extras free,
    the base within its search box."""
    lb = [np.tile(q_lo, k_count), np.zeros(n_slack), np.full(n_extra, -np.inf), placement.lb]
    ub = [np.tile(q_hi, k_count), np.zeros(n_slack), np.full(n_extra, np.inf), placement.ub]
    return np.concatenate(lb), np.concatenate(ub)


def joint_limits(
    robot: Robot, options: OptimizerOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position bounds (nq,) shrunk by ``joint_margin``, velocity (nq,) and acceleration (nq,)."""
    lo, hi = robot.lower, robot.upper
    lo = np.where(np.isfinite(lo) & (lo > -1e10), lo + options.joint_margin, -np.inf)
    hi = np.where(np.isfinite(hi) & (hi < 1e10), hi - options.joint_margin, np.inf)
    v = robot.velocity_limit
    v = np.where((v > 0) & np.isfinite(v), v, 10.0) * options.velocity_margin
    a = robot.acceleration_limit  # the robot's own (URDFs carry none), else the option
    a = np.full(robot.nq, options.acceleration_limit) if a is None else np.asarray(a, float)
    return lo, hi, v, a
