"""Constant angular velocity (the paper's equations 6-8: axis constancy and rate constancy).

On the smoothed world-frame angular velocity ``omega``: a left-maximal greedy interval
(``features.detectors.band``) where every sample's rate is within ``+-rate_tolerance`` of the
interval's mean rate (plus ``K_RATE`` rate-noise sigmas) and its axis within ``axis_tolerance``
of the mean axis (plus ``K_RATE rate_noise / rate``, the axis uncertainty of a slow turn), while
turning (rate at least ``min_rate (1 - margin)(1 - rate_tolerance)``, the lowest rate a valid
interval can contain). Reported when the mean rate is at least ``min_rate`` and the interval
lasts ``min_duration``.
"""

from __future__ import annotations

import math

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.detectors.band import decimation, greedy_intervals
from tacit.features.detectors.common import margin_score
from tacit.features.detectors.signals import Signals
from tacit.features.detectors.speed import BAND_RATE
from tacit.features.feature import Feature

K_RATE = 1.0  # [1] rate and axis slack in noise sigmas (unbiased band edges)


def detect_constant_angular_velocity(s: Signals, config: DetectionConfig) -> list[Feature]:
    c = config.constant_angular_velocity
    margin = config.truth.optional_margin
    step = decimation(s.dt, BAND_RATE)
    t, omega = s.t[::step], s.omega[::step]
    dt = s.dt * step
    rate = np.linalg.norm(omega, axis=-1)
    unit = omega / np.maximum(rate, 1e-12)[:, None]
    slack = K_RATE * s.rate_noise
    turning = (rate >= c.min_rate * (1 - margin) * (1 - c.rate_tolerance)) & s.valid[::step]
    cos_allowed = np.cos(np.minimum(c.axis_tolerance + slack / np.maximum(rate, 1e-12), np.pi))
    tol = c.rate_tolerance
    min_len = max(2, int(np.ceil(c.min_duration * (1 - margin) / dt)) + 1)

    bad = np.concatenate([[0], np.cumsum(~turning)])
    csum_r = np.concatenate([[0.0], np.cumsum(rate)])
    csum_w = np.concatenate([np.zeros((1, 3)), np.cumsum(omega, axis=0)])

    def check(block: np.ndarray) -> np.ndarray:
        a, b = block[:, 0], block[:, -1] + 1
        r = rate[block]
        m = (csum_r[b] - csum_r[a]) / (b - a)
        w = csum_w[b] - csum_w[a]
        w /= np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), 1e-12)
        cos = np.einsum("klj,kj->kl", unit[block], w)
        return (
            (bad[b] == bad[a])
            & (r.max(axis=1) <= (1 + tol) * m + slack)
            & (r.min(axis=1) >= (1 - tol) * m - slack)
            & (cos >= cos_allowed[block]).all(axis=1)
        )

    def ok(i: int, j: int) -> bool:
        if bad[j + 1] != bad[i]:
            return False
        r = rate[i : j + 1]
        m = (csum_r[j + 1] - csum_r[i]) / (j + 1 - i)
        if r.max() > (1 + tol) * m + slack or r.min() < (1 - tol) * m - slack:
            return False
        w = csum_w[j + 1] - csum_w[i]
        norm = math.sqrt(w @ w)
        return norm > 1e-12 and bool(np.all(unit[i : j + 1] @ w >= cos_allowed[i : j + 1] * norm))

    out = []
    for a, b in greedy_intervals(len(t), min_len, check, ok, turning):
        duration = t[b] - t[a]
        r = rate[a : b + 1]
        m = float(r.mean())
        if duration < c.min_duration - 0.5 * dt or m < c.min_rate:
            continue
        w = omega[a : b + 1].mean(axis=0)
        axis = w / np.linalg.norm(w)
        worst = float(np.arccos(np.clip(np.min(unit[a : b + 1] @ axis), -1.0, 1.0)))
        dev = float(np.max(np.abs(r - m)) / m)
        s_r = margin_score(m, c.min_rate, max(s.rate_noise, 0.02 * c.min_rate))
        s_b = margin_score(min(tol - dev, (c.axis_tolerance - worst) / c.axis_tolerance), 0, 0.05)
        s_t = margin_score(duration, c.min_duration, max(s.window_w, 0.1))
        out.append(
            Feature(
                id="",
                kind="constant_angular_velocity",
                t_start=float(t[a]),
                t_end=float(t[b]),
                score=float((s_r * s_b * s_t) ** (1 / 3)),
                fields={"axis": axis.tolist(), "rate": m, "max_axis_angle": worst},
            )
        )
    return out
