"""Orientation hold: the orientation stays within ``tolerance`` of the interval's mean
orientation for ``min_duration`` while the object travels at least ``min_travel``.

Left-maximal greedy intervals (``features.detectors.band``) on the smoothed, hemisphere-continuous
quaternions: a window holds when every sample's angle to the normalised mean quaternion is within
``tolerance`` plus ``K_ANGLE`` sigmas of the smoothed orientation noise. Travel is the path
length of the smoothed position counted only while moving (speed >= ``v_rest``): summing the
speed of noise at rest would invent centimetres of travel.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.config import DetectionConfig
from tacit.features.detectors.band import decimation, greedy_intervals
from tacit.features.detectors.common import margin_score
from tacit.features.detectors.signals import Signals
from tacit.features.detectors.speed import BAND_RATE
from tacit.features.feature import Feature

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

    bad = np.concatenate([[0], np.cumsum(~valid)])
    csum = np.concatenate([np.zeros((1, 4)), np.cumsum(quat, axis=0)])

    def check(block: np.ndarray) -> np.ndarray:
        a, b = block[:, 0], block[:, -1] + 1
        m = csum[b] - csum[a]
        m /= np.linalg.norm(m, axis=-1, keepdims=True)
        cos = np.abs(np.einsum("klj,kj->kl", quat[block], m))
        return (bad[b] == bad[a]) & (cos >= cos_half).all(axis=1)

    def ok(i: int, j: int) -> bool:
        if bad[j + 1] != bad[i]:
            return False
        m = csum[j + 1] - csum[i]
        norm = math.sqrt(m @ m)
        return norm > 1e-12 and bool(np.all(np.abs(quat[i : j + 1] @ m) >= cos_half * norm))

    out = []
    for a, b in greedy_intervals(len(t), min_len, check, ok, valid):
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
