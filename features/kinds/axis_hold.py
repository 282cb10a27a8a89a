"""``axis_hold``: one object axis stays within a cone of ``tolerance`` about a world direction
while the object travels at least ``min_travel`` ("keep it upright"); always a phase."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features import truth
from tacit.features.detectors.axis_hold import detect_axis_hold
from tacit.features.kind import FeatureKind, Run, Setting, Tolerance, sig, vec
from tacit.features.measure import Measure, View, angle_deg

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class AxisHoldConfig:
    """How still a held axis is, how long, over how much travel; which is up."""

    tolerance: float = math.radians(15.0)  # [rad] cone about the interval's mean direction
    min_duration: float = 2.0  # [s]
    min_travel: float = 0.05  # [m] the object must travel at least this far meanwhile
    # world "up" [unit vector, world frame]: where the orientation is held so that every axis
    # stays in the cone, the held axis reported is the one pointing up ("keep it upright");
    # (0, 0, 0): no preference, always the axis that varies least. The contract's world is z up.
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


class AxisHold(FeatureKind):
    kind = "axis_hold"
    ORDER = 110
    SCHEMA = {
        "required": ["axis", "direction", "tolerance"],
        "properties": {
            "axis": {"$ref": "#/$defs/vector3", "description": "the held axis, unit, object frame"},
            "direction": {
                "$ref": "#/$defs/vector3",
                "description": "its mean direction, unit, world frame",
            },
            "tolerance": {"$ref": "#/$defs/nonnegative", "description": "cone half angle [rad]"},
        },
    }
    COLOR = "#393b79"
    SUMMARY = ("direction", "")
    SETTINGS = AxisHoldConfig
    TOLERANCES = (Tolerance("axis_hold", "tolerance", "cone half-angle", "deg", _DEG, None),)
    TUNE = (
        Setting("axis_hold", "tolerance", high=80 * _DEG),
        Setting("axis_hold", "min_duration"),
        Setting("axis_hold", "min_travel"),
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_axis_hold(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.axis_hold(truth.decimated(run), run.config)

    def key_figures(self, feature) -> list[str]:
        g = feature.get
        tolerance = sig(math.degrees(g("tolerance")))
        which = "upright " if g("upright") else ""
        parts = [
            f"{which}object axis {vec(g('axis'), 2)} within {tolerance} deg of "
            f"{vec(g('direction'), 2)}"
        ]
        if g("max_angle") is not None:
            parts.append(f"worst {math.degrees(g('max_angle')):.1f} deg")
        if g("travel") is not None:
            parts.append(f"travel {g('travel'):.2f} m")
        return parts

    def measure(self, feature, view: View) -> Measure:
        """The angle [deg] of the held axis to its direction, with the tolerance."""
        rot = Rotation.from_quat(view.signals.quat[view.sel])
        cos = rot.apply(np.asarray(feature.get("axis"), float))
        cos = cos @ np.asarray(feature.get("direction"), float)
        lines = {"tolerance": math.degrees(feature.get("tolerance"))}
        return Measure("angle of the held axis", "deg", view.t, angle_deg(cos), lines)
