"""What a feature's definition measures, as a time series the oracle can look at.

``measure(feature, signals, surfaces, config)`` returns a ``Measure``: the quantity the kind's
definition (docs/formats.md) thresholds, over the feature's interval padded by half its length
(at least 1 s) on either side, with the limits that decide it:

- contact (``surface_proximity``): the distance [mm] of the reference point to its surface's
  plane, with ``d_max`` and the 5 mm behind it;
- holds: the angle [deg] to the interval's mean orientation (``orientation_hold``) or of the held
  object axis to its direction (``axis_hold``), with the tolerance;
- ``constant_direction``: the angle [deg] of the velocity to the feature's direction;
- ``constant_angular_velocity``: the angular rate [rad/s] with its +-band;
- ``shaking``: the position [mm] along the shake's axis about the smoothed path;
- the speed kinds (``movement``, ``intermediary_point``, ``speed_below``, ``constant_speed``,
  ``accelerating``, ``decelerating``): the speed [m/s] with ``v_rest``, the threshold, the band
  or the ramp's mean rate.

``signals`` are those the detectors saw (``features.detectors.signals.prepare``). The PNG of
``tacit approve --interactive`` and the oracle page draw the same series.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.config import DetectionConfig


@dataclass
class Measure:
    """One series: ``t`` [s] and ``y`` [unit] with horizontal ``lines`` {label: value}, an
    optional ``band`` (lo, hi) over the interval and an optional ``ramp`` ((t0, y0), (t1, y1))."""

    quantity: str
    unit: str
    t: np.ndarray
    y: np.ndarray
    lines: dict[str, float] = field(default_factory=dict)
    band: tuple[float, float] | None = None
    ramp: tuple[tuple[float, float], tuple[float, float]] | None = None

    def to_dict(self, max_points: int = 600) -> dict[str, Any]:
        """JSON-ready, thinned to at most ``max_points`` samples (the page draws it)."""
        step = max(1, int(math.ceil(len(self.t) / max_points)))
        y = np.where(np.isfinite(self.y), self.y, np.nan)[::step]
        return {
            "quantity": self.quantity,
            "unit": self.unit,
            "t": [round(float(v), 4) for v in self.t[::step]],
            "y": [None if not math.isfinite(v) else round(float(v), 6) for v in y],
            "lines": {k: float(v) for k, v in self.lines.items()},
            "band": None if self.band is None else [float(v) for v in self.band],
            "ramp": None if self.ramp is None else [list(map(float, p)) for p in self.ramp],
        }


def window(feature: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    """(N,) bool: the feature's interval padded by half its length, at least 1 s."""
    t0, t1 = feature["t_start"], feature["t_end"]
    pad = max(1.0, 0.5 * (t1 - t0))
    return (t >= t0 - pad) & (t <= t1 + pad)


def _inside(feature: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    return (t >= feature["t_start"]) & (t <= feature["t_end"])


def _angle_deg(cos: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def measure(
    feature: Mapping[str, Any],
    signals: Any,
    surfaces: Sequence[Mapping[str, Any]] = (),
    config: DetectionConfig | None = None,
) -> Measure:
    """The series the definition of ``feature``'s kind measures (see the module docstring)."""
    cfg = config or DetectionConfig()
    kind = feature["kind"]
    sel = window(feature, signals.t)
    t = signals.t[sel]
    g = feature.get
    if kind == "surface_proximity":
        surface = next((s for s in surfaces if str(s["id"]) == str(g("surface"))), None)
        if surface is not None:
            normal = np.asarray(surface["normal"], float)
            normal = normal / np.linalg.norm(normal)
            dist = (signals.position[sel] - np.asarray(surface["point"], float)) @ normal
            sp = cfg.surface_proximity
            lines = {"d_max": 1000 * sp.d_max, "behind": -1000 * sp.behind}
            return Measure(f"distance to {surface['id']}", "mm", t, 1000 * dist, lines)
    if kind == "orientation_hold":
        quat = np.asarray(g("orientation"), float)
        angle = (Rotation.from_quat(signals.quat[sel]) * Rotation.from_quat(quat).inv()).magnitude()
        lines = {"tolerance": math.degrees(g("tolerance"))}
        return Measure("angle to the held orientation", "deg", t, np.degrees(angle), lines)
    if kind == "axis_hold":
        rot = Rotation.from_quat(signals.quat[sel])
        cos = rot.apply(np.asarray(g("axis"), float)) @ np.asarray(g("direction"), float)
        lines = {"tolerance": math.degrees(g("tolerance"))}
        return Measure("angle of the held axis", "deg", t, _angle_deg(cos), lines)
    if kind == "constant_direction":
        v = signals.velocity[sel]
        unit = v / np.maximum(np.linalg.norm(v, axis=1), 1e-12)[:, None]
        tol = g("tolerance") or cfg.constant_direction.tolerance
        angle = _angle_deg(unit @ np.asarray(g("direction"), float))
        return Measure(
            "velocity's angle to the direction", "deg", t, angle, {"tolerance": math.degrees(tol)}
        )
    if kind == "constant_angular_velocity":
        c = cfg.constant_angular_velocity
        tol = g("rate_tolerance") or c.rate_tolerance
        rate = float(g("rate"))
        band = (rate * (1 - tol), rate * (1 + tol))
        lines = {"min_rate": c.min_rate}
        return Measure("angular rate", "rad/s", t, signals.angular_speed[sel], lines, band)
    if kind == "shaking":
        return _shaking(feature, signals, sel, t, cfg)
    return _speed(feature, signals, sel, t, cfg)


def _shaking(feature, signals, sel, t, cfg) -> Measure:
    swing = signals.position_raw[sel] - signals.position[sel]
    axis = feature.get("axis")
    if axis is None:  # the direction the raw path swings most about the smoothed one
        inside = _inside(feature, t)
        part = swing[inside] if inside.sum() >= 3 else swing
        axis = np.linalg.svd(part - part.mean(axis=0), full_matrices=False)[2][0]
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    amp = 1000 * cfg.shaking.min_amplitude
    lines = {"min amplitude": amp, "-min amplitude": -amp}
    return Measure("swing along the shake axis", "mm", t, 1000 * swing @ axis, lines)


def _speed(feature, signals, sel, t, cfg) -> Measure:
    kind, g = feature["kind"], feature.get
    lines = {"v_rest": cfg.motion.v_rest}
    band = ramp = None
    if kind == "speed_below":
        lines["threshold"] = float(g("threshold"))
    elif kind == "constant_speed":
        tol = g("tolerance") or cfg.constant_speed.tolerance
        band = (g("speed") * (1 - tol), g("speed") * (1 + tol))
    elif kind in ("accelerating", "decelerating"):
        inside = _inside(feature, signals.t)
        if inside.any():
            t0, t1 = feature["t_start"], feature["t_end"]
            y0 = float(signals.speed[inside][0])
            ramp = ((t0, y0), (t1, y0 + float(g("acceleration")) * (t1 - t0)))
    return Measure("speed", "m/s", t, signals.speed[sel], lines, band, ramp)
