"""``constant_speed``: the speed stays within +-``tolerance`` of its mean for at least
``min_duration`` ("move steadily"); a detail of the movement it lies in."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.speed import detect_constant_speed
from tacit.features.kind import FeatureKind, Run, Setting, Tolerance, sig
from tacit.features.measure import Measure, View, speed_series


@dataclass(frozen=True)
class ConstantSpeedConfig:
    """How steady a constant speed is, and for how long."""

    tolerance: float = defaults.CONSTANT_SPEED_TOLERANCE  # [1] relative band around the mean
    min_duration: float = 1.5  # [s]


class ConstantSpeed(FeatureKind):
    kind = "constant_speed"
    ORDER = 40
    SCHEMA = {
        "required": ["speed"],
        "properties": {
            "speed": {"$ref": "#/$defs/nonnegative"},
            "tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }
    PARENTS = ("movement",)
    COLOR = "#2ca02c"
    PLOT_AXIS = "linear"
    SUMMARY = ("speed", "m/s")
    SETTINGS = ConstantSpeedConfig
    TOLERANCES = (
        Tolerance("constant_speed", "tolerance", "speed band +-", "%", 0.01, "tolerance"),
    )
    TUNE = (
        Setting("constant_speed", "tolerance", high=0.9),
        Setting("constant_speed", "min_duration"),
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_constant_speed(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.constant_speed(truth.decimated(run), run.config)

    def key_figures(self, feature) -> list[str]:
        g = feature.get
        parts = [f"speed {g('speed'):.3f} m/s"]
        if g("tolerance") is not None:
            parts.append(f"+-{sig(100 * g('tolerance'))} %")
        return parts

    def measure(self, feature, view: View) -> Measure:
        g = feature.get
        tol = g("tolerance") or view.config.constant_speed.tolerance
        return speed_series(view, band=(g("speed") * (1 - tol), g("speed") * (1 + tol)))
