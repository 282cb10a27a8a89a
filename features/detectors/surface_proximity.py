"""Surface proximity: the reference point stays close to a surface, on its free side.

For each surface, per sample: the signed distance ``d = (p - point) . normal`` of the smoothed
position and whether its projection lies inside the extent grown by ``margin``. A sample is near
when ``-behind <= d <= d_max`` and inside. Noise flicker at the ``d_max`` boundary is bridged
(gaps up to a quarter of the smoothing window, or ``NOISE_SIGMAS`` position sigmas of slack on the
distance while the sample is already near: a hysteresis band); runs shorter than ``min_duration``
are dropped and runs are split at tracking gaps. ``distance`` is the interval's mean distance.

On a surface inferred from the motion (``inferred`` true, ``features.detectors.
surface_inference``) the band is ``+-`` the inference tolerance instead of ``[-behind, d_max]``:
the plane runs through the reference point's own sliding path, and that stretch is the contact.
Surfaces are taken as given: ``features.detect`` first turns them to face the demonstration.

Score: geometric mean of the distance margin (``d_max`` minus the 90th percentile distance, in
units of the smoothed position noise) and the duration margin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.detectors.common import close_gaps, hysteresis, margin_score, runs
from tacit.features.detectors.signals import Signals
from tacit.features.feature import Feature

NOISE_SIGMAS = 2.0  # [1] hysteresis band on the distance, in smoothed-position sigmas


def _inferred(surface: Any) -> bool:
    get = surface.get if isinstance(surface, dict) else lambda k, d=None: getattr(surface, k, d)
    return bool(get("inferred", False))


K_NOISE = 3.0  # [1] an inferred plane's band is at least this many smoothed noise sigmas


def inferred_tolerance(s: Signals, config: DetectionConfig) -> float:
    """[m] how close to an inferred plane the object slides: ``infer_distance``, or
    ``K_NOISE`` sigmas of the smoothed position noise when that is larger."""
    sigma_s = s.sigma_p / math.sqrt(max(s.window_v / s.dt, 1.0))
    return max(config.surface_proximity.infer_distance, K_NOISE * sigma_s)


def _band(s: Signals, config: DetectionConfig, surface: Any) -> tuple[float, float]:
    """[m] (lowest, highest) signed distance that counts as near ``surface``."""
    sp = config.surface_proximity
    if _inferred(surface):
        tol = inferred_tolerance(s, config)
        return -tol, tol
    return -sp.behind, sp.d_max


def _near(s: Signals, config: DetectionConfig, surface: Any) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool near mask (hysteresis, bridged flicker, valid) and (N,) [m] signed distance."""
    sp = config.surface_proximity
    sigma_s = s.sigma_p / np.sqrt(max(s.window_v / s.dt, 1.0))
    slack = NOISE_SIGMAS * sigma_s
    _, normal, point, axes, extent = _plane(surface)
    lo, hi = _band(s, config, surface)
    rel = s.position - point
    d = rel @ normal
    if axes is None:
        inside = np.ones(len(d), bool)
    else:
        uv = rel @ axes.T
        inside = np.all(
            (uv >= extent[:, 0] - sp.margin) & (uv <= extent[:, 1] + sp.margin), axis=-1
        )
    strong = (d >= lo) & (d <= hi) & inside & s.valid
    weak = (d >= lo - slack) & (d <= hi + slack) & inside & s.valid
    near = hysteresis(strong, weak)
    near = close_gaps(near, max(1, int(0.25 * s.window_v / s.dt))) & s.valid
    return near, d


def near_surface(s: Signals, config: DetectionConfig, surface: Any) -> np.ndarray:
    """(N,) bool: the samples the detector counts as near ``surface`` (before durations)."""
    return _near(s, config, surface)[0]


def _plane(surface: Any) -> tuple[str, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """(id, normal, point, axes or None, extent) of a Surface or a surfaces.json object."""
    get = surface.get if isinstance(surface, dict) else lambda k, d=None: getattr(surface, k, d)
    normal = np.asarray(get("normal"), float).reshape(3)
    normal = normal / np.linalg.norm(normal)
    axes = get("axes")
    extent = get("extent")
    axes = None if axes is None or extent is None else np.asarray(axes, float).reshape(2, 3)
    extent = np.zeros((2, 2)) if axes is None else np.asarray(extent, float).reshape(2, 2)
    return str(get("id")), normal, np.asarray(get("point"), float).reshape(3), axes, extent


def detect_surface_proximity(
    s: Signals, config: DetectionConfig, surfaces: Sequence[Any] = ()
) -> list[Feature]:
    sp = config.surface_proximity
    sigma_s = s.sigma_p / np.sqrt(max(s.window_v / s.dt, 1.0))
    out = []
    for surface in surfaces:
        sid = _plane(surface)[0]
        near, d = _near(s, config, surface)
        d_max = _band(s, config, surface)[1]
        start, stop = runs(near)
        for a, b in zip(start, stop, strict=True):
            duration = s.t[b - 1] - s.t[a]
            if duration < sp.min_duration - 0.5 * s.dt:
                continue
            dist = d[a:b]
            s_d = margin_score(d_max - np.percentile(dist, 90), 0.0, max(sigma_s, 1e-3))
            s_t = margin_score(duration, sp.min_duration, max(s.window_v, 0.1))
            out.append(
                Feature(
                    id="",
                    kind="surface_proximity",
                    t_start=float(s.t[a]),
                    t_end=float(s.t[b - 1]),
                    score=float(np.sqrt(s_d * s_t)),
                    fields={
                        "surface": sid,
                        "distance": float(np.mean(dist)),
                        "max_distance": float(dist.max()),
                    },
                )
            )
    return out
