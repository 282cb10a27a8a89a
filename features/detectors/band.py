"""Maximal intervals for the band criteria: constant speed, direction, angular velocity and
orientation hold.

"A maximal interval where every sample stays within a band around the interval's own mean" has
no unique answer on a curve (an arc is covered by many overlapping 20-degree pieces), so the
segmentation is fixed as a left-maximal greedy search, the same rule the ground truth uses
(``features.truth``): the earliest start ``i`` from which the criterion holds for ``min_len``
samples, extended as far right as it holds (gallop, then bisect), then the search resumes after
the interval's end. The scan for start points is vectorised (the criterion of every window of
``min_len`` samples is evaluated at once on strided views, in chunks); extension costs
``O(log L)`` vectorised checks per interval, so the whole search is ``O(N min_len)`` numpy work
plus a Python step per interval, not per sample.

The criteria themselves compare against the true motion's band widened by the noise the
smoothed signal still carries (``slack``), so that noise alone does not break a true interval.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

CHUNK = 4096  # windows evaluated per vectorised block (bounds memory to ~CHUNK * min_len * 4)
REFINE_STEPS = 8  # [1] later starts tried by the start refinement


def window_starts(
    n: int, min_len: int, check: Callable[[np.ndarray], np.ndarray], can_start: np.ndarray
) -> np.ndarray:
    """(n,) bool: the window ``[i, i + min_len)`` satisfies the criterion and may start at i.

    ``check(windows)`` gets an index array (k, min_len) of window sample indices and returns
    (k,) bool.
    """
    ok = np.zeros(n, dtype=bool)
    if n < min_len:
        return ok
    idx = sliding_window_view(np.arange(n), min_len)
    for lo in range(0, len(idx), CHUNK):
        block = idx[lo : lo + CHUNK]
        ok[lo : lo + len(block)] = check(block)
    return ok & can_start


def greedy_intervals(
    n: int, starts_ok: np.ndarray, ok: Callable[[int, int], bool], min_len: int
) -> list[tuple[int, int]]:
    """Left-maximal inclusive intervals ``[i, j]`` (see the module docstring)."""
    candidates = np.flatnonzero(starts_ok)

    def extend(i: int) -> int:
        lo, step = i + min_len - 1, 1
        hi = lo + step
        while hi < n and ok(i, hi):
            lo, step = hi, step * 2
            hi = lo + step
        hi = min(hi, n)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(i, mid):
                lo = mid
            else:
                hi = mid
        return lo

    out: list[tuple[int, int]] = []
    k = 0
    while k < len(candidates):
        i = int(candidates[k])
        j = extend(i)
        # start refinement: when a slightly later start (within half a window) allows a much
        # longer interval, the earliest start only caught a ramp sample at the band's edge
        later = candidates[(candidates > i) & (candidates <= i + min_len // 2)]
        if len(later):
            picks = later[np.linspace(0, len(later) - 1, min(REFINE_STEPS, len(later))).astype(int)]
            ends = np.array([extend(int(p)) for p in picks])
            gain = (ends - picks) - (j - i)
            best = int(np.argmax(gain))
            if gain[best] >= max(2, min_len // 4):
                i, j = int(picks[best]), int(ends[best])
        out.append((i, j))
        k = int(np.searchsorted(candidates, j + 1))
    return out


def decimation(dt: float, rate: float) -> int:
    """Step that brings a sample period ``dt`` [s] down to at most ``rate`` [Hz]."""
    return max(1, int(round(1.0 / (rate * dt))))
