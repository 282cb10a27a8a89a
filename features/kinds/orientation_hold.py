"""``orientation_hold``: the whole orientation stays within ``tolerance`` of its mean while the
object travels at least ``min_travel`` ("keep it level"); a detail of a longer axis hold it
lies in."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.orientation_hold import detect_orientation_hold
from tacit.features.kind import FeatureKind, Run, Setting, Tolerance, sig, vec
from tacit.features.measure import Measure, View

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class OrientationHoldConfig:
    """How still a held orientation is, how long, over how much travel."""

    tolerance: float = defaults.ORIENTATION_TOLERANCE  # [rad] angle to the mean orientation
    min_duration: float = 2.0  # [s]
    min_travel: float = 0.05  # [m] the object must travel at least this far meanwhile


class OrientationHold(FeatureKind):
    kind = "orientation_hold"
    ORDER = 100
    SCHEMA = {
        "required": ["orientation", "tolerance"],
        "properties": {
            "orientation": {"$ref": "#/$defs/quaternion"},
            "tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }
    PARENTS = ("axis_hold",)
    LONGER = True  # the upright carry held the whole orientation for a while
    COLOR = "#7f7f7f"
    SUMMARY = ("max_angle", "rad")
    SETTINGS = OrientationHoldConfig
    TOLERANCES = (Tolerance("orientation_hold", "tolerance", "tolerance", "deg", _DEG, None),)
    TUNE = (
        Setting("orientation_hold", "tolerance", high=80 * _DEG),
        Setting("orientation_hold", "min_duration"),
        Setting("orientation_hold", "min_travel"),
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_orientation_hold(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.orientation_hold(truth.decimated(run), run.config)

    def key_figures(self, feature) -> list[str]:
        tolerance = sig(math.degrees(feature.get("tolerance")))
        return [f"orientation {vec(feature.get('orientation'), 3)} within {tolerance} deg"]

    def measure(self, feature, view: View) -> Measure:
        """The angle [deg] to the held orientation, with the tolerance."""
        quat = np.asarray(feature.get("orientation"), float)
        rot = Rotation.from_quat(view.signals.quat[view.sel]) * Rotation.from_quat(quat).inv()
        lines = {"tolerance": math.degrees(feature.get("tolerance"))}
        angle = np.degrees(rot.magnitude())
        return Measure("angle to the held orientation", "deg", view.t, angle, lines)
