"""``movement``: the object moves between two rests (the start's, the goal's, a halt's or a
pause of at least ``min_dwell``) ("reach the tap"); always a phase, the one the ramps, straight
pieces and speed bands of a motion are details of."""

from __future__ import annotations

from typing import Any

from tacit.features import truth
from tacit.features.detectors.movement import detect_movement
from tacit.features.kind import FeatureKind, Run


class Movement(FeatureKind):
    kind = "movement"
    ORDER = 120
    RUN_ORDER = 20  # reads the halts (intermediary_point)
    COLOR = "#4c72b0"
    SUMMARY = ("peak_speed", "m/s")
    TUNE_GROUP = "intermediary_point"  # a movement runs between the rests those settings define

    def detect(self, run: Run) -> list[Any]:
        return detect_movement(run.signals, run.config, run.found.get("intermediary_point", ()))

    def truth(self, run: Run) -> list[dict]:
        halts = run.found.get("intermediary_point", ())
        return truth.movement(run.signals, halts, run.config)
