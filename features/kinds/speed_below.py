"""``speed_below``: the object moves (above ``v_rest``) but slower than ``threshold`` for at least
``min_duration`` ("carry it slowly"); a detail of the movement it lies in."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.speed import detect_speed_below
from tacit.features.kind import FeatureKind, Run, Setting, Tolerance, sig
from tacit.features.measure import Measure, View, speed_series


@dataclass(frozen=True)
class SpeedBelowConfig:
    """The speed a slow stretch stays below, and for how long."""

    threshold: float = defaults.SPEED_BELOW  # [m/s]
    min_duration: float = 1.0  # [s]


class SpeedBelow(FeatureKind):
    kind = "speed_below"
    ORDER = 30
    SCHEMA = {
        "required": ["threshold", "max_speed"],
        "properties": {
            "threshold": {"$ref": "#/$defs/positive"},
            "max_speed": {"$ref": "#/$defs/nonnegative"},
        },
    }
    PARENTS = ("movement",)
    COLOR = "#1f77b4"
    PLOT_AXIS = "linear"
    SUMMARY = ("max_speed", "m/s")
    SETTINGS = SpeedBelowConfig
    TOLERANCES = (Tolerance("speed_below", "threshold", "threshold", "m/s", 1.0, None),)
    TUNE = (Setting("speed_below", "threshold"), Setting("speed_below", "min_duration"))

    def detect(self, run: Run) -> list[Any]:
        return detect_speed_below(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.speed_below(run.signals, run.config)

    def key_figures(self, feature) -> list[str]:
        g = feature.get
        return [f"max speed {g('max_speed'):.3f} m/s below threshold {sig(g('threshold'))} m/s"]

    def measure(self, feature, view: View) -> Measure:
        return speed_series(view, lines={"threshold": float(feature.get("threshold"))})
