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
from scipy.interpolate import BSpline, make_interp_spline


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
        nq = q.shape[1]
        if len(t) < 6:  # too few knots for a quintic with four end conditions: a cubic
            rest = [(1, np.zeros(nq))]
            spline = make_interp_spline(t, q, k=3, bc_type=(rest, rest))
        else:
            rest = [(1, np.zeros(nq)), (2, np.zeros(nq))]
            spline = make_interp_spline(t, q, k=5, bc_type=(rest, rest))
        return cls(t, q, spline)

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
