"""Noise-free object motion from a script of primitives, as in the paper's simulated dataset.

A script is a start pose and a list of steps, each one primitive::

    {"start": {"position": [0.4, -0.2, 0.05], "orientation": [0, 0, 0, 1]},
     "steps": [{"dwell": {"duration": 1.0}},
               {"reach": {"position": [0.5, 0, 0.2], "duration": 1.5, "orientation": [...]}},
               {"line": {"to": [0.6, 0.2, 0.2], "speed": 0.06, "ramp": 0.4}},
               {"accelerate": {"direction": [1, 0, 0], "acceleration": 0.3, "duration": 0.8}},
               {"rotate": {"axis": [0, 1, 0], "rate": 0.5, "duration": 2.0, "center": [...]}},
               {"circle": {"center": [...], "normal": [0, 0, 1], "speed": 0.12, "turns": 2}},
               {"shake": {"axis": [0, 0, 1], "frequency": 3.0, "amplitude": 0.03, "duration": 3}}]}

Every primitive starts and ends at rest, so the motion is continuous in position and velocity:
``reach`` is minimum-jerk; ``line``, ``circle`` and ``rotate`` follow a trapezoidal profile with
smooth (cosine) ramps of ``ramp`` seconds around a constant-speed cruise; ``accelerate`` speeds up
at a constant rate for ``duration`` and then slows down at the same rate; ``shake`` is a sinusoid
along ``axis`` whose amplitude fades in and out over a quarter period. Orientations stay fixed
except in ``reach`` (Slerp with the minimum-jerk profile) and ``rotate`` (about a world axis through
``center``, the object origin by default, so turning in place keeps the position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory

DENSE_RATE = 200.0  # [Hz] sampling of the noise-free motion


@dataclass(frozen=True)
class Segment:
    """One primitive's span of the motion: kind, [t_start, t_end] [s] and its parameters."""

    kind: str
    t_start: float
    t_end: float
    params: dict[str, Any] = field(default_factory=dict)


def _min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 0 -> 1 over s in [0, 1]."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _trapezoid(total: float, cruise_speed: float, ramp: float, tau: np.ndarray) -> np.ndarray:
    """Distance covered at times tau of a move of length ``total`` [m or rad] at ``cruise_speed``
    with cosine speed ramps of ``ramp`` s: speed v(t) = v (1 - cos(pi t / ramp)) / 2 while ramping.
    """
    cruise_speed = _reachable_speed(total, cruise_speed, ramp)
    ramp_dist = cruise_speed * ramp / 2.0  # distance covered during one ramp
    cruise = max(total - 2.0 * ramp_dist, 0.0) / cruise_speed
    t1, t2 = ramp, ramp + cruise
    out = np.empty_like(tau)
    a = tau < t1
    x = tau[a]
    out[a] = cruise_speed * (x / 2.0 - ramp / (2.0 * math.pi) * np.sin(math.pi * x / ramp))
    b = (tau >= t1) & (tau < t2)
    out[b] = ramp_dist + cruise_speed * (tau[b] - t1)
    c = tau >= t2
    x = np.minimum(tau[c] - t2, ramp)
    # mirror of the ramp-up: speed falls from cruise to 0
    out[c] = (
        ramp_dist
        + cruise_speed * cruise
        + cruise_speed * (x / 2.0 + ramp / (2.0 * math.pi) * np.sin(math.pi * x / ramp))
    )
    return out


def _reachable_speed(total: float, cruise_speed: float, ramp: float) -> float:
    """The cruise speed, lowered for a move so short that its two ramps alone would overshoot."""
    return min(cruise_speed, total / ramp) if total > 0 else cruise_speed


def _trapezoid_duration(total: float, cruise_speed: float, ramp: float) -> float:
    cruise_speed = _reachable_speed(total, cruise_speed, ramp)
    return 2.0 * ramp + max(total - cruise_speed * ramp, 0.0) / cruise_speed


def _unit(v: Any, where: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-9:
        raise InputError("expected a non-zero 3-vector", where)
    return v / n


class MotionBuilder:
    """Appends primitives to a dense (``DENSE_RATE``) noise-free object2world motion."""

    def __init__(self, position: Any, orientation: Any = (0.0, 0.0, 0.0, 1.0)):
        p0 = np.asarray(position, dtype=float).reshape(3)
        q0 = Rotation.from_quat(np.asarray(orientation, dtype=float)).as_quat()
        self._chunks_t: list[np.ndarray] = [np.zeros(1)]
        self._chunks_p: list[np.ndarray] = [p0[None]]
        self._chunks_q: list[np.ndarray] = [q0[None]]
        self.segments: list[Segment] = []

    # ----- state --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self._chunks_t[-1][-1])

    @property
    def position(self) -> np.ndarray:
        return self._chunks_p[-1][-1].copy()

    @property
    def orientation(self) -> Rotation:
        return Rotation.from_quat(self._chunks_q[-1][-1])

    def _append(self, kind: str, duration: float, fn, **params: Any) -> MotionBuilder:
        """Sample ``fn(tau) -> (positions, quats)`` for tau in (0, duration]."""
        if not (duration > 0 and math.isfinite(duration)):
            raise InputError(f"expected a positive duration, got {duration!r}", kind)
        n = max(1, int(round(duration * DENSE_RATE)))
        tau = np.arange(1, n + 1) / DENSE_RATE
        tau[-1] = duration
        p, q = fn(tau)
        t0 = self.time
        self._chunks_t.append(t0 + tau)
        self._chunks_p.append(p)
        self._chunks_q.append(q)
        self.segments.append(Segment(kind, t0, t0 + duration, params))
        return self

    # ----- primitives ---------------------------------------------------------------------
    def dwell(self, duration: float) -> MotionBuilder:
        p0, q0 = self.position, self.orientation.as_quat()
        return self._append(
            "dwell",
            duration,
            lambda tau: (np.tile(p0, (len(tau), 1)), np.tile(q0, (len(tau), 1))),
        )

    def reach(self, position: Any, duration: float, orientation: Any = None) -> MotionBuilder:
        p0, r0 = self.position, self.orientation
        p1 = np.asarray(position, dtype=float).reshape(3)
        r1 = r0 if orientation is None else Rotation.from_quat(orientation)
        slerp = Slerp([0.0, 1.0], Rotation.concatenate([r0, r1]))

        def fn(tau):
            s = _min_jerk(tau / duration)
            return p0 + s[:, None] * (p1 - p0), slerp(s).as_quat()

        return self._append("reach", duration, fn, position=p1.tolist())

    def line(self, to: Any, speed: float, ramp: float = 0.4) -> MotionBuilder:
        p0, q0 = self.position, self.orientation.as_quat()
        p1 = np.asarray(to, dtype=float).reshape(3)
        length = float(np.linalg.norm(p1 - p0))
        direction = (p1 - p0) / max(length, 1e-12)
        duration = _trapezoid_duration(length, speed, ramp)

        def fn(tau):
            s = _trapezoid(length, speed, ramp, tau)
            return p0 + s[:, None] * direction, np.tile(q0, (len(tau), 1))

        return self._append("line", duration, fn, speed=speed, ramp=ramp, direction=direction)

    def circle(
        self, center: Any, speed: float, turns: float = 1.0, normal: Any = (0, 0, 1), ramp=0.4
    ) -> MotionBuilder:
        """Arc about ``center`` in the plane through the current position normal to ``normal``."""
        p0, q0 = self.position, self.orientation.as_quat()
        n = _unit(normal, "circle.normal")
        c = np.asarray(center, dtype=float).reshape(3)
        r0 = p0 - c
        r0 = r0 - n * np.dot(r0, n)
        radius = float(np.linalg.norm(r0))
        if radius < 1e-6:
            raise InputError("the start position lies on the circle's centre", "circle.center")
        length = 2.0 * math.pi * radius * turns
        duration = _trapezoid_duration(length, speed, ramp)

        def fn(tau):
            angle = _trapezoid(length, speed, ramp, tau) / radius
            rot = Rotation.from_rotvec(angle[:, None] * n)
            return p0 + rot.apply(r0) - r0, np.tile(q0, (len(tau), 1))

        return self._append("circle", duration, fn, speed=speed, radius=radius, turns=turns)

    def rotate(
        self, axis: Any, rate: float, duration: float, center: Any = None, ramp: float = 0.3
    ) -> MotionBuilder:
        """Turn about a world axis through ``center`` for ``duration`` s, cruising at ``rate``."""
        p0, r0 = self.position, self.orientation
        k = _unit(axis, "rotate.axis")
        c = p0 if center is None else np.asarray(center, dtype=float).reshape(3)
        if duration <= 2.0 * ramp:
            raise InputError(
                f"expected a duration longer than its two {ramp:g} s ramps, got {duration:g} s",
                "rotate.duration",
            )
        angle_total = rate * (duration - ramp)  # trapezoid of total duration ``duration``

        def fn(tau):
            angle = _trapezoid(angle_total, rate, ramp, tau)
            rot = Rotation.from_rotvec(angle[:, None] * k)
            return c + rot.apply(p0 - c), (rot * r0).as_quat()

        return self._append("rotate", duration, fn, axis=k.tolist(), rate=rate, ramp=ramp)

    def accelerate(self, direction: Any, acceleration: float, duration: float) -> MotionBuilder:
        """Speed up along ``direction`` at ``acceleration`` for ``duration``, then slow to rest."""
        p0, q0 = self.position, self.orientation.as_quat()
        d = _unit(direction, "accelerate.direction")
        a, T = float(acceleration), float(duration)

        def fn(tau):
            s = np.where(
                tau <= T,
                0.5 * a * tau**2,
                a * T**2 - 0.5 * a * (2 * T - np.minimum(tau, 2 * T)) ** 2,
            )
            return p0 + s[:, None] * d, np.tile(q0, (len(tau), 1))

        return self._append("accelerate", 2.0 * T, fn, acceleration=a, direction=d.tolist())

    def shake(
        self, axis: Any, frequency: float, amplitude: float, duration: float
    ) -> MotionBuilder:
        """Sinusoid of ``amplitude`` [m] at ``frequency`` [Hz] along ``axis``, faded in and out."""
        p0, q0 = self.position, self.orientation.as_quat()
        k = _unit(axis, "shake.axis")
        fade = 0.25 / frequency

        def fn(tau):
            env = np.clip(np.minimum(tau, duration - tau) / fade, 0.0, 1.0)
            env = env**2 * (3.0 - 2.0 * env)
            s = amplitude * env * np.sin(2.0 * math.pi * frequency * tau)
            return p0 + s[:, None] * k, np.tile(q0, (len(tau), 1))

        return self._append(
            "shake", duration, fn, axis=k.tolist(), frequency=frequency, amplitude=amplitude
        )

    # ----- result -------------------------------------------------------------------------
    def build(self, source: str = "synthetic") -> Trajectory:
        """The dense noise-free trajectory (``DENSE_RATE``)."""
        t = np.concatenate(self._chunks_t)
        p = np.concatenate(self._chunks_p)
        q = np.concatenate(self._chunks_q)
        keep = np.concatenate([[True], np.diff(t) > 1e-9])
        return Trajectory(t[keep], p[keep], q[keep], source=source)


_PRIMITIVES = ("dwell", "reach", "line", "circle", "rotate", "accelerate", "shake")


def from_script(script: dict[str, Any], where: str = "script") -> MotionBuilder:
    """Build a motion from a script dict (see the module docstring); errors name the step."""
    if not isinstance(script, dict) or "start" not in script or "steps" not in script:
        raise InputError("expected an object with 'start' and 'steps'", where)
    start = script["start"]
    try:
        builder = MotionBuilder(start["position"], start.get("orientation", (0, 0, 0, 1)))
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(
            f"start: expected position [x,y,z] and orientation ({err})", where
        ) from err
    for i, step in enumerate(script["steps"]):
        here = f"{where}: steps[{i}]"
        if not isinstance(step, dict) or len(step) != 1:
            raise InputError(f"expected one primitive of {', '.join(_PRIMITIVES)}", here)
        ((kind, params),) = step.items()
        if kind not in _PRIMITIVES:
            raise InputError(f"unknown primitive '{kind}': expected {', '.join(_PRIMITIVES)}", here)
        if kind == "dwell" and not isinstance(params, dict):
            params = {"duration": params}
        try:
            getattr(builder, kind)(**params)
        except InputError as err:
            raise InputError(err.reason, f"{here}.{kind}") from err
        except (TypeError, ValueError) as err:
            raise InputError(f"bad parameters ({err})", f"{here}.{kind}") from err
    return builder
