"""``surface_proximity``: the reference point stays within ``d_max`` of a surface's plane, over
its extent, for at least ``min_duration`` ("wipe the table"); always a phase."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.surface_proximity import detect_surface_proximity
from tacit.features.kind import FeatureKind, Run, Setting
from tacit.features.measure import Measure, View


@dataclass(frozen=True)
class SurfaceProximityConfig:
    """How near a surface's plane, and for how long, is contact."""

    d_max: float = defaults.D_MAX  # [m] largest distance above the plane
    behind: float = 0.005  # [m] tolerated distance behind the plane (sensor noise)
    margin: float = 0.02  # [m] margin around the surface extent
    min_duration: float = 0.5  # [s]
    # surfaces inferred from the motion (``tacit detect --infer-surfaces``; the contract is
    # silent): the object slides within this of one plane (or 3 smoothed-noise sigmas) ...
    infer_distance: float = 0.003  # [m]
    infer_spread: float = 0.01  # [m] ... over stretches spanning this (rms) in both directions


class SurfaceProximity(FeatureKind):
    kind = "surface_proximity"
    ORDER = 20
    SCHEMA = {
        "required": ["surface", "distance"],
        "properties": {
            "surface": {"$ref": "#/$defs/surface_id"},
            "distance": {"$ref": "#/$defs/number"},
        },
    }
    COLOR = "#8c564b"
    SUMMARY = ("distance", "m")
    SETTINGS = SurfaceProximityConfig
    TUNE = tuple(
        Setting("surface_proximity", k) for k in ("d_max", "behind", "margin", "min_duration")
    )

    def detect(self, run: Run) -> list[Any]:
        return detect_surface_proximity(run.signals, run.config, run.surfaces)

    def truth(self, run: Run) -> list[dict]:
        return truth.surface_proximity(run.signals, run.surfaces, run.config)

    def key_figures(self, feature) -> list[str]:
        g = feature.get
        return [f"surface {g('surface')}, distance {1000 * g('distance'):.1f} mm"]

    def measure(self, feature, view: View) -> Measure | None:
        """The distance [mm] to the surface's plane, with ``d_max`` and the depth behind it
        (None, the speed, when the file does not hold the surface)."""
        wanted = str(feature.get("surface"))
        surface = next((s for s in view.surfaces if str(s["id"]) == wanted), None)
        if surface is None:
            return None
        normal = np.asarray(surface["normal"], float)
        normal = normal / np.linalg.norm(normal)
        dist = (view.signals.position[view.sel] - np.asarray(surface["point"], float)) @ normal
        sp = view.config.surface_proximity
        lines = {"d_max": 1000 * sp.d_max, "behind": -1000 * sp.behind}
        return Measure(f"distance to {surface['id']}", "mm", view.t, 1000 * dist, lines)
