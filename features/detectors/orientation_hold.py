"""Orientation hold: the orientation stays within ``tolerance`` of the interval's mean
orientation for ``min_duration`` while the object travels at least ``min_travel``.

Left-maximal greedy intervals (``features.detectors.band``) on the smoothed, hemisphere-continuous
quaternions: a window holds when every sample's angle to the normalised mean quaternion is within
``tolerance`` plus ``K_ANGLE`` sigmas of the smoothed orientation noise. Travel is the path
length of the smoothed position counted only while moving (speed >= ``v_rest``): summing the
speed of noise at rest would invent centimetres of travel.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from features.config import DetectionConfig
from features.detectors.band import decimation, greedy_intervals, window_starts
from features.detectors.common import margin_score
from features.detectors.signals import Signals
from features.detectors.speed import BAND_RATE
from features.io import Feature

K_ANGLE = 3.0  # [1]


def detect_orientation_hold(s: Signals, config: DetectionConfig) -> list[Feature]:
    oh = config.orientation_hold
    margin = config.truth.optional_margin
    v_rest = config.motion.v_rest
    step = decimation(s.dt, BAND_RATE)
    t, quat, valid = s.t[::step], s.quat[::step], s.valid[::step]
    dt = s.dt * step
    # noise of the smoothed orientation angle: sigma_r reduced by the window, 3 axes
    sigma = s.sigma_r * np.sqrt(3.0 / max(s.window_w / s.dt, 1.0))
    cos_half = np.cos(min(oh.tolerance + K_ANGLE * sigma, np.pi) / 2.0)
    moving_speed = np.where(s.speed >= v_rest, s.speed, 0.0) * s.dt
    travel_full = np.concatenate([[0.0], np.cumsum(moving_speed)])
    travel = travel_full[np.arange(0, len(s.t), step)]
    min_len = max(2, int(np.ceil(oh.min_duration * (1 - margin) / dt)) + 1)

    def check(block: np.ndarray) -> np.ndarray:
        q = quat[block]
        m = q.sum(axis=1)
        m /= np.linalg.norm(m, axis=-1, keepdims=True)
        cos = np.abs(np.einsum("klj,kj->kl", q, m))
        return valid[block].all(axis=1) & (cos >= cos_half).all(axis=1)

    def ok(i: int, j: int) -> bool:
        if not valid[i : j + 1].all():
            return False
        q = quat[i : j + 1]
        m = q.sum(axis=0)
        m /= np.linalg.norm(m)
        return bool(np.all(np.abs(q @ m) >= cos_half))

    starts = window_starts(len(t), min_len, check, valid)
    out = []
    for a, b in greedy_intervals(len(t), starts, ok, min_len):
        duration = t[b] - t[a]
        dist = travel[b] - travel[a]
        if duration < oh.min_duration - 0.5 * dt or dist < oh.min_travel:
            continue
        q = quat[a : b + 1]
        m = q.sum(axis=0)
        m /= np.linalg.norm(m)
        worst = float(2.0 * np.arccos(np.clip(np.min(np.abs(q @ m)), 0.0, 1.0)))
        s_a = margin_score(oh.tolerance - worst, 0.0, max(sigma, np.radians(0.5)))
        s_t = margin_score(duration, oh.min_duration, max(s.window_w, 0.1))
        s_d = margin_score(dist, oh.min_travel, 0.1 * oh.min_travel)
        out.append(
            Feature(
                id="",
                kind="orientation_hold",
                t_start=float(t[a]),
                t_end=float(t[b]),
                score=float((s_a * s_t * s_d) ** (1 / 3)),
                fields={
                    "orientation": Rotation.from_quat(m).as_quat(canonical=True).tolist(),
                    "tolerance": float(oh.tolerance),
                    "max_angle": worst,
                    "travel": float(dist),
                },
            )
        )
    return out
