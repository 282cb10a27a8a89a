"""Run every feature detector on one demonstration.

``detect(traj, surfaces, config)`` preprocesses the trajectory once (``features.detectors.signals``:
glitch rejection, uniform resampling, noise estimation, adaptive smoothing), runs the detector of
each kind (docs/formats.md) on the shared signals, and returns the features sorted by start
time with stable ids ``<kind>-<k>``, each with its ``parent`` (``features.nesting``: the phase
it is a detail of, decided after detection; no feature is dropped for being a detail).
Shaking runs first: its intervals are masked for the detectors that read the smoothed speed
(a shake smoothed to a slow wobble is not a halt).
Surfaces are first turned to face the demonstration (``perception.surfaces.face_demo``: the
side the object moves on is a surface's free side, so a tilted table, a wall or a board seen
from behind are ordinary surfaces); callers that write the surfaces out (``tacit detect``) turn
them the same way first.
``parameters(config, signals)`` is what the features file records: the configuration and the
adapted quantities (noise, windows, voxel grid).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

from tacit.core.trajectory import Trajectory
from tacit.features.config import DetectionConfig
from tacit.features.detectors.angular import detect_constant_angular_velocity
from tacit.features.detectors.axis_hold import detect_axis_hold
from tacit.features.detectors.direction import detect_constant_direction
from tacit.features.detectors.intermediary_point import detect_intermediary_points, grid_parameters
from tacit.features.detectors.movement import detect_movement
from tacit.features.detectors.orientation_hold import detect_orientation_hold
from tacit.features.detectors.shaking import band_activity, detect_shaking
from tacit.features.detectors.signals import Signals, prepare
from tacit.features.detectors.speed import (
    detect_acceleration,
    detect_constant_speed,
    detect_speed_below,
)
from tacit.features.detectors.surface_inference import infer_surfaces as infer_planes
from tacit.features.detectors.surface_proximity import detect_surface_proximity
from tacit.features.io import KINDS, Feature, assign_ids
from tacit.features.nesting import nest
from tacit.perception.surfaces import face_demo


def detect_signals(
    s: Signals, surfaces: Sequence[Any] | None = None, config: DetectionConfig | None = None
) -> list[Feature]:
    """All kinds on prepared signals; features sorted, with ids."""
    config = config or DetectionConfig()
    surfaces = face_demo(surfaces or (), s.position[s.valid])
    shakes = detect_shaking(s, config)
    s = mask_shaking(s, shakes)
    band = band_activity(s, config)
    if band is not None:
        s = replace(s, band_active=band[1] > band[2])
    found: list[Feature] = list(shakes)
    halts = detect_intermediary_points(s, config)
    found += halts
    found += detect_movement(s, config, halts)
    found += detect_surface_proximity(s, config, surfaces)
    found += detect_speed_below(s, config)
    found += detect_constant_speed(s, config)
    found += detect_acceleration(s, config)
    found += detect_constant_angular_velocity(s, config)
    found += detect_constant_direction(s, config)
    found += detect_orientation_hold(s, config)
    found += detect_axis_hold(s, config)
    # every feature by its definition; then which phase each detail belongs to
    return nest(assign_ids(found))


def mask_shaking(s: Signals, shakes: Sequence[Feature]) -> Signals:
    """Mark detected shakes as oscillating: there the smoothed speed is not the true one, so no
    halt, slow motion, ramp or constant speed or direction may be read from it."""
    if not shakes:
        return s
    osc = s.oscillating.copy()
    for f in shakes:
        osc |= (s.t >= f.t_start) & (s.t <= f.t_end)
    return replace(s, oscillating=osc)


def detect(
    traj: Trajectory,
    surfaces: Sequence[Any] | None = None,
    config: DetectionConfig | None = None,
    rate: float | None = None,
    infer_surfaces: bool = False,
) -> list[Feature]:
    """Features of every kind in ``traj`` (object2world poses); ``surfaces`` as in section 2.

    ``rate`` [Hz]: resampling rate (default: the demo's median rate). ``infer_surfaces``: also
    propose contact on planes the object slides on (``surfaces_for``; to write the features
    file, call ``surfaces_for`` and ``detect_signals`` yourself, as ``tacit detect`` does).
    """
    config = config or DetectionConfig()
    s = prepare(traj, config, rate)
    return detect_signals(s, surfaces_for(s, surfaces, config, infer_surfaces), config)


def surfaces_for(
    s: Signals,
    surfaces: Sequence[Any] | None = None,
    config: DetectionConfig | None = None,
    infer: bool = False,
) -> list[Any]:
    """The surfaces detection uses: the scene's, turned to face the demonstration, then (with
    ``infer``) the planes inferred from the motion (``surface_inference``; ``inferred`` true)."""
    config = config or DetectionConfig()
    faced = face_demo(surfaces or (), s.position[s.valid])
    if infer:
        faced += infer_planes(s, config, faced)
    return faced


def _one_kind(kind: str) -> Callable[..., list[Feature]]:
    def run(
        s: Signals, config: DetectionConfig | None = None, surfaces: Sequence[Any] = ()
    ) -> list[Feature]:
        return [f for f in detect_signals(s, surfaces, config) if f.kind == kind]

    run.__name__ = f"detect_{kind}"
    run.__doc__ = (
        f"The {kind} features of prepared signals (shakes masked first, ids as in detect)."
    )
    return run


# kind -> fn(signals, config, surfaces=()) -> list[Feature]: one kind alone, with the same
# preparation and ids as ``detect_signals`` (what ``features.approve`` re-runs after an edit)
DETECTORS: dict[str, Callable[..., list[Feature]]] = {k: _one_kind(k) for k in KINDS}


def parameters(config: DetectionConfig, s: Signals | None = None) -> dict[str, Any]:
    """The configuration, plus the thresholds adapted to this demo when ``s`` is given."""
    doc: dict[str, Any] = config.to_dict()
    if s is not None:
        cell, n_min = grid_parameters(s, config)
        doc["adapted"] = {
            "rate": s.rate,  # [Hz] uniform resampling rate
            "position_noise": s.sigma_p,  # [m] per axis, estimated
            "orientation_noise": s.sigma_r,  # [rad] per axis, estimated
            "velocity_window": s.window_v,  # [s]
            "angular_window": s.window_w,  # [s]
            "speed_noise": s.speed_noise,  # [m/s] per axis after smoothing
            "rate_noise": s.rate_noise,  # [rad/s] per axis after smoothing
            "voxel_size": cell,  # [m]
            "voxel_count": n_min,  # [samples] per 3x3x3 block
        }
    return doc
