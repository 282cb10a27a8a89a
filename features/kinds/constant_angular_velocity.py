"""``constant_angular_velocity``: the object turns about a fixed axis at a steady rate, above
``min_rate``, for at least ``min_duration`` ("turn it", the pour); always a phase."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.angular import detect_constant_angular_velocity
from tacit.features.kind import FeatureKind, Run, Setting, Tolerance, vec
from tacit.features.measure import Measure, View

_DEG = math.pi / 180.0
_SECTION = "constant_angular_velocity"


@dataclass(frozen=True)
class ConstantAngularVelocityConfig:
    """How steady a turn's axis and rate are, how fast, how long."""

    axis_tolerance: float = defaults.AXIS_TOLERANCE  # [rad] angle to the mean axis
    rate_tolerance: float = defaults.RATE_TOLERANCE  # [1] relative band around the mean rate
    min_rate: float = defaults.MIN_RATE  # [rad/s] smallest mean rate
    min_duration: float = 1.5  # [s]


class ConstantAngularVelocity(FeatureKind):
    kind = "constant_angular_velocity"
    ORDER = 50
    SCHEMA = {
        "required": ["axis", "rate"],
        "properties": {"axis": {"$ref": "#/$defs/vector3"}, "rate": {"$ref": "#/$defs/number"}},
    }
    COLOR = "#9467bd"
    PLOT_AXIS = "angular"
    SUMMARY = ("rate", "rad/s")
    SETTINGS = ConstantAngularVelocityConfig
    TOLERANCES = (
        Tolerance(_SECTION, "axis_tolerance", "axis tolerance", "deg", _DEG, "axis_tolerance"),
        Tolerance(_SECTION, "rate_tolerance", "rate band +-", "%", 0.01, "rate_tolerance"),
    )
    TUNE = (
        Setting(_SECTION, "axis_tolerance", high=80 * _DEG),
        Setting(_SECTION, "rate_tolerance", high=0.9),
        Setting(_SECTION, "min_rate"),
        Setting(_SECTION, "min_duration"),
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_constant_angular_velocity(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.constant_angular_velocity(truth.decimated(run), run.config)

    def key_figures(self, feature) -> list[str]:
        g = feature.get
        return [f"rate {g('rate'):.3f} rad/s about {vec(g('axis'), 2)}"]

    def measure(self, feature, view: View) -> Measure:
        """The angular rate [rad/s] with its +-band and ``min_rate``."""
        c = view.config.constant_angular_velocity
        tol = feature.get("rate_tolerance") or c.rate_tolerance
        rate = float(feature.get("rate"))
        band = (rate * (1 - tol), rate * (1 + tol))
        speed = view.signals.angular_speed[view.sel]
        return Measure("angular rate", "rad/s", view.t, speed, {"min_rate": c.min_rate}, band)
