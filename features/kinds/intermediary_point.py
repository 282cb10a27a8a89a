"""``intermediary_point``: the object rests (speed below ``v_rest``) for at least ``min_dwell``
at one place between the start and the goal ("hold it there"); always a phase."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.intermediary_point import detect_intermediary_points
from tacit.features.kind import FeatureKind, Run, Setting, vec


@dataclass(frozen=True)
class IntermediaryPointConfig:
    """What a halt is: how long the object rests, how far apart two halts lie."""

    min_dwell: float = defaults.MIN_DWELL  # [s] shortest halt that counts
    min_separation: float = defaults.MIN_SEPARATION  # [m] halts closer than this, adjacent, are one


class IntermediaryPoint(FeatureKind):
    kind = "intermediary_point"
    ORDER = 10
    RUN_ORDER = 10  # before movement, which runs between the rests
    SCHEMA = {"required": ["position"], "properties": {"position": {"$ref": "#/$defs/vector3"}}}
    COLOR = "#d62728"
    PLOT_AXIS = "linear"
    POINT = "position"
    SUMMARY = ("position", "m")
    SETTINGS = IntermediaryPointConfig
    TUNE = (
        Setting("intermediary_point", "min_dwell"),
        Setting("intermediary_point", "min_separation"),
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_intermediary_points(run.signals, run.config)

    def truth(self, run: Run) -> list[dict]:
        return truth.intermediary_points(run.signals, run.config)

    def key_figures(self, feature) -> list[str]:
        return [f"position {vec(feature.get('position'))} m"]
