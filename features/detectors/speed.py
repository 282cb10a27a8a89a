"""Speed features: ``speed_below``, ``constant_speed``, ``accelerating`` / ``decelerating``.

All read the adaptively smoothed speed (``features.detectors.signals``). "Moving" is
``speed >= v_rest``.

speed_below: runs of ``v_rest <= speed < threshold`` at valid samples; flicker at either threshold
shorter than a quarter of the smoothing window is bridged; runs of at least ``min_duration`` are
reported with their ``max_speed``. Score: geometric mean of the speed margin (``threshold -
max_speed`` in units of the speed noise) and the duration margin.

accelerating / decelerating: maximal runs where the speed rises (falls), i.e. ``d|v|/dt`` is
positive (negative) beyond a noise floor, bridged over flicker. A run is reported when it lasts
at least ``min_duration`` and its mean rate ``|speed(end) - speed(start)| / duration`` is at least
``min_acceleration``. The noise floor is ``NOISE_SIGMAS`` times the noise of ``d|v|/dt`` after
smoothing, capped at half of ``min_acceleration`` so that a true ramp is never cut in pieces.
"""

from __future__ import annotations

import numpy as np

from features.config import DetectionConfig
from features.detectors.common import close_gaps, margin_score, runs
from features.detectors.signals import Signals
from features.io import Feature

NOISE_SIGMAS = 2.0  # [1]
FLOOR_MIN = 0.01  # [1] of min_acceleration: a plateau's numerical ripple is not a rise


def detect_speed_below(s: Signals, config: DetectionConfig) -> list[Feature]:
    sb = config.speed_below
    v_rest = config.motion.v_rest
    mask = (s.speed >= v_rest) & (s.speed < sb.threshold) & s.valid & ~s.oscillating
    mask = close_gaps(mask, max(1, int(0.25 * s.window_v / s.dt))) & s.valid
    out = []
    for a, b in zip(*runs(mask), strict=True):
        duration = s.t[b - 1] - s.t[a]
        if duration < sb.min_duration - 0.5 * s.dt:
            continue
        vmax = float(s.speed[a:b].max())
        s_v = margin_score(sb.threshold - vmax, 0.0, max(s.speed_noise, 0.02 * sb.threshold))
        s_t = margin_score(duration, sb.min_duration, max(s.window_v, 0.1))
        out.append(
            Feature(
                id="",
                kind="speed_below",
                t_start=float(s.t[a]),
                t_end=float(s.t[b - 1]),
                score=float(np.sqrt(s_v * s_t)),
                fields={
                    "threshold": float(sb.threshold),
                    "max_speed": vmax,
                    "mean_speed": float(s.speed[a:b].mean()),
                },
            )
        )
    return out


def speed_rate_noise(s: Signals) -> float:
    """Noise of d|v|/dt after smoothing [m/s^2] (SG second-derivative gain)."""
    from scipy.signal import savgol_coeffs

    n = int(round(s.window_v / s.dt)) | 1
    n = max(n, 5)
    c = savgol_coeffs(n, 2, deriv=2, delta=s.dt)
    return float(s.sigma_p * np.linalg.norm(c))


def detect_acceleration(s: Signals, config: DetectionConfig) -> list[Feature]:
    ac = config.acceleration
    floor = min(NOISE_SIGMAS * speed_rate_noise(s), 0.5 * ac.min_acceleration)
    floor = max(floor, FLOOR_MIN * ac.min_acceleration)
    bridge = max(1, int(0.25 * s.window_v / s.dt))
    out = []
    for kind, sign in (("accelerating", 1.0), ("decelerating", -1.0)):
        mask = (sign * s.speed_rate > floor) & s.valid & ~s.oscillating
        mask = close_gaps(mask, bridge) & s.valid
        for a, b in zip(*runs(mask), strict=True):
            duration = s.t[b - 1] - s.t[a]
            if duration < ac.min_duration - 0.5 * s.dt or b - a < 2:
                continue
            rate = (s.speed[b - 1] - s.speed[a]) / duration
            if sign * rate < ac.min_acceleration:
                continue
            s_a = margin_score(
                sign * rate, ac.min_acceleration, max(0.1 * ac.min_acceleration, floor)
            )
            s_t = margin_score(duration, ac.min_duration, max(0.5 * s.window_v, 0.05))
            out.append(
                Feature(
                    id="",
                    kind=kind,
                    t_start=float(s.t[a]),
                    t_end=float(s.t[b - 1]),
                    score=float(np.sqrt(s_a * s_t)),
                    fields={"acceleration": float(rate)},
                )
            )
    return out


K_BAND = 3.0  # [1] band slack in noise sigmas for constant speed


def detect_constant_speed(s: Signals, config: DetectionConfig) -> list[Feature]:
    """Left-maximal intervals where the moving speed stays within +-tolerance of its mean.

    The band is widened by ``K_BAND`` speed-noise sigmas (``features.detectors.band``); the
    search runs at most at ``BAND_RATE`` Hz, as the ground truth does.
    """
    from features.detectors.band import decimation, greedy_intervals, window_starts

    cs = config.constant_speed
    v_rest = config.motion.v_rest
    margin = config.truth.optional_margin
    step = decimation(s.dt, BAND_RATE)
    t, v = s.t[::step], s.speed[::step]
    dt = s.dt * step
    moving = (v >= v_rest) & s.valid[::step] & ~s.oscillating[::step]
    slack = K_BAND * s.speed_noise
    min_len = max(2, int(np.ceil(cs.min_duration * (1 - margin) / dt)) + 1)
    tol = cs.tolerance

    def check(block: np.ndarray) -> np.ndarray:
        seg = v[block]
        m = seg.mean(axis=1)
        return (
            moving[block].all(axis=1)
            & (seg.max(axis=1) <= (1 + tol) * m + slack)
            & (seg.min(axis=1) >= (1 - tol) * m - slack)
        )

    def ok(i: int, j: int) -> bool:
        seg = v[i : j + 1]
        m = seg.mean()
        return bool(
            moving[i : j + 1].all()
            and seg.max() <= (1 + tol) * m + slack
            and seg.min() >= (1 - tol) * m - slack
        )

    starts = window_starts(len(t), min_len, check, moving)
    out = []
    for a, b in greedy_intervals(len(t), starts, ok, min_len):
        duration = t[b] - t[a]
        if duration < cs.min_duration - 0.5 * dt:
            continue
        seg = v[a : b + 1]
        m = float(seg.mean())
        dev = float(np.max(np.abs(seg - m)) / m)
        s_b = margin_score(tol - dev, 0.0, max(slack / m, 0.02))
        s_t = margin_score(duration, cs.min_duration, max(s.window_v, 0.1))
        out.append(
            Feature(
                id="",
                kind="constant_speed",
                t_start=float(t[a]),
                t_end=float(t[b]),
                score=float(np.sqrt(s_b * s_t)),
                fields={"speed": m, "tolerance": float(tol), "max_deviation": dev},
            )
        )
    return out


BAND_RATE = 60.0  # [Hz] the band searches run at most at this rate
