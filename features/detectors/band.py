"""Maximal intervals for the band criteria: constant speed, direction, angular velocity and
orientation hold.

"A maximal interval where every sample stays within a band around the interval's own mean" has
no unique answer on a curve (an arc is covered by many overlapping 20-degree pieces), so the
segmentation is fixed as a left-maximal greedy search: the earliest start ``i`` from which the
criterion holds for ``min_len`` samples, extended as far right as it holds (gallop, then bisect),
then the search resumes after the interval's end; a piece whose union with the previous one
still holds (the criterion is not monotone in the interval: a later stretch can bring the mean
back) joins it, so one phase is one interval. (The ground truth, ``features.truth``, takes
the longest interval first instead; the start refinement below recovers it when an earliest
start only caught a ramp sample.) The scan for start points is vectorised (the criterion of
every window of ``min_len`` samples is evaluated at once on index arrays, in growing chunks);
extension costs ``O(log L)`` vectorised checks per interval (the later starts the refinement
tries gallop and bisect in lockstep, ``last_ends``, when the criterion is given on arrays of
intervals), so the whole search is ``O(N min_len)`` numpy work plus a Python step per interval,
not per sample.

The criteria themselves compare against the true motion's band widened by the noise the
smoothed signal still carries (``slack``), so that noise alone does not break a true interval.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

FIRST_CHUNK = 32  # windows evaluated in the first block of a start search (then x2 per block:
# the first passing window is often early in a block, and a larger growth evaluates more past it)
MAX_CHUNK = 2048  # bounds memory to ~MAX_CHUNK * min_len * 4 floats
REFINE_STEPS = 6  # [1] later starts tried by the start refinement


def _windows(starts: np.ndarray, min_len: int) -> np.ndarray:
    """Index array (k, min_len) of the windows beginning at ``starts``."""
    return starts[:, None] + np.arange(min_len)[None, :]


def greedy_intervals(
    n: int,
    min_len: int,
    check: Callable[[np.ndarray], np.ndarray],
    ok: Callable[[int, int], bool],
    can_start: np.ndarray,
    ok_many: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> list[tuple[int, int]]:
    """Left-maximal inclusive intervals ``[i, j]`` (see the module docstring).

    ``check(windows)`` evaluates the criterion on an index array (k, min_len) of windows and
    returns (k,) bool; ``ok(i, j)`` evaluates it on one interval. Start windows are evaluated
    lazily, in growing blocks from the current position, so the windows inside found intervals
    or where ``can_start`` is False are never evaluated. ``ok_many(i, j)``, the same criterion
    as ``ok`` on arrays of intervals ((k,) starts and ends -> (k,) bool), lets the refinement's
    starts gallop and bisect in lockstep: the same probes and ends as one ``ok`` call each.
    """
    if n < min_len:
        return []
    starts = np.flatnonzero(np.asarray(can_start, bool)[: n - min_len + 1])

    def next_start(k: int) -> int:
        """Index into ``starts`` of the first passing window at or after position k, or -1."""
        size = FIRST_CHUNK
        while k < len(starts):
            block = starts[k : k + size]
            passing = np.flatnonzero(check(_windows(block, min_len)))
            if len(passing):
                return k + int(passing[0])
            k += len(block)
            size = min(2 * size, MAX_CHUNK)
        return -1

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
    while True:
        k = next_start(k)
        if k < 0:
            break
        i = int(starts[k])
        j = extend(i)
        # start refinement: when a slightly later start (within half a window) allows a much
        # longer interval, the earliest start only caught a ramp sample at the band's edge. Not
        # needed when the interval ended because the motion itself ended (can_start False).
        if j + 1 < n and can_start[j + 1]:
            later = starts[k + 1 : int(np.searchsorted(starts, i + min_len // 2, "right"))]
            if len(later):
                later = later[check(_windows(later, min_len))]
            if len(later):
                pick = np.linspace(0, len(later) - 1, min(REFINE_STEPS, len(later))).astype(int)
                picks = later[pick]
                if ok_many is not None:
                    ends = last_ends(picks, n - 1, ok_many, min_len)
                else:
                    ends = np.array([extend(int(p)) for p in picks])
                gain = (ends - picks) - (j - i)
                best = int(np.argmax(gain))
                if gain[best] >= max(2, min_len // 4):
                    i, j = int(picks[best]), int(ends[best])
        if out and ok(out[-1][0], j):
            out[-1] = (out[-1][0], j)  # the union of adjacent pieces still holds: one interval
        else:
            out.append((i, j))
        k = int(np.searchsorted(starts, j + 1))
    return out


def decimation(dt: float, rate: float) -> int:
    """Step that brings a sample period ``dt`` [s] down to at most ``rate`` [Hz]."""
    return max(1, int(round(1.0 / (rate * dt))))


def longest_intervals(
    n: int,
    ok: Callable[[int, int], bool],
    min_len: int,
    can_start: np.ndarray,
    ok_many: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> list[tuple[int, int]]:
    """Maximal intervals [i, j] with ``ok(i, j)`` and at least ``min_len`` samples, longest first.

    For every start the last end that keeps ``ok`` is found by galloping and bisection; the
    longest such interval is taken, and the parts of the time line left and right of it are
    searched the same way, so a long hold is not cut short by an earlier, shorter one.
    ``ok_many(i, j)``, the criterion on arrays of intervals ((k,) starts and ends -> (k,) bool),
    lets every start gallop and bisect in lockstep (``last_ends``): the same probes, the same
    ends, a NumPy step per probe instead of a Python call per start and probe.
    """

    def last_end(i: int, hi: int) -> int:
        lo, step = i + min_len - 1, 1  # ok(i, lo) holds
        top = lo + step
        while top <= hi and ok(i, top):
            lo, step = top, step * 2
            top = lo + step
        top = min(top, hi + 1)
        while top - lo > 1:
            mid = (lo + top) // 2
            if ok(i, mid):
                lo = mid
            else:
                top = mid
        return lo

    ends = np.full(n, -1)
    if ok_many is not None:
        starts = np.flatnonzero(np.asarray(can_start, bool)[: max(n - min_len + 1, 0)])
        if len(starts):
            starts = starts[ok_many(starts, starts + min_len - 1)]
            ends[starts] = last_ends(starts, n - 1, ok_many, min_len)
    else:
        for i in range(n - min_len + 1):
            if can_start[i] and ok(i, i + min_len - 1):
                ends[i] = last_end(i, n - 1)

    def solve(lo: int, hi: int) -> list[tuple[int, int]]:
        best = None
        for i in range(lo, hi - min_len + 2):
            if ends[i] < 0:
                continue
            j = min(int(ends[i]), hi)
            if j < ends[i] and not ok(i, j):
                j = last_end(i, hi) if ok(i, i + min_len - 1) else -1
            if j - i + 1 >= min_len and (best is None or j - i > best[1] - best[0]):
                best = (i, j)
        if best is None:
            return []
        return solve(lo, best[0] - 1) + [best] + solve(best[1] + 1, hi)

    return solve(0, n - 1)


def last_ends(
    starts: np.ndarray,
    hi: int,
    ok_many: Callable[[np.ndarray, np.ndarray], np.ndarray],
    min_len: int,
) -> np.ndarray:
    """(k,) the last end of each start that galloping then bisection reach (``ok`` holds at
    ``start + min_len - 1``, no end beyond ``hi``): ``longest_intervals``' per-start search, all
    starts in lockstep."""
    starts = np.asarray(starts, np.int64)
    lo = starts + min_len - 1
    step = np.ones_like(lo)
    top = lo + step
    galloping = np.ones(len(starts), bool)
    while True:
        act = np.flatnonzero(galloping & (top <= hi))
        if not len(act):
            break
        good = np.asarray(ok_many(starts[act], top[act]), bool)
        g = act[good]
        lo[g] = top[g]
        step[g] *= 2
        top[g] = lo[g] + step[g]
        galloping[act[~good]] = False
    top = np.minimum(top, hi + 1)
    while True:
        act = np.flatnonzero(top - lo > 1)
        if not len(act):
            break
        mid = (lo[act] + top[act]) // 2
        good = np.asarray(ok_many(starts[act], mid), bool)
        lo[act[good]] = mid[good]
        top[act[~good]] = mid[~good]
    return lo


def interval_samples(i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the inclusive intervals ``[i_k, j_k]`` one after the other (S,), and
    where each interval's run begins in them (k,): per-interval reductions are ``reduceat``
    over those offsets."""
    lengths = np.asarray(j, np.int64) - np.asarray(i, np.int64) + 1
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    owner = np.repeat(np.arange(len(lengths)), lengths)
    return np.arange(int(lengths.sum())) - offsets[owner] + np.asarray(i, np.int64)[owner], offsets


def chains(intervals: list[tuple[int, int]], max_gap: int = 1) -> list[list[int]]:
    """Indices of the runs of ``intervals`` (inclusive, in time order) that follow each other
    with at most ``max_gap`` samples between them."""
    out: list[list[int]] = []
    for k, (i, _) in enumerate(intervals):
        if out and i - intervals[out[-1][-1]][1] <= max_gap + 1:
            out[-1].append(k)
        else:
            out.append([k])
    return out
