"""The one interpolation through a replay's knots: what the export, the dense judges and the
metrics sample between the knots.

A replay is joint positions at its knots (``t`` (K,), ``q`` (K, nq)). Between them the motion is
a quintic B-spline through every knot with zero velocity and zero acceleration at both ends
(rest to rest), so position, velocity, acceleration and jerk are continuous: a 1 kHz controller
sees no jump in acceleration. ``KnotSpline.sample(rate)`` gives every derivative on a uniform
grid from the first knot to the last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Samples:
    """A replay sampled densely: ``t`` (N,) [s], ``q``, ``qd``, ``qdd``, ``qddd`` (N, nq) [rad,
    rad/s, rad/s^2, rad/s^3]."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray


@dataclass(frozen=True)
class BSpline:
    """A B-spline of degree ``k`` on the knot vector ``knots`` with coefficients (M, nq).

    The same spline SciPy's ``make_interp_spline`` builds (``tests/test_interpolation.py``
    compares the two), written in NumPy because ``scipy.interpolate`` costs a command such as
    ``tacit export`` more to import than the export takes to compute."""

    knots: np.ndarray  # (M + k + 1,)
    coefficients: np.ndarray  # (M, nq)
    k: int

    def __call__(self, x: np.ndarray, nu: int = 0) -> np.ndarray:
        """The ``nu``-th derivative (N, nq) at ``x`` (N,) inside the knots."""
        knots, c, k = self.knots, self.coefficients, self.k
        for _ in range(nu):  # the derivative of a B-spline is a B-spline of one degree less
            span = (knots[k + 1 : len(c) + k] - knots[1 : len(c)])[:, None]
            c = k * (c[1:] - c[:-1]) / span
            knots, k = knots[1:-1], k - 1
        x = np.asarray(x, dtype=float)
        j = np.clip(np.searchsorted(knots, x, side="right") - 1, k, len(c) - 1)
        basis = _basis(knots, k, x, j)  # (N, k + 1)
        rows = j[:, None] - k + np.arange(k + 1)  # (N, k + 1) coefficient indices
        return np.einsum("nr,nrq->nq", basis, c[rows])


def _basis(knots: np.ndarray, k: int, x: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The ``k + 1`` B-splines of degree ``k`` not zero on the span ``knots[j] <= x <
    knots[j + 1]``, at ``x`` (N,): (N, k + 1) (de Boor's recurrence, as in his BSPLVB)."""
    b = np.zeros((len(x), k + 1))
    b[:, 0] = 1.0
    left = np.empty((len(x), k + 1))
    right = np.empty((len(x), k + 1))
    for d in range(1, k + 1):
        left[:, d] = x - knots[j + 1 - d]
        right[:, d] = knots[j + d] - x
        saved = np.zeros(len(x))
        for r in range(d):
            term = b[:, r] / (right[:, r + 1] + left[:, d - r])
            b[:, r] = saved + right[:, r + 1] * term
            saved = left[:, d - r] * term
        b[:, d] = saved
    return b


def interpolating_spline(x: np.ndarray, y: np.ndarray, k: int) -> BSpline:
    """The spline of odd degree ``k`` through ``(x_i, y_i)`` with its first ``(k - 1) / 2``
    derivatives zero at both ends: knots at the data with ``k`` more at each end (SciPy's
    ``make_interp_spline(x, y, k, bc_type=(rest, rest))``).

    The collocation matrix is banded: at the first point the value and the derivatives, at the
    last the derivatives and the value, between them one interpolation row per point with its
    ``k + 1`` B-splines."""
    n, ends = len(x), (k - 1) // 2
    knots = np.r_[(x[0],) * k, x, (x[-1],) * k]
    m = n + 2 * ends  # coefficients
    unit = np.eye(m, k + 1)  # unit coefficients at the first k + 1, then at the last
    local, tail = BSpline(knots, unit, k), BSpline(knots, unit[::-1, ::-1], k)
    first = [local(x[:1], nu)[0] for nu in range(ends + 1)]  # (k + 1,) each
    last = [tail(x[-1:], nu)[0] for nu in range(ends, -1, -1)]
    inner_j = np.arange(1, n - 1) + k
    inner = _basis(knots, k, x[1:-1], inner_j)  # (n - 2, k + 1), columns j - k .. j
    band = np.vstack([first, inner, last])  # (m, k + 1): row r's columns start at lo[r]
    lo = np.r_[np.zeros(ends + 1, int), inner_j - k, np.full(ends + 1, m - k - 1)]
    rhs = np.vstack([y[:1], np.zeros((ends, y.shape[1])), y[1:-1],
                     np.zeros((ends, y.shape[1])), y[-1:]])  # fmt: skip
    return BSpline(knots, _solve_band(band, lo, rhs), k)


# [1] coefficients up to which the system is solved dense in NumPy (a few milliseconds); above,
# by LAPACK's banded solver through SciPy, whose import costs more than a small solve
DENSE_UP_TO = 1500


def _solve_band(band: np.ndarray, lo: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``A c = rhs`` where row ``r`` of ``A`` is ``band[r]`` at columns ``lo[r] ..
    lo[r] + w - 1``, with partial pivoting (LAPACK)."""
    m, w = band.shape
    rows = np.repeat(np.arange(m), w)
    cols = (lo[:, None] + np.arange(w)).ravel()
    if m <= DENSE_UP_TO:
        a = np.zeros((m, m))
        a[rows, cols] = band.ravel()
        return np.linalg.solve(a, rhs)
    from scipy.linalg import solve_banded

    lower = int(np.max(np.arange(m) - lo))
    upper = int(np.max(lo + w - 1 - np.arange(m)))
    ab = np.zeros((lower + upper + 1, m))
    ab[upper + rows - cols, cols] = band.ravel()
    return solve_banded((lower, upper), ab, rhs)


@dataclass(frozen=True)
class KnotSpline:
    """The quintic rest-to-rest spline through a replay's knots (see the module docstring)."""

    t: np.ndarray  # (K,) [s] knot times
    q: np.ndarray  # (K, nq) [rad] knot positions
    spline: BSpline

    @classmethod
    def through(cls, t: np.ndarray, q: np.ndarray) -> KnotSpline:
        t = np.asarray(t, dtype=float).reshape(-1)
        q = np.asarray(q, dtype=float).reshape(len(t), -1)
        if len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("knot times must be at least 2 and strictly increasing")
        # too few knots for a quintic with four end conditions: a cubic with two
        return cls(t, q, interpolating_spline(t, q, 3 if len(t) < 6 else 5))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def times(self, rate: float) -> np.ndarray:
        """Uniform sample times at ``rate`` [Hz] from the first knot to the last (both
        included; the last step may be shorter)."""
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate!r}")
        n = int(np.floor(self.duration * rate + 1e-9))
        t = self.t[0] + np.arange(n + 1) / rate
        if t[-1] < self.t[-1] - 1e-12:
            t = np.r_[t, self.t[-1]]
        return t

    def at(self, t: np.ndarray) -> Samples:
        """Position and its first three derivatives at the times ``t`` (inside the knots)."""
        t = np.clip(np.asarray(t, dtype=float), self.t[0], self.t[-1])
        s = self.spline
        return Samples(t, s(t), s(t, nu=1), s(t, nu=2), s(t, nu=3))

    def sample(self, rate: float) -> Samples:
        """Every derivative at ``rate`` [Hz] over the whole replay."""
        return self.at(self.times(rate))
