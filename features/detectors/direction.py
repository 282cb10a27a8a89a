"""Constant direction: the moving object's velocity direction stays within ``tolerance`` of the
interval's mean direction.

Left-maximal greedy intervals (``features.detectors.band``) on the unit velocity of the smoothed
motion. The direction of a velocity measured with per-axis noise ``sigma_v`` is uncertain by about
``sigma_v / speed`` rad, so each sample's allowed angle is ``tolerance + K_ANGLE sigma_v / speed``:
slow samples near the start and end of a move, whose direction the tracker cannot resolve, do not
break the interval, while fast samples are held to the definition. As for constant speed, at
most ``OUTLIERS`` of the samples may exceed that, none by more than ``K_HARD`` sigmas, and inside
an interval "moving" has a noise hysteresis (``common.moving_mask``) while its ends are on the
plain ``v_rest`` threshold.
"""

from __future__ import annotations

import math

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.detectors.band import decimation, greedy_intervals
from tacit.features.detectors.common import margin_score, moving_mask
from tacit.features.detectors.signals import Signals
from tacit.features.detectors.speed import BAND_RATE
from tacit.features.feature import Feature

K_ANGLE = 1.0  # [1] angle slack in noise sigmas (unbiased band edges)
K_HARD = 3.0  # [1] no sample may leave the band by more than this many noise sigmas ...
OUTLIERS = 0.02  # [1] ... and at most this share of samples by more than K_ANGLE sigmas


def detect_constant_direction(s: Signals, config: DetectionConfig) -> list[Feature]:
    cd = config.constant_direction
    v_rest = config.motion.v_rest
    margin = config.truth.optional_margin
    step = decimation(s.dt, BAND_RATE)
    t, vel, speed = s.t[::step], s.velocity_b[::step], s.speed_b[::step]
    dt = s.dt * step
    usable = s.valid[::step] & ~s.oscillating[::step]
    # inside an interval "moving" has a noise hysteresis (a slow line's dips below v_rest do not
    # cut it); its ends are on the plain threshold (where a short move starts and stops decides
    # its length)
    moving = moving_mask(s.speed, v_rest, s.speed_noise)[::step] & usable
    core = (s.speed >= v_rest)[::step] & usable
    unit = vel / np.maximum(speed, 1e-12)[:, None]
    sigma_angle = s.speed_noise_b / np.maximum(speed, 1e-12)
    cos_allowed = np.cos(np.minimum(cd.tolerance + K_ANGLE * sigma_angle, np.pi))
    cos_hard = np.cos(np.minimum(cd.tolerance + K_HARD * sigma_angle, np.pi))
    min_len = max(2, int(np.ceil(cd.min_duration * (1 - margin) / dt)) + 1)

    bad = np.concatenate([[0], np.cumsum(~moving)])
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(unit, axis=0)])

    def check(block: np.ndarray) -> np.ndarray:
        a, b = block[:, 0], block[:, -1] + 1
        m = csum[b] - csum[a]
        norm = np.maximum(np.linalg.norm(m, axis=-1), 1e-12)
        cos = np.einsum("klj,kj->kl", unit[block], m / norm[:, None])
        soft = (cos < cos_allowed[block]).sum(axis=1) <= OUTLIERS * block.shape[1]
        return (bad[b] == bad[a]) & (cos >= cos_hard[block]).all(axis=1) & soft

    def ok(i: int, j: int) -> bool:
        if bad[j + 1] != bad[i]:
            return False
        m = csum[j + 1] - csum[i]
        norm = math.sqrt(m @ m)
        if norm <= 1e-12:
            return False
        cos = unit[i : j + 1] @ m
        return bool(
            np.all(cos >= cos_hard[i : j + 1] * norm)
            and (cos < cos_allowed[i : j + 1] * norm).sum() <= OUTLIERS * (j + 1 - i)
        )

    out = []
    for a, b in greedy_intervals(len(t), min_len, check, ok, core):
        b = a + int(np.flatnonzero(core[a : b + 1])[-1])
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
