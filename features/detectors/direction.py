"""Constant direction: the moving object's velocity direction stays within ``tolerance`` of the
interval's mean direction.

Left-maximal greedy intervals (``features.detectors.band``) on the unit velocity of the smoothed
motion. The direction of a velocity measured with per-axis noise ``sigma_v`` is uncertain by about
``sigma_v / speed`` rad, so each sample's allowed angle is ``tolerance + K_ANGLE sigma_v / speed``:
slow samples near the start and end of a move, whose direction the tracker cannot resolve, do not
break the interval, while fast samples are held to the definition.
"""

from __future__ import annotations

import math

import numpy as np

from features.config import DetectionConfig
from features.detectors.band import decimation, greedy_intervals
from features.detectors.common import margin_score
from features.detectors.signals import Signals
from features.detectors.speed import BAND_RATE
from features.io import Feature

K_ANGLE = 1.0  # [1] angle slack in noise sigmas (unbiased band edges)


def detect_constant_direction(s: Signals, config: DetectionConfig) -> list[Feature]:
    cd = config.constant_direction
    v_rest = config.motion.v_rest
    margin = config.truth.optional_margin
    step = decimation(s.dt, BAND_RATE)
    t, vel, speed = s.t[::step], s.velocity_b[::step], s.speed_b[::step]
    dt = s.dt * step
    # plain threshold (no hysteresis): where a short move starts and stops decides its length
    moving = (s.speed >= v_rest)[::step] & s.valid[::step] & ~s.oscillating[::step]
    unit = vel / np.maximum(speed, 1e-12)[:, None]
    cos_allowed = np.cos(
        np.minimum(cd.tolerance + K_ANGLE * s.speed_noise_b / np.maximum(speed, 1e-12), np.pi)
    )
    min_len = max(2, int(np.ceil(cd.min_duration * (1 - margin) / dt)) + 1)

    bad = np.concatenate([[0], np.cumsum(~moving)])
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(unit, axis=0)])

    def check(block: np.ndarray) -> np.ndarray:
        a, b = block[:, 0], block[:, -1] + 1
        m = csum[b] - csum[a]
        norm = np.maximum(np.linalg.norm(m, axis=-1), 1e-12)
        cos = np.einsum("klj,kj->kl", unit[block], m / norm[:, None])
        return (bad[b] == bad[a]) & (cos >= cos_allowed[block]).all(axis=1)

    def ok(i: int, j: int) -> bool:
        if bad[j + 1] != bad[i]:
            return False
        m = csum[j + 1] - csum[i]
        norm = math.sqrt(m @ m)
        return norm > 1e-12 and bool(np.all(unit[i : j + 1] @ m >= cos_allowed[i : j + 1] * norm))

    out = []
    for a, b in greedy_intervals(len(t), min_len, check, ok, moving):
        duration = t[b] - t[a]
        if duration < cd.min_duration - 0.5 * dt:
            continue
        u = unit[a : b + 1]
        w = speed[a : b + 1]
        m = u.sum(axis=0)
        m /= np.linalg.norm(m)
        # worst angle among samples fast enough for their direction to be trusted
        fast = w >= np.median(w) * 0.5
        worst = float(np.arccos(np.clip(np.min(u[fast] @ m), -1.0, 1.0)))
        s_a = margin_score(cd.tolerance - worst, 0.0, max(np.radians(1.0), 1e-3))
        s_t = margin_score(duration, cd.min_duration, max(s.window_b, 0.1))
        out.append(
            Feature(
                id="",
                kind="constant_direction",
                t_start=float(t[a]),
                t_end=float(t[b]),
                score=float(np.sqrt(s_a * s_t)),
                fields={"direction": m.tolist(), "max_angle": worst},
            )
        )
    return out
