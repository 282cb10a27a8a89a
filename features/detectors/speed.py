"""Speed features: ``speed_below``, ``constant_speed``, ``accelerating`` / ``decelerating``.

All read the adaptively smoothed speed (``features.detectors.signals``). "Moving" is
``speed >= v_rest``, read with a noise hysteresis (``common.moving_mask``).

speed_below: runs of moving with ``speed < threshold`` at valid samples outside shakes; flicker
shorter than a quarter of the smoothing window is bridged; runs of at least
``min_duration`` are reported with their ``max_speed`` (from the less noisy band-window
speed). Score: geometric mean of the speed margin (``threshold - max_speed`` in units of the
speed noise) and the duration margin.

accelerating / decelerating: the speed profile is segmented at its significant extrema (see
``detect_acceleration``); each rise (fall) between them is reported when it lasts at least
``min_duration`` and its mean rate ``|speed(end) - speed(start)| / duration`` is at least
``min_acceleration``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tacit.core.signal import find_peaks
from tacit.features.config import DetectionConfig
from tacit.features.detectors.common import (
    alternating_extrema,
    close_gaps,
    margin_score,
    median,
    moving_mask,
    runs,
)
from tacit.features.detectors.signals import Signals
from tacit.features.feature import Feature

K_PROMINENCE = 6.0  # [1] speed extrema must stand out by this many speed-noise sigmas
K_EDGE = 2.5  # [1] rise/fall edges: this many speed-noise sigmas from the extreme values
MAX_BAD = 0.25  # [1] largest share of gap / oscillation samples in a rise or fall
PAD = 2.0  # [1] edge extension in eps / mean slope (a smooth onset takes ~2x the linear)
EDGE_FRACTION = 0.002  # [1] ... and at least this fraction of the swing (exact data)


def detect_speed_below(s: Signals, config: DetectionConfig) -> list[Feature]:
    sb = config.speed_below
    v_rest = config.motion.v_rest
    moving = moving_mask(s.speed, v_rest, s.speed_noise)
    mask = moving & (s.speed < sb.threshold) & s.valid & ~s.oscillating
    mask = close_gaps(mask, max(1, int(0.25 * s.window_v / s.dt))) & s.valid
    out = []
    for a, b in zip(*runs(mask), strict=True):
        duration = s.t[b - 1] - s.t[a]
        if duration < sb.min_duration - 0.5 * s.dt:
            continue
        vmax = float(s.speed_b[a:b].max())  # the band window: less noise in the maximum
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
                    "mean_speed": float(s.speed_b[a:b].mean()),
                },
            )
        )
    return out


def speed_extrema(
    v: np.ndarray,
    prominence: float,
    joinable: Callable[[int, int], bool] | None = None,
    resolved: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Significant extrema of a speed profile (N,): indices and kinds (+1 max, -1 min).

    ``find_peaks`` (``core.signal``: SciPy's rule) with ``prominence`` on ``v`` and ``-v`` finds
    the peaks and valleys that stand out of the noise; of each run of equal kind only the most
    extreme is kept, so maxima and minima alternate. The ends of the profile are added as the
    opposite kind of their neighbour. With ``joinable``, shallow valleys are then removed
    (``movement_extrema``).
    """
    peaks = find_peaks(np.concatenate([[-np.inf], v, [-np.inf]]), prominence=prominence)
    valleys = find_peaks(np.concatenate([[-np.inf], -v, [-np.inf]]), prominence=prominence)
    ext, kind = alternating_extrema(peaks - 1, valleys - 1, v)
    if joinable is None:
        return ext, kind
    return movement_extrema(ext, kind, v, joinable, resolved)


DIP = 0.5  # [1] a valley must fall below (1 - DIP) of its lower neighbouring peak to count


def movement_extrema(
    ext: np.ndarray,
    kind: np.ndarray,
    v: np.ndarray,
    joinable: Callable[[int, int], bool],
    resolved: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Alternating extrema (``ext`` indices into ``v`` (N,), ``kind`` +1 peak / -1 valley)
    without the valleys that do not end a movement.

    A human reach is a chain of overlapping sub-movements whose speed dips between them; a person
    names one speed-up and one slow-down for it. An inner valley that stays above ``1 - DIP`` of
    the lower of its two neighbouring peaks (the speed does not even halve) is removed with that
    lower peak, so that the rise (or fall) on either side becomes one, when that union still
    is a rise (fall) by the definition: ``joinable(e0, e1)`` for the extrema indices it would
    span (mean rate and duration). Shallowest first; the extrema still alternate. A valley less
    than ``resolved`` samples (a smoothing window) from either peak is not judged: smoothing
    fills a short rest between two quick moves, which then only looks shallow. On the
    generator's motions every valley between primitives is a rest, which always counts.
    """
    ext, kind = [int(e) for e in ext], [float(k) for k in kind]
    kept: set[int] = set()  # valleys whose union was refused
    while True:
        best, best_depth = -1, DIP
        for k in range(1, len(ext) - 1):  # one Python step per extremum, not per sample
            if kind[k] > 0 or ext[k] in kept:
                continue
            if min(ext[k] - ext[k - 1], ext[k + 1] - ext[k]) < resolved:
                continue
            lower = min(v[ext[k - 1]], v[ext[k + 1]])
            depth = (lower - v[ext[k]]) / max(lower, 1e-12)
            if depth < best_depth:
                best, best_depth = k, depth
        if best < 0:
            return np.asarray(ext, dtype=np.int64), np.asarray(kind, dtype=float)
        drop = best - 1 if v[ext[best - 1]] < v[ext[best + 1]] else best + 1
        # the ramp that would result spans from the extremum before the pair to the one after
        lo, hi = min(best, drop) - 1, max(best, drop) + 1
        if lo < 0 or hi >= len(ext) or not joinable(ext[lo], ext[hi]):
            kept.add(ext[best])
            continue
        for k in sorted((best, drop), reverse=True):
            del ext[k], kind[k]


def detect_acceleration(s: Signals, config: DetectionConfig) -> list[Feature]:
    """Rises and falls of the speed between its significant extrema (a change-point
    segmentation of the speed profile, robust to the noise of the pointwise derivative).

    Between a significant minimum and the next maximum the speed rises. The rise starts where
    the speed last leaves its low level (plus ``eps = K_EDGE`` speed-noise sigmas) and ends
    where it first reaches its high level (minus ``eps``); a level is the extreme, or, when the
    speed lingers within ``eps`` of it (a noisy plateau or rest, whose extreme is wherever the
    noise peaked), the median of that stretch. Edges are interpolated between samples and
    extended by ``PAD`` times the time the mean slope takes to cover ``eps`` (a smooth onset
    hides about twice the linear estimate below the noise).
    The prominence that makes an extremum significant is ``max(K_PROMINENCE sigma_v,
    0.5 min_acceleration min_duration)``: smaller swings cannot be a valid interval anyway; a
    valley that does not end a movement is dropped when the rise (fall) across it still is one
    (``movement_extrema``).
    Intervals more than ``MAX_BAD`` inside oscillation (a shake), tracking gaps or the filter's
    edge regions (half a window at each end of the demo, where the speed is extrapolated) are
    dropped.
    """
    ac = config.acceleration
    sigma = max(s.speed_noise, 1e-6)
    prominence = max(K_PROMINENCE * sigma, 0.5 * ac.min_acceleration * ac.min_duration)
    unreliable = ~s.valid | s.oscillating
    edge = int(round(0.5 * s.window_v / s.dt))  # the filter's edge region fits fewer samples
    unreliable[:edge] = unreliable[len(s.speed) - edge :] = True
    bad = np.concatenate([[0], np.cumsum(unreliable)])

    def ramp(e0: int, e1: int) -> tuple[float, float, float] | None:
        return _ramp(s, e0, e1, v[e1] > v[e0], sigma, bad)

    def joinable(e0: int, e1: int) -> bool:
        r = ramp(e0, e1)
        return r is not None and _valid_ramp(r, ac, s.dt)

    v = s.speed
    ext, kind = speed_extrema(v, prominence, joinable, s.samples(0.5 * s.window_v))
    out = []
    for e0, e1, k0 in zip(ext[:-1], ext[1:], kind[:-1], strict=True):
        rising = k0 < 0
        r = _ramp(s, e0, e1, rising, sigma, bad)
        if r is None or not _valid_ramp(r, ac, s.dt):
            continue
        t0, t1, rate = r
        duration = t1 - t0
        s_a = margin_score(rate, ac.min_acceleration, max(0.1 * ac.min_acceleration, sigma / 0.3))
        s_t = margin_score(duration, ac.min_duration, max(0.5 * s.window_v, 0.05))
        out.append(
            Feature(
                id="",
                kind="accelerating" if rising else "decelerating",
                t_start=float(t0),
                t_end=float(t1),
                score=float(np.sqrt(s_a * s_t)),
                fields={"acceleration": float(rate if rising else -rate)},
            )
        )
    return out


def _valid_ramp(r: tuple[float, float, float], ac, dt: float) -> bool:
    t0, t1, rate = r
    return t1 - t0 >= ac.min_duration - 0.5 * dt and rate >= ac.min_acceleration


def _ramp(
    s: Signals, e0: int, e1: int, rising: bool, sigma: float, bad: np.ndarray
) -> tuple[float, float, float] | None:
    """(t_start [s], t_end [s], mean rate [m/s^2]) of the rise (fall) between the extrema at
    samples ``e0`` and ``e1``, or None when it is too small or unreliable (see
    ``detect_acceleration``)."""
    v = s.speed
    seg = v[e0 : e1 + 1] if rising else -v[e0 : e1 + 1]
    lo, hi = seg[0], seg[-1]
    eps = max(K_EDGE * sigma, EDGE_FRACTION * (hi - lo))
    if hi - lo < 2.0 * eps + 1e-12:
        return None
    # the extremes are wherever the noise peaked: on a plateau or rest (a long stretch within
    # eps of the extreme) the level is the stretch's median
    ia = int(np.flatnonzero(seg <= lo + eps)[-1])
    ib = int(np.flatnonzero(seg >= hi - eps)[0])
    lo_level = min(median(seg[: ia + 1]), lo + eps)
    hi_level = max(median(seg[ib:]), hi - eps)
    a = e0 + int(np.flatnonzero(seg <= lo_level + eps)[-1])
    b = e0 + int(np.flatnonzero(seg >= hi_level - eps)[0])
    if b <= a or bad[b + 1] - bad[a] > MAX_BAD * (b + 1 - a):
        return None
    # sub-sample edges: where the speed crosses the edge levels between samples
    ia, ib = a - e0, b - e0
    fa = np.clip((lo + eps - seg[ia]) / max(seg[ia + 1] - seg[ia], 1e-12), 0.0, 1.0)
    fb = np.clip((hi - eps - seg[ib - 1]) / max(seg[ib] - seg[ib - 1], 1e-12), 0.0, 1.0)
    ta, tb = s.t[a] + fa * s.dt, s.t[b - 1] + fb * s.dt
    slope = (hi - lo - 2.0 * eps) / max(tb - ta, 1e-9)
    pad = PAD * eps / max(slope, 1e-9)
    t0 = max(s.t[0], ta - pad)
    t1 = min(s.t[-1], tb + pad)
    return float(t0), float(t1), float((hi - lo) / (t1 - t0))


K_BAND = 1.0  # [1] band slack in noise sigmas for constant speed (unbiased band edges)
K_HARD = 3.0  # [1] no sample may leave the band by more than this many noise sigmas ...
OUTLIERS = 0.02  # [1] ... and at most this share of samples by more than K_BAND sigmas


def detect_constant_speed(s: Signals, config: DetectionConfig) -> list[Feature]:
    """Left-maximal intervals where the moving speed stays within +-tolerance of its mean.

    The band is widened by ``K_BAND`` speed-noise sigmas (``features.detectors.band``), and a
    robust reading of "stays within": at most ``OUTLIERS`` of the samples may leave it, none by
    more than ``K_HARD`` sigmas (slow motion, where the 15 % band is only a few noise sigmas
    wide, is not cut by single noise peaks). The search runs at most at ``BAND_RATE`` Hz.
    """
    from tacit.features.detectors.band import decimation, greedy_intervals, interval_samples

    cs = config.constant_speed
    v_rest = config.motion.v_rest
    margin = config.truth.optional_margin
    step = decimation(s.dt, BAND_RATE)
    t, v = s.t[::step], s.speed_b[::step]
    dt = s.dt * step
    moving = moving_mask(s.speed, v_rest, s.speed_noise)[::step]
    moving &= s.valid[::step] & ~s.oscillating[::step]
    slack = K_BAND * s.speed_noise_b
    min_len = max(2, int(np.ceil(cs.min_duration * (1 - margin) / dt)) + 1)
    tol = cs.tolerance

    bad = np.concatenate([[0], np.cumsum(~moving)])
    csum = np.concatenate([[0.0], np.cumsum(v)])

    hard = (K_HARD - K_BAND) * s.speed_noise_b

    def check(block: np.ndarray) -> np.ndarray:
        seg = v[block]
        a, b = block[:, 0], block[:, -1] + 1
        m = ((csum[b] - csum[a]) / (b - a))[:, None]
        # excess beyond the soft band (noise slack), per sample
        excess = np.maximum(seg - ((1 + tol) * m + slack), ((1 - tol) * m - slack) - seg)
        return (
            (bad[b] == bad[a])
            & (excess.max(axis=1) <= hard)
            & ((excess > 0).sum(axis=1) <= OUTLIERS * block.shape[1])
        )

    def ok(i: int, j: int) -> bool:  # check on one interval, on its slice
        a, b = i, j + 1
        if bad[b] != bad[a]:
            return False
        m = (csum[b] - csum[a]) / (b - a)
        seg = v[a:b]
        excess = np.maximum(seg - ((1 + tol) * m + slack), ((1 - tol) * m - slack) - seg)
        return bool(excess.max() <= hard and (excess > 0).sum() <= OUTLIERS * (b - a))

    def ok_many(i: np.ndarray, j: np.ndarray) -> np.ndarray:  # ok of every [i_k, j_k]
        a, b = i, j + 1
        samples, offsets = interval_samples(i, j)
        m = np.repeat((csum[b] - csum[a]) / (b - a), b - a)
        seg = v[samples]
        excess = np.maximum(seg - ((1 + tol) * m + slack), ((1 - tol) * m - slack) - seg)
        return (
            (bad[b] == bad[a])
            & (np.maximum.reduceat(excess, offsets) <= hard)
            & (np.add.reduceat((excess > 0).astype(np.int64), offsets) <= OUTLIERS * (b - a))
        )

    out = []
    for a, b in greedy_intervals(len(t), min_len, check, ok, moving, ok_many):
        duration = t[b] - t[a]
        if duration < cs.min_duration - 0.5 * dt:
            continue
        seg = v[a : b + 1]
        m = float(seg.mean())
        dev = float(np.max(np.abs(seg - m)) / m)
        s_b = margin_score(tol - dev, 0.0, max(slack / m, 0.02))
        s_t = margin_score(duration, cs.min_duration, max(s.window_b, 0.1))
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
