"""Run every feature detector on one demonstration.

``detect(traj, surfaces, config)`` preprocesses the trajectory once (``features.detectors.signals``:
glitch rejection, uniform resampling, noise estimation, adaptive smoothing), runs the detector of
each kind (docs/formats.md) on the shared signals, and returns the features sorted by start
time with stable ids ``<kind>-<k>``, each with its ``parent`` (``features.nesting``: the phase
it is a detail of, decided after detection; no feature is dropped for being a detail).
The detectors are the kinds' (``features.kinds``), run in their ``RUN_ORDER``: shaking first
(its intervals are masked for the detectors that read the smoothed speed: a shake smoothed to a
slow wobble is not a halt), the halts before the movements between them.
Surfaces are first turned to face the demonstration (``perception.surfaces.face_demo``: the
side the object moves on is a surface's free side, so a tilted table, a wall or a board seen
from behind are ordinary surfaces); callers that write the surfaces out (``tacit detect``) turn
them the same way first.
``parameters(config, signals)`` is what the features file records: the configuration and the
adapted quantities (noise, windows, voxel grid).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from tacit.core.trajectory import Trajectory
from tacit.features.config import DetectionConfig
from tacit.features.detectors.intermediary_point import grid_parameters
from tacit.features.detectors.signals import Signals, prepare
from tacit.features.detectors.surface_inference import infer_surfaces as infer_planes
from tacit.features.feature import Feature
from tacit.features.io import assign_ids
from tacit.features.kind import Run, names, run_order
from tacit.features.nesting import nest
from tacit.perception.surfaces import face_demo


def detect_signals(
    s: Signals, surfaces: Sequence[Any] | None = None, config: DetectionConfig | None = None
) -> list[Feature]:
    """All kinds on prepared signals; features sorted, with ids."""
    config = config or DetectionConfig()
    run = Run(signals=s, config=config, surfaces=face_demo(surfaces or (), s.position[s.valid]))
    for kind in run_order():  # every kind's detector (features.kinds), those another reads first
        run.found[kind.kind] = kind.detect(run)
    found = [f for features in run.found.values() for f in features]
    # every feature by its definition; then which phase each detail belongs to
    return nest(assign_ids(found))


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


def detectors() -> dict[str, Callable[..., list[Feature]]]:
    """kind -> fn(signals, config, surfaces=()) -> list[Feature]: one kind alone, with the same
    preparation and ids as ``detect_signals`` (what ``features.approve`` re-runs after an edit)."""
    return {k: _one_kind(k) for k in names()}


def __getattr__(name: str) -> Any:
    if name == "DETECTORS":  # every registered kind's, read when asked for
        return detectors()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
