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
``tacit approve --interactive`` and the oracle page draw the same series. Each kind's series is
its own (``FeatureKind.measure`` in ``features/kinds/``); this module holds what they share.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.kind import registry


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


def inside(feature: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    """(N,) bool: the samples of ``t`` within the feature's interval."""
    return (t >= feature["t_start"]) & (t <= feature["t_end"])


def angle_deg(cos: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@dataclass
class View:
    """What a kind's ``measure`` reads: the signals, the window's mask ``sel`` and times ``t``,
    the configuration and the surfaces (dicts of the features file)."""

    signals: Any
    sel: np.ndarray
    t: np.ndarray
    config: DetectionConfig
    surfaces: Sequence[Mapping[str, Any]] = ()


def measure(
    feature: Mapping[str, Any],
    signals: Any,
    surfaces: Sequence[Mapping[str, Any]] = (),
    config: DetectionConfig | None = None,
) -> Measure:
    """The series the definition of ``feature``'s kind measures (see the module docstring)."""
    cfg = config or DetectionConfig()
    sel = window(feature, signals.t)
    view = View(signals, sel, signals.t[sel], cfg, surfaces)
    kind = registry().get(feature["kind"])
    found = None if kind is None else kind.measure(feature, view)
    return found if found is not None else speed_series(view)


def speed_series(
    view: View,
    lines: Mapping[str, float] | None = None,
    band: tuple[float, float] | None = None,
    ramp: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> Measure:
    """The smoothed speed with ``v_rest`` and a kind's own ``lines``, ``band`` or ``ramp``."""
    shown = {"v_rest": view.config.motion.v_rest, **(lines or {})}
    speed = view.signals.speed[view.sel]
    return Measure("speed", "m/s", view.t, speed, shown, band, ramp)
