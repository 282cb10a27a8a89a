"""Interval logic shared by the detectors, vectorised over samples.

An interval set is a pair of integer arrays ``(start, stop)`` of sample indices, half open
(``[start, stop)``), sorted and disjoint. Boolean masks over the ``N`` uniform samples are turned
into runs by run-length encoding; runs are cleaned by closing short gaps, dropping short runs and
splitting at invalid samples (long tracking gaps), all without per-sample Python loops.
"""

from __future__ import annotations

import math

import numpy as np

Runs = tuple[np.ndarray, np.ndarray]


def runs(mask: np.ndarray) -> Runs:
    """Half-open index runs ``[start, stop)`` where the boolean ``mask`` (N,) is True."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.view(np.int8), [0]]).astype(np.int8))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def to_mask(start: np.ndarray, stop: np.ndarray, n: int) -> np.ndarray:
    """Boolean mask (n,) that is True inside the runs."""
    delta = np.zeros(n + 1, dtype=np.int64)
    np.add.at(delta, np.asarray(start, dtype=np.int64), 1)
    np.add.at(delta, np.asarray(stop, dtype=np.int64), -1)
    return np.cumsum(delta[:-1]) > 0


def close_gaps(mask: np.ndarray, max_gap: int) -> np.ndarray:
    """Fill False runs of at most ``max_gap`` samples that lie between two True runs."""
    mask = np.asarray(mask, dtype=bool)
    if max_gap <= 0 or not mask.any():
        return mask.copy()
    start, stop = runs(~mask)
    inner = (start > 0) & (stop < len(mask)) & (stop - start <= max_gap)
    return mask | to_mask(start[inner], stop[inner], len(mask))


def drop_short(mask: np.ndarray, min_len: int) -> np.ndarray:
    """Remove True runs shorter than ``min_len`` samples."""
    start, stop = runs(mask)
    keep = stop - start >= min_len
    return to_mask(start[keep], stop[keep], len(mask))


def hysteresis(strong: np.ndarray, weak: np.ndarray) -> np.ndarray:
    """Runs of ``weak`` that contain at least one ``strong`` sample (``strong`` implies weak)."""
    weak = np.asarray(weak, dtype=bool) | np.asarray(strong, dtype=bool)
    start, stop = runs(weak)
    if len(start) == 0:
        return weak
    csum = np.concatenate([[0], np.cumsum(strong)])
    keep = csum[stop] - csum[start] > 0
    return to_mask(start[keep], stop[keep], len(weak))


def moving_mask(speed: np.ndarray, v_rest: float, noise: float) -> np.ndarray:
    """(N,) bool "moving" (speed >= v_rest) read with hysteresis: a run counts from where the
    speed exceeds ``v_rest - MOVING_SIGMAS noise`` if it reaches ``v_rest`` somewhere, so noise
    does not chop a slow motion just above ``v_rest`` into pieces (and never creates one)."""
    strong = speed >= v_rest
    weak = speed >= v_rest - min(MOVING_SIGMAS * noise, 0.5 * v_rest)
    return hysteresis(strong, weak)


MOVING_SIGMAS = 1.5  # [1] hysteresis of the moving mask, in speed-noise sigmas


def split_invalid(start: np.ndarray, stop: np.ndarray, valid: np.ndarray) -> Runs:
    """Cut runs at invalid samples: the pieces are the valid parts of each run."""
    mask = to_mask(start, stop, len(valid)) & np.asarray(valid, dtype=bool)
    return runs(mask)


def run_reduce(values: np.ndarray, start: np.ndarray, stop: np.ndarray, how: str) -> np.ndarray:
    """Per-run ``mean``, ``max``, ``min`` or ``sum`` of ``values`` (N,) or (N, k) (non-empty)."""
    values = np.asarray(values, dtype=float)
    if len(start) == 0:
        return np.zeros((0,) + values.shape[1:])
    if how in ("mean", "sum"):
        csum = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
        total = csum[stop] - csum[start]
        if how == "sum":
            return total
        length = (stop - start).reshape((-1,) + (1,) * (values.ndim - 1))
        return total / length
    ufunc = {"max": np.maximum, "min": np.minimum}[how]
    # reduceat over [start, stop) pairs: pad one sample so that a run may end at N
    padded = np.concatenate([values, values[-1:]], axis=0)
    idx = np.column_stack([start, stop]).ravel()
    return ufunc.reduceat(padded, idx, axis=0)[::2]


def median(x: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-D float array (NaN when it holds one), without the generic
    machinery that costs more than the partition on the short stretches detectors read. The
    middle values are averaged as ``np.mean`` sums them (from 0.0, so -0.0 comes out 0.0)."""
    n = len(x)
    half = n // 2
    if n % 2:
        part = np.partition(x, [half, n - 1])
        value = part[half] + 0.0
    else:
        part = np.partition(x, [half - 1, half, n - 1])
        value = (part[half - 1] + (0.0 + part[half])) / 2.0
    return float("nan") if np.isnan(part[-1]) else float(value)


def moving_sum(values: np.ndarray, half: int) -> np.ndarray:
    """Centred moving sum over ``2 half + 1`` samples (truncated at the ends), (N, ...)."""
    values = np.asarray(values, dtype=float)
    n = len(values)
    csum = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
    idx = np.arange(n)
    lo = np.clip(idx - half, 0, n)
    hi = np.clip(idx + half + 1, 0, n)
    return csum[hi] - csum[lo]


def merge_close(start: np.ndarray, stop: np.ndarray, max_gap: int) -> Runs:
    """Merge consecutive runs whose gap is at most ``max_gap`` samples."""
    if len(start) == 0:
        return start, stop
    new = np.concatenate([[True], start[1:] - stop[:-1] > max_gap])
    first = np.flatnonzero(new)
    last = np.concatenate([first[1:], [len(start)]]) - 1
    return start[first], stop[last]


def alternating_extrema(
    peaks: np.ndarray, valleys: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Peaks and valleys (indices into ``values`` (N,)) in time order, alternating: of each run
    of equal kind only the most extreme is kept. Returns indices and kinds (+1 peak, -1 valley).
    """
    ext = np.concatenate([peaks, valleys]).astype(np.int64)
    kind = np.concatenate([np.ones(len(peaks)), -np.ones(len(valleys))])
    order = np.argsort(ext, kind="stable")
    ext, kind = ext[order], kind[order]
    if len(ext) == 0:
        return ext, kind
    group = np.concatenate([[0], np.cumsum(kind[1:] != kind[:-1])])
    best = np.lexsort((-values[ext] * kind, group))
    first = best[np.concatenate([[True], group[best][1:] != group[best][:-1]])]
    return ext[first], kind[first]


def interval_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Time intersection over union of intervals ``a`` (n, 2) and ``b`` (m, 2) -> (n, m)."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    inter = np.clip(
        np.minimum(a[:, None, 1], b[None, :, 1]) - np.maximum(a[:, None, 0], b[None, :, 0]),
        0.0,
        None,
    )
    union = (a[:, None, 1] - a[:, None, 0]) + (b[None, :, 1] - b[None, :, 0]) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def clip01(x: np.ndarray | float) -> np.ndarray:
    """Scores live in [0, 1]."""
    return np.clip(np.nan_to_num(np.asarray(x, dtype=float), nan=0.0), 0.0, 1.0)


def margin_score(value: float, threshold: float, scale: float) -> float:
    """Confidence that ``value`` clears ``threshold``: 0.5 at the threshold, -> 1 far beyond it.

    A logistic in ``(value - threshold) / scale``; ``scale`` is the uncertainty of ``value``
    (its noise), so a feature whose defining figure is many noise sigmas past its threshold
    scores near 1.
    """
    z = (float(value) - float(threshold)) / max(float(scale), 1e-12)
    if not math.isfinite(z):
        return 1.0 if z > 0 else 0.0
    return 1.0 / (1.0 + math.exp(-min(max(z, -50.0), 50.0)))
