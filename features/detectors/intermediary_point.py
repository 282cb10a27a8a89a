"""Intermediary points: halts of the object's position between the start and the goal.

As in the paper, positions are binned into a voxel grid, but the cell size and the count threshold
are derived rather than hand-set (the paper's 100 points per 5 cm voxel only suited one rate and
one dwell length):

- cell size ``c = max(v_rest * min_dwell, 6 sigma_s)``: during a halt of ``min_dwell`` the
  position drifts at most ``v_rest * min_dwell`` (speed below ``v_rest``), and the smoothed
  positions scatter by ``sigma_s`` (the tracker noise reduced by the smoothing);
- count threshold ``n_min = 0.8 * min_dwell * rate`` valid samples in the 3 x 3 x 3 block of cells
  around a sample's cell (a "dense" sample). Any ``min_dwell`` of a halt stays within one cell
  of its first sample, so every halt is dense whatever the rate; the factor 0.8 leaves room for
  short dropouts. A pass at speed ``v`` leaves only about ``3 c rate / v`` samples in a block.

The grid proposes, the speed decides and refines in time:

1. rest samples: smoothed speed below ``v_rest``, valid, not oscillating (a shake's smoothed
   speed is not its true speed: neither a detected shake nor energy in the shaking band above
   the noise); dips shorter than a quarter of the smoothing window are bridged;
2. rest pieces shorter than ``min_dwell / 4`` (a shake's reversals, speed noise) neither count
   nor merge; a piece beginning within the filter's edge region of the first valid sample is the
   start rest, one ending there at the end the goal rest: neither is reported;
3. pieces adjacent in time are merged while the mean position of the merged span so far and of
   the next piece are closer than ``min_separation`` and the gap between them is shorter than
   ``min_dwell`` (a halt split by a tracking gap or a nudge is one halt);
4. a merged halt lasting ``min_dwell`` that contains dense samples is an intermediary point; its
   start and end are where the smoothed speed crosses ``v_rest``, its position the mean over it.

This is the ground truth's rule (``features.truth``) read on the smoothed signals. Score: the
geometric mean of a duration margin (how far the halt exceeds ``min_dwell``, in units of the
smoothing window) and a speed margin (``v_rest`` minus the halt's median speed, in units of the
speed noise).
"""

from __future__ import annotations

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.detectors.common import close_gaps, margin_score, runs, to_mask
from tacit.features.detectors.signals import Signals
from tacit.features.feature import Feature

DENSE_FRACTION = 0.8  # [1] of min_dwell * rate samples per 3x3x3 block
PIECE = 0.25  # [1] of min_dwell: shorter rests are not halts


def voxel_density(position: np.ndarray, valid: np.ndarray, cell: float) -> np.ndarray:
    """Valid samples in the 3x3x3 block of cells around each sample's cell, (N,) int."""
    key3 = np.floor(position / cell).astype(np.int64)
    lo = key3.min(axis=0) - 1
    span = key3.max(axis=0) - lo + 2
    idx = key3 - lo
    flat = (idx[:, 0] * span[1] + idx[:, 1]) * span[2] + idx[:, 2]
    cells, counts = np.unique(flat[valid], return_counts=True)
    total = np.zeros(len(position), dtype=np.int64)
    if len(cells) == 0:
        return total
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                nb = flat + (dx * span[1] + dy) * span[2] + dz
                j = np.clip(np.searchsorted(cells, nb), 0, len(cells) - 1)
                total += np.where(cells[j] == nb, counts[j], 0)
    return total


def grid_parameters(s: Signals, config: DetectionConfig) -> tuple[float, int]:
    """Cell size [m] and count threshold [samples] derived from rate, dwell and noise."""
    ip = config.intermediary_point
    sigma_s = s.sigma_p / np.sqrt(max(s.window_v / s.dt, 1.0))
    cell = max(config.motion.v_rest * ip.min_dwell, 6.0 * sigma_s, 1e-3)
    n_min = max(2, int(DENSE_FRACTION * ip.min_dwell * s.rate))
    return cell, n_min


def detect_intermediary_points(s: Signals, config: DetectionConfig) -> list[Feature]:
    ip = config.intermediary_point
    v_rest = config.motion.v_rest
    cell, n_min = grid_parameters(s, config)
    dense = voxel_density(s.position, s.valid, cell) >= n_min
    bridge = max(1, int(0.25 * s.window_v / s.dt))
    rest = (s.speed < v_rest) & s.valid & ~s.oscillating
    if s.band_active is not None:
        rest &= ~s.band_active  # swinging in the shaking band, however the smoothing reads it
    rest = close_gaps(rest, bridge) & s.valid
    # pieces shorter than a quarter of min_dwell (a shake's reversals, speed noise) neither
    # count nor merge
    start, stop = runs(rest)
    keep = (s.t[stop - 1] - s.t[start]) >= PIECE * ip.min_dwell
    start, stop = start[keep], stop[keep]
    if len(start) == 0:
        return []
    valid_idx = np.flatnonzero(s.valid)  # not empty: rest samples are valid
    # the start and the goal rests are not intermediary points (a rest that begins within the
    # filter's edge region of the first valid sample is the start rest; likewise the goal)
    edge = int(round(0.5 * s.window_v / s.dt)) + bridge
    inner = (start > valid_idx[0] + edge) & (stop - 1 < valid_idx[-1] - edge)
    start, stop = start[inner], stop[inner]
    # halts adjacent in time whose mean positions are closer than min_separation are one; the
    # running group's mean is over its whole span (one Python step per halt, not per sample)
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(s.position, axis=0)])
    groups: list[list[int]] = []
    for a, b in zip(start.tolist(), stop.tolist(), strict=True):
        if groups:
            ga, gb = groups[-1]
            prev = (csum[gb] - csum[ga]) / (gb - ga)
            here = (csum[b] - csum[a]) / (b - a)
            gap = s.t[a] - s.t[gb - 1]
            if np.linalg.norm(prev - here) < ip.min_separation and gap < ip.min_dwell:
                groups[-1][1] = b
                continue
        groups.append([a, b])
    t = s.t
    rest_mask = to_mask(start, stop, len(s.t))
    out = []
    for a, b in groups:
        duration = t[b - 1] - t[a]
        if duration < ip.min_dwell - 0.5 * s.dt or not dense[a:b].any():
            continue
        inside = np.flatnonzero(rest_mask[a:b]) + a
        position = (csum[b] - csum[a]) / (b - a)
        med_speed = float(np.median(s.speed[inside]))
        s_dur = margin_score(duration, ip.min_dwell, max(s.window_v, 0.1))
        s_speed = margin_score(v_rest - med_speed, 0.0, max(s.speed_noise, 0.1 * v_rest))
        out.append(
            Feature(
                id="",
                kind="intermediary_point",
                t_start=float(t[a]),
                t_end=float(t[b - 1]),
                score=float(np.sqrt(s_dur * s_speed)),
                fields={
                    "position": position.tolist(),
                    "median_speed": med_speed,
                    "rest_fraction": float(len(inside) / (b - a)),
                },
            )
        )
    return out
