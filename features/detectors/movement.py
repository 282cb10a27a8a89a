"""Movement: the object moves from one rest to the next (docs/formats.md).

A demonstration is a chain of movements between rests, as the paper segments it at its
intermediary points. The rests are: the start's rest (from the first valid sample while the
object is still), the goal's rest (to the last), every detected halt (``intermediary_point``,
found by its own detector) and every pause below ``v_rest`` lasting at least ``min_dwell`` (a
pause at a place the voxel grid does not call a halt, or one merged away). A movement is a
maximal stretch between two rests that holds at least one moving sample, unless it shifts the
object less than ``min_separation`` in less than ``min_dwell`` (a tremor between two rests, as two
such rests would be one halt); it has no fields and no
constraint: it is the phase the oracle sees first ("reach the tap"), whose ramps and straight
pieces are its details (``features.nesting``).

Samples where the smoothed speed is not the true one (a shake the smoothing erased, or
oscillation in the shaking band) count as moving, as do tracking gaps (the object was not seen
to rest). Dips of still samples shorter than a quarter of the velocity window are bridged, as
the halt detector bridges them. ``peak_speed`` [m/s] is reported as a figure. Score: the
smaller margin of the faster bounding rest's speed below ``v_rest`` and of the movement's peak
speed above it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.detectors.common import close_gaps, margin_score, runs
from tacit.features.detectors.signals import Signals
from tacit.features.feature import Feature


def rest_mask(s: Signals, config: DetectionConfig, halts: Sequence[Feature]) -> np.ndarray:
    """(N,) bool: the samples of a rest (start, goal, halt or pause of at least min_dwell)."""
    v_rest, min_dwell = config.motion.v_rest, config.intermediary_point.min_dwell
    still = (s.speed < v_rest) & s.valid & ~s.oscillating
    if s.band_active is not None:
        still &= ~s.band_active
    bridge = max(1, int(0.25 * s.window_v / s.dt))
    still = close_gaps(still, bridge) & s.valid & ~s.oscillating
    start, stop = runs(still)
    valid_idx = np.flatnonzero(s.valid)
    rest = np.zeros(len(s.t), bool)
    if len(valid_idx) == 0:
        return rest
    first, last = valid_idx[0], valid_idx[-1]
    # a still run that begins within the filter's edge region of the first valid sample is the
    # start's rest (the smoothing's edge may read a still object as moving); likewise the goal
    edge = int(round(0.5 * s.window_v / s.dt)) + bridge
    for a, b in zip(start.tolist(), stop.tolist(), strict=True):
        if a <= first + edge:
            a = first
        if b - 1 >= last - edge:
            b = last + 1
        long_enough = s.t[b - 1] - s.t[a] >= min_dwell - 0.5 * s.dt
        if long_enough or a == first or b - 1 == last:  # a pause, the start or the goal
            rest[a:b] = True
    for h in halts:
        rest |= (s.t >= h.t_start) & (s.t <= h.t_end)
    return rest


def detect_movement(
    s: Signals, config: DetectionConfig, halts: Sequence[Feature] = ()
) -> list[Feature]:
    """Movements between the rests of ``s`` (``halts``: the detected intermediary points)."""
    v_rest = config.motion.v_rest
    rest = rest_mask(s, config, halts)
    valid_idx = np.flatnonzero(s.valid)
    if len(valid_idx) == 0:
        return []
    span = np.zeros(len(s.t), bool)
    span[valid_idx[0] : valid_idx[-1] + 1] = True
    start, stop = runs(span & ~rest)
    moving = (s.speed >= v_rest) | s.oscillating | ~s.valid
    ip = config.intermediary_point
    out = []
    for a, b in zip(start.tolist(), stop.tolist(), strict=True):
        if not moving[a:b].any() or b - a < 2:
            continue
        shift = float(np.linalg.norm(s.position[b - 1] - s.position[a]))
        if shift < ip.min_separation and s.t[b - 1] - s.t[a] < ip.min_dwell:
            continue  # a tremor between two rests, not a movement (see the module docstring)
        peak = float(s.speed[a:b].max())
        ends = [s.speed[i] for i in (a - 1, b) if 0 <= i < len(s.t) and rest[i]]
        noise = max(s.speed_noise, 0.1 * v_rest)
        score = margin_score(peak, v_rest, noise)
        if ends:
            score = min(score, margin_score(v_rest - max(ends), 0.0, noise))
        out.append(
            Feature(
                id="",
                kind="movement",
                t_start=float(s.t[a]),
                t_end=float(s.t[b - 1]),
                score=float(score),
                fields={"peak_speed": peak},
            )
        )
    return out
