"""``accelerating``: the speed rises at least at ``min_acceleration`` for at least
``min_duration``; a detail of the movement it lies in, or of the halt it leaves."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tacit.features import truth
from tacit.features.detectors.speed import detect_acceleration
from tacit.features.kind import FeatureKind, Run, Setting
from tacit.features.measure import Measure, View, inside, speed_series


@dataclass(frozen=True)
class AccelerationConfig:
    """How fast a ramp of the speed profile changes the speed, how long."""

    min_acceleration: float = 0.1  # [m/s^2] smallest mean rate of speed change
    min_duration: float = 0.3  # [s]


class Accelerating(FeatureKind):
    """The ramps of the speed profile; ``decelerating`` is the same segmentation's falls."""

    kind = "accelerating"
    ORDER = 60
    SCHEMA = {
        "required": ["acceleration"],
        "properties": {"acceleration": {"$ref": "#/$defs/number"}},
    }
    PARENTS = ("movement", "intermediary_point")
    COLOR = "#ff7f0e"
    PLOT_AXIS = "linear"
    SUMMARY = ("acceleration", "m/s^2")
    SETTINGS = AccelerationConfig
    SECTION = "acceleration"
    TUNE = (Setting("acceleration", "min_acceleration"), Setting("acceleration", "min_duration"))
    TUNE_GROUP = "acceleration"

    def detect(self, run: Run) -> list[Any]:
        # one segmentation of the speed profile gives the rises and the falls
        ramps = run.shared("acceleration", lambda: detect_acceleration(run.signals, run.config))
        return [f for f in ramps if f.kind == self.kind]

    def truth(self, run: Run) -> list[dict]:
        ramps = run.shared("acceleration", lambda: truth.acceleration(run.signals, run.config))
        return [f for f in ramps if f["kind"] == self.kind]

    def key_figures(self, feature) -> list[str]:
        return [f"acceleration {feature.get('acceleration'):+.3f} m/s^2"]

    def measure(self, feature, view: View) -> Measure:
        """The speed with the ramp of the feature's mean rate drawn over its interval."""
        within = inside(feature, view.signals.t)
        ramp = None
        if within.any():
            t0, t1 = feature["t_start"], feature["t_end"]
            y0 = float(view.signals.speed[within][0])
            ramp = ((t0, y0), (t1, y0 + float(feature.get("acceleration")) * (t1 - t0)))
        return speed_series(view, ramp=ramp)
