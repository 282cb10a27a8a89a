"""``shaking``: the object swings back and forth, at least ``min_reversals`` reversals between
``min_frequency`` and ``max_frequency`` with at least ``min_amplitude`` ("shake it"); always a
phase. Detected first: its intervals are masked for the kinds that read the smoothed speed (a
shake smoothed to a slow wobble is not a halt)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tacit.core import defaults
from tacit.features import truth
from tacit.features.detectors.shaking import band_activity, detect_shaking
from tacit.features.detectors.signals import Signals
from tacit.features.kind import FeatureKind, Run, Setting
from tacit.features.measure import Measure, View, inside

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class ShakingConfig:
    """What a shake is: its reversals, frequencies, amplitude and duration."""

    reversal_angle: float = math.radians(120.0)  # [rad] a turn sharper than this is a reversal
    min_reversals: int = 4  # [1]
    min_frequency: float = defaults.SHAKE_MIN_FREQUENCY  # [Hz]
    max_frequency: float = defaults.SHAKE_MAX_FREQUENCY  # [Hz]
    min_amplitude: float = defaults.SHAKE_MIN_AMPLITUDE  # [m]
    min_duration: float = 1.0  # [s]


class Shaking(FeatureKind):
    kind = "shaking"
    ORDER = 90
    RUN_ORDER = 0  # masks its intervals for every other kind
    SCHEMA = {
        "required": ["frequency", "amplitude"],
        "properties": {
            "frequency": {"$ref": "#/$defs/positive"},
            "amplitude": {"$ref": "#/$defs/nonnegative"},
            "axis": {"$ref": "#/$defs/vector3"},
        },
    }
    COLOR = "#e377c2"
    SUMMARY = ("frequency", "Hz")
    SETTINGS = ShakingConfig
    TUNE = (
        Setting("shaking", "reversal_angle", low=60 * _DEG, high=175 * _DEG),
        Setting("shaking", "min_reversals", low=2),
        Setting("shaking", "min_frequency"),
        Setting("shaking", "max_frequency"),
        Setting("shaking", "min_amplitude"),
        Setting("shaking", "min_duration"),
    )

    def detect(self, run: Run) -> list[Any]:
        """The shakes; the run's signals are then masked by them for the kinds after."""
        shakes = detect_shaking(run.signals, run.config)
        s = mask_shaking(run.signals, shakes)
        band = band_activity(s, run.config)
        if band is not None:
            s = replace(s, band_active=band[1] > band[2])
        run.signals = s
        return shakes

    def truth(self, run: Run) -> list[dict]:
        return truth.shaking(run.segments, run.config)

    def key_figures(self, feature) -> list[str]:
        g = feature.get
        return [f"{g('frequency'):.2f} Hz, amplitude {1000 * g('amplitude'):.1f} mm"]

    def measure(self, feature, view: View) -> Measure:
        """The position [mm] along the shake's axis about the smoothed path."""
        signals, t = view.signals, view.t
        swing = signals.position_raw[view.sel] - signals.position[view.sel]
        axis = feature.get("axis")
        if axis is None:  # the direction the raw path swings most about the smoothed one
            within = inside(feature, t)
            part = swing[within] if within.sum() >= 3 else swing
            axis = np.linalg.svd(part - part.mean(axis=0), full_matrices=False)[2][0]
        axis = np.asarray(axis, float) / np.linalg.norm(axis)
        amp = 1000 * view.config.shaking.min_amplitude
        lines = {"min amplitude": amp, "-min amplitude": -amp}
        return Measure("swing along the shake axis", "mm", t, 1000 * swing @ axis, lines)


def mask_shaking(s: Signals, shakes: Sequence[Any]) -> Signals:
    """Mark detected shakes as oscillating: there the smoothed speed is not the true one, so no
    halt, slow motion, ramp or constant speed or direction may be read from it."""
    if not shakes:
        return s
    osc = s.oscillating.copy()
    for f in shakes:
        osc |= (s.t >= f.t_start) & (s.t <= f.t_end)
    return replace(s, oscillating=osc)
