"""``constant_direction``: the velocity keeps within ``tolerance`` of one direction for at least
``min_duration`` ("move straight"); a detail of the movement it lies in."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.direction import detect_constant_direction
from tacit.features.kind import FeatureKind, Run, Setting, Tolerance, vec
from tacit.features.measure import Measure, View, angle_deg

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class ConstantDirectionConfig:
    """How straight a constant direction is, and for how long."""

    tolerance: float = defaults.DIRECTION_TOLERANCE  # [rad] angle to the mean direction
    min_duration: float = 0.6  # [s]


class ConstantDirection(FeatureKind):
    kind = "constant_direction"
    ORDER = 80
    SCHEMA = {
        "required": ["direction"],
        "properties": {"direction": {"$ref": "#/$defs/vector3"}},
    }
    PARENTS = ("movement",)
    COLOR = "#17becf"
    SUMMARY = ("direction", "")
    SETTINGS = ConstantDirectionConfig
    TOLERANCES = (
        Tolerance("constant_direction", "tolerance", "tolerance", "deg", _DEG, "tolerance"),
    )
    TUNE = (
        Setting("constant_direction", "tolerance", high=80 * _DEG),
        Setting("constant_direction", "min_duration"),
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_constant_direction(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.constant_direction(truth.decimated(run), run.config)

    def key_figures(self, feature) -> list[str]:
        return [f"direction {vec(feature.get('direction'), 2)}"]

    def measure(self, feature, view: View) -> Measure:
        """The velocity's angle [deg] to the feature's direction, with the tolerance."""
        v = view.signals.velocity[view.sel]
        unit = v / np.maximum(np.linalg.norm(v, axis=1), 1e-12)[:, None]
        tol = feature.get("tolerance") or view.config.constant_direction.tolerance
        angle = angle_deg(unit @ np.asarray(feature.get("direction"), float))
        lines = {"tolerance": math.degrees(tol)}
        return Measure("velocity's angle to the direction", "deg", view.t, angle, lines)
