"""The knot context: what a constraint kind's optimiser rows see of the transcription.

``reconstruction.problem`` lays a spec out over knot times ``t`` (K,) and hands every constraint
a :class:`KnotContext` holding the object's symbolic motion at the knots (object2world
positions (3, K) and rotations (9, K), whatever robot produced them), a parameter factory, the
constraint's slack, extra decision variables and the row sink. A kind writes its rows against
this and nothing else: it knows no robot.

Rules the context enforces so that the optimiser aims inside what the judge measures:

- the knots a constraint is judged on are :func:`features.constraints.base.inside`, the judge's
  own rule;
- velocities are the judge's (``numpy.gradient`` on the knot times, as a band operator from
  :func:`features.constraints.base.gradient_weights`), angular velocities the judge's central
  rotation logs; the knot spacing enters only as parameters, so any (non-uniform) layout works;
- every number is a parameter (:meth:`KnotContext.param`), so a compiled solver serves any spec
  of the same layout; the fraction of a tolerance a row aims at is an *aim* parameter
  (:meth:`KnotContext.aim`): its solve value comes from the optimiser options, and at 1 the rows
  are the judge's own tolerances (:meth:`KnotContext.at_tolerance`, used by the tests that
  drive rows and judge on the same motion).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import casadi as ca
import numpy as np

from tacit.features.constraints.base import (
    JudgeConfig,
    gradient_weights,
    inside,
    neighbours,
)

if TYPE_CHECKING:
    from tacit.features.constraints.base import Constraint


class Aims(Protocol):
    """The optimiser's aims the rows read (``reconstruction.problem.OptimizerOptions``)."""

    margin: float  # [1] fraction of each tolerance aimed at
    speed_margin: float  # [1] fraction of a speed limit aimed at
    constant_speed_tolerance: float  # [1] relative band aimed at (tighter spec bands win)
    shaking_tolerance: float  # [1] distance to the sinusoid, fraction of the amplitude
    start_tolerance: float  # [m] start and goal position
    start_orientation_tolerance: float  # [rad] start and goal orientation


@dataclass
class _Param:
    symbol: ca.MX
    value: np.ndarray  # column-major flat
    at_tolerance: np.ndarray  # the value when the rows are evaluated at the tolerances


@dataclass
class _Owner:
    """A constraint's share of the transcription (for the diagnosis and the tests)."""

    id: str
    kind: str
    slack: ca.MX | None = None
    slack_upper: float = math.inf
    rows: list[int] = field(default_factory=list)  # indices into KnotContext.rows
    structure: list[Any] = field(default_factory=list)


@dataclass
class Extra:
    """Extra decision variables of one constraint and how to start them from a warm start's
    object positions (K, 3) [m]."""

    owner: str
    symbol: ca.MX
    guess: Callable[[np.ndarray], np.ndarray]


# asin(s) / s = sum_n c_n s^(2n): (2n)! / (4^n (n!)^2 (2n + 1))
_ASIN_SERIES = tuple(
    math.factorial(2 * n) / (4**n * math.factorial(n) ** 2 * (2 * n + 1)) for n in range(7)
)


def rotation_rows(rv: ca.MX, i: int) -> ca.MX:
    """Row ``i`` of every rotation in ``rv`` (9, n) (column-major vec of R_k): (3, n)."""
    return rv[[i, i + 3, i + 6], :]


def dot(a: ca.MX, b: ca.MX) -> ca.MX:
    """Column-wise dot products (1, n) of (m, n) matrices."""
    return ca.sum1(a * b)


class KnotContext:
    """The object's motion at the knots, the parameters, slacks, extras and rows of a problem.

    Parameters
    ----------
    t : (K,) knot times [s], increasing (any spacing).
    position : ca.MX (3, K), object2world positions [m] at the knots.
    rotation : ca.MX (9, K), column-major vec of the object2world rotations at the knots.
    aims : the optimiser's aims (:class:`Aims`).
    judge : the tolerances the judge uses where a constraint gives none.
    """

    def __init__(
        self,
        t: np.ndarray,
        position: ca.MX,
        rotation: ca.MX,
        aims: Aims,
        judge: JudgeConfig | None = None,
    ):
        self.t = np.asarray(t, float)
        self.position = position
        self.rotation = rotation
        self.aims = aims
        self.judge = judge or JudgeConfig()
        self.params: list[_Param] = []
        self.rows: list[ca.MX] = []
        self.row_lb: list[np.ndarray] = []
        self.row_ub: list[np.ndarray] = []
        self.row_owner: list[str] = []
        self.owners: dict[str, _Owner] = {}
        self.extras: list[Extra] = []
        self.where = "spec"
        self._current: _Owner | None = None
        self._columns, weights = gradient_weights(self.t)
        self._gradient = None  # (K, 3) parameter of the gradient weights, made on first use
        self._gradient_value = weights
        self._span = None  # (1, K) parameter of 1 / (t[k+1] - t[k-1]) (one-sided at the ends)

    # ----- scope ----------------------------------------------------------------------------
    def begin(self, cid: str, kind: str, where: str) -> None:
        """Rows, parameters and slack that follow belong to constraint ``cid``."""
        self._current = self.owners.setdefault(cid, _Owner(cid, kind))
        self.where = where

    def end(self) -> None:
        self._current = None
        self.where = "spec"

    @property
    def row_count(self) -> int:
        """How many rows are written so far: the index in ``g`` of the next row."""
        return sum(int(r.numel()) for r in self.rows)

    @property
    def owner(self) -> _Owner:
        if self._current is None:
            raise RuntimeError("KnotContext: no constraint begun")
        return self._current

    # ----- knots and the motion there ---------------------------------------------------------
    def knots(self, c: Constraint) -> np.ndarray:
        """The knot indices (n,) constraint ``c`` is judged on (the judge's rule)."""
        index = np.flatnonzero(inside(self.t, c.t_start, c.t_end))
        self.owner.structure.append(("knots", int(index[0]), int(index[-1]), len(index)))
        return index

    def velocity(self, index: np.ndarray) -> ca.MX:
        """Object velocities (3, n) [m/s] at the knots ``index``: the judge's differences."""
        if self._gradient is None:
            self._gradient = self._global_param("gradient_weights", self._gradient_value)
        index = np.asarray(index, int)
        out = 0
        for r in range(3):
            cols = [int(j) for j in self._columns[index, r]]
            w = self._gradient[[int(k) for k in index], r].T  # (1, n)
            out = out + self.position[:, cols] * ca.repmat(w, 3, 1)
        return out

    def angular_velocity(self, index: np.ndarray) -> ca.MX:
        """World angular velocities (3, n) [rad/s] at the knots ``index``: the judge's
        ``log(R[k+1] R[k-1]^T) / (t[k+1] - t[k-1])`` (one-sided pairs at the ends):
        ``vee(M - M^T) / 2`` is ``sin(theta) axis``, scaled by ``theta / sin(theta)``."""
        if self._span is None:
            plus, minus = neighbours(len(self.t))
            span = 1.0 / (self.t[plus] - self.t[minus])
            self._span = self._global_param("inverse_span", span[None, :])  # (1, K)
        plus, minus = neighbours(len(self.t))
        index = np.asarray(index, int)
        r1 = self.rotation[:, [int(k) for k in plus[index]]]
        r0 = self.rotation[:, [int(k) for k in minus[index]]]
        rows1 = [rotation_rows(r1, i) for i in range(3)]
        rows0 = [rotation_rows(r0, i) for i in range(3)]
        # M = R1 R0^T, M_ij = row_i(R1) . row_j(R0)
        half_vee = 0.5 * ca.vertcat(
            dot(rows1[2], rows0[1]) - dot(rows1[1], rows0[2]),
            dot(rows1[0], rows0[2]) - dot(rows1[2], rows0[0]),
            dot(rows1[1], rows0[0]) - dot(rows1[0], rows0[1]),
        )
        # theta / sin(theta) as the series of asin(s) / s in s^2 = sin^2(theta) (theta below a
        # quarter turn): smooth and cheap, within 1e-9 relative of the judge's rotation log up
        # to theta = 0.3 rad over two knot spacings (6 rad/s at 20 Hz), 6e-7 at 0.5 rad
        s2 = ca.sum1(half_vee**2)
        scale = 1.0
        power = 1.0
        for c in _ASIN_SERIES[1:]:
            power = power * s2
            scale = scale + c * power
        span = self._span[:, [int(k) for k in index]]
        return half_vee * ca.repmat(scale * span, 3, 1)

    def rotations(self, index: np.ndarray) -> ca.MX:
        """Rotations (9, n) (column-major vec) at the knots ``index``."""
        return self.rotation[:, [int(k) for k in np.asarray(index, int)]]

    def positions(self, index: np.ndarray) -> ca.MX:
        """Positions (3, n) [m] at the knots ``index``."""
        return self.position[:, [int(k) for k in np.asarray(index, int)]]

    # ----- numbers ----------------------------------------------------------------------------
    def param(self, name: str, value: Any) -> ca.MX:
        """A parameter of the current constraint holding ``value`` (a number, a vector (n,) as a
        column, or a matrix (m, n))."""
        return self._make(f"{self.owner.id}.{name}", value, None)

    def aim(self, name: str, value: float, at_tolerance: float = 1.0) -> ca.MX:
        """The fraction of a tolerance a row aims at: ``value`` while solving, ``at_tolerance``
        (1: the tolerance itself) when the rows are evaluated at the tolerances."""
        return self._make(f"{self.owner.id}.{name}", value, at_tolerance)

    def adopt_param(self, symbol: ca.MX, value: Any) -> ca.MX:
        """Make an existing symbol (made before the context, e.g. an input of the kinematics) a
        parameter holding ``value``."""
        arr = np.asarray(value, dtype=float).reshape(symbol.shape)
        flat = arr.reshape(-1, order="F")
        self.params.append(_Param(symbol, flat, flat))
        return symbol

    def global_param(self, name: str, value: Any) -> ca.MX:
        """A parameter that belongs to no constraint (robot placement, weights, reference)."""
        return self._global_param(name, value)

    def _global_param(self, name: str, value: Any) -> ca.MX:
        return self._make(name, value, None)

    def _make(self, name: str, value: Any, at_tolerance: float | None) -> ca.MX:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        shape = arr.shape if arr.ndim == 2 else (arr.size, 1)
        sym = ca.MX.sym(name, *shape)
        flat = arr.reshape(shape).reshape(-1, order="F")
        tol = flat if at_tolerance is None else np.full_like(flat, at_tolerance)
        self.params.append(_Param(sym, flat, tol))
        if self._current is not None:
            self._current.structure.append(("param", name.rsplit(".", 1)[-1], shape))
        return sym

    # ----- decision variables -----------------------------------------------------------------
    def slack(self, upper: float = math.inf) -> ca.MX:
        """The current constraint's slack, in its own unit, ``0 <= s <= upper`` while
        diagnosing (fixed at 0 while solving); one per constraint, ``upper`` the tightest asked."""
        owner = self.owner
        if owner.slack is None:
            owner.slack = ca.MX.sym(f"s.{owner.id}")
        owner.slack_upper = min(owner.slack_upper, float(upper))
        return owner.slack

    def extra(self, n: int, guess: Callable[[np.ndarray], np.ndarray]) -> ca.MX:
        """``n`` extra decision variables of the current constraint (free, unbounded), started by
        ``guess(positions (K, 3)) -> (n,)`` from the warm start's object path."""
        sym = ca.MX.sym(f"x.{self.owner.id}", n)
        self.extras.append(Extra(self.owner.id, sym, guess))
        self.owner.structure.append(("extra", n))
        return sym

    # ----- rows -------------------------------------------------------------------------------
    def leq(self, expr: ca.MX) -> None:
        """Rows ``expr <= 0`` (every entry of ``expr``)."""
        self.between(expr, -np.inf, 0.0)

    def between(self, expr: ca.MX, lb: Any, ub: Any) -> None:
        """Rows ``lb <= expr <= ub`` (numeric bounds, broadcast)."""
        expr = ca.vec(expr)
        n = expr.numel()
        owner = "" if self._current is None else self._current.id
        if self._current is not None:
            self._current.rows.append(len(self.rows))
            self._current.structure.append(("rows", n))
        self.rows.append(expr)
        self.row_lb.append(np.broadcast_to(np.asarray(lb, float).reshape(-1, order="F"), n))
        self.row_ub.append(np.broadcast_to(np.asarray(ub, float).reshape(-1, order="F"), n))
        self.row_owner.append(owner)

    # ----- shared row shapes ------------------------------------------------------------------
    def within_distance(
        self, index: np.ndarray, point: ca.MX, tolerance: ca.MX, aim: ca.MX, slack: ca.MX
    ) -> None:
        """``|p_k - point| <= aim * tolerance + slack`` at the knots ``index`` (squared)."""
        d = self.positions(index) - ca.repmat(point, 1, len(index))
        self.leq(ca.sum1(d**2) - (aim * tolerance + slack) ** 2)

    def within_angle(
        self, index: np.ndarray, rotation: ca.MX, tolerance: ca.MX, aim: ca.MX, slack: ca.MX
    ) -> None:
        """The rotation angle to ``rotation`` (3, 3) within ``aim * tolerance + slack`` at the
        knots ``index``, as ``cos(angle) >= cos(aim tolerance + slack)`` (slack kept below
        ``pi - aim tolerance`` by its bound)."""
        ref = ca.repmat(ca.reshape(rotation, 9, 1), 1, len(index))
        cos = 0.5 * (dot(self.rotations(index), ref) - 1.0)
        self.leq(ca.cos(aim * tolerance + slack) - cos)

    # ----- results ----------------------------------------------------------------------------
    def signature(self) -> tuple:
        """What fixes the graph's structure: per constraint its kind and what it laid out."""
        return tuple((o.kind, tuple(o.structure)) for o in self.owners.values())

    def parameter_vector(self, at_tolerance: bool = False) -> np.ndarray:
        if not self.params:
            return np.zeros(0)
        return np.concatenate([p.at_tolerance if at_tolerance else p.value for p in self.params])

    def parameter_symbol(self) -> ca.MX:
        return ca.vertcat(*[ca.vec(p.symbol) for p in self.params])


def rows_hold(
    constraint: Constraint,
    t: np.ndarray,
    object2world: np.ndarray,
    aims: Aims,
    judge: JudgeConfig | None = None,
    extra: np.ndarray | None = None,
    at_tolerance: bool = True,
    slack: float = 1e-12,
) -> bool:
    """Whether ``constraint``'s rows hold on an object motion, its slack at 0: the tool to drive
    a kind's rows and its judge on the same motion (the kinds' tests).

    t: (K,) knot times [s]; object2world: (K, 4, 4) the object's poses there; ``extra``: the
    constraint's extra variables (default: their warm-start guess); ``at_tolerance``: the rows
    at the judge's tolerances (every aim 1), else at the optimiser's aims; ``slack``: rounding
    allowed in the rows' own units (finite differences of a still object are 1e-16, not 0).
    """
    t = np.asarray(t, float)
    k = len(t)
    position = ca.MX.sym("p", 3, k)
    rotation = ca.MX.sym("R", 9, k)
    ctx = KnotContext(t, position, rotation, aims, judge)
    ctx.begin(constraint.id, constraint.kind, constraint.id)
    constraint.rows(ctx)
    s = ctx.slack()
    ctx.end()
    extras = ca.vertcat(*[e.symbol for e in ctx.extras])
    g = ca.vertcat(*ctx.rows)
    f = ca.Function("rows", [position, rotation, s, extras, ctx.parameter_symbol()], [g])
    p_value = np.asarray(object2world[:, :3, 3], float).T
    r_value = np.asarray(object2world[:, :3, :3], float).transpose(0, 2, 1).reshape(k, 9).T
    if extra is None:
        extra = np.concatenate([e.guess(p_value.T) for e in ctx.extras]) if ctx.extras else []
    value = np.asarray(
        f(p_value, r_value, 0.0, np.asarray(extra, float), ctx.parameter_vector(at_tolerance)),
        float,
    ).reshape(-1)
    lb, ub = np.concatenate(ctx.row_lb), np.concatenate(ctx.row_ub)
    return bool(np.all((value >= lb - slack) & (value <= ub + slack)))
