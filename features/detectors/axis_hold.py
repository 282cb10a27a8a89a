"""Axis hold ("keep it upright"): one object axis stays within ``tolerance`` of the interval's mean
world direction for ``min_duration`` while the object travels ``min_travel``; rotation about that
axis is free.

Which axis. Over an interval with rotation matrices ``R_k`` (object2world), ``M = mean R_k``.
The world directions ``R_k a`` of an object axis ``a`` average to ``M a``, whose length is about
one minus half their mean squared angle to the mean direction: the axis that varies least is
the unit ``a`` maximising ``|M a|``, the top right-singular vector of ``M`` (any axis of the
object, not only its x, y or z), and its direction is ``M a / |M a|``.

Upright first. Where the orientation itself is held (every axis inside the cone) the motion
cannot tell which axis is held: a cup carried still holds all three, and the least-varying one
is whichever the hand happened to wobble least about. A person keeps it *upright*. So a first
pass finds the holds of the object axis that points up on average, ``a = M^T up / |M^T up|``
(``axis_hold.up``, the world's up, +z by default; it is also the axis that varies least whenever
the hand turns about the vertical), and a second pass the holds of the least-varying axis in the
time no upright hold covers (a pen at a slant turned about itself; the tilt axis of a pour).
With ``up = (0, 0, 0)`` only the second pass runs. ``upright`` in the feature says which.

Segmentation as for the other band criteria: left-maximal greedy intervals
(``features.detectors.band``) on the smoothed rotations, decimated to at most ``RATE``; a
window holds when every sample's axis lies within ``tolerance`` plus ``K_ANGLE`` sigmas of the
smoothed orientation noise of the mean direction. Pieces that follow each other without a gap
(a phase the hand wavered in) are segmented again longest first, as the ground truth is.
Travel as for ``orientation_hold``: the path length while moving. Score: geometric mean of the
angle, duration and travel margins. An orientation hold inside a longer axis hold is reported
as well, as that hold's detail (``features.nesting``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.config import DetectionConfig
from tacit.features.detectors.band import chains, decimation, greedy_intervals, longest_intervals
from tacit.features.detectors.common import margin_score
from tacit.features.detectors.signals import Signals
from tacit.features.feature import Feature

K_ANGLE = 3.0  # [1] noise slack of the cone, in smoothed orientation-noise sigmas
RATE = 20.0  # [Hz] the searches run at most at this rate (holds last 2 s; the rotations are
# smoothed over at least 0.1 s)
CHAIN_RATE = 10.0  # [Hz] grid of the longest-first search in chains of pieces
MANY_SAMPLES = 400_000  # [1] samples one block of batched interval checks holds at most


def mean_axes(mean_rotation: np.ndarray, up: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Held axes (k, 3) (object frame) and their mean directions (k, 3) (world) of the mean
    rotation matrices ``mean_rotation`` (k, 3, 3): the axis pointing up on average when ``up``
    (3,) is given, else the axis that varies least (the top right-singular vector)."""
    if up is not None:
        axis = np.einsum("kji,j->ki", mean_rotation, up)  # M^T up
    else:
        axis = np.linalg.svd(mean_rotation)[2][:, 0, :]
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    direction = np.einsum("kij,kj->ki", mean_rotation, axis)
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
    return axis, direction


def hold_test(
    rot: np.ndarray, cos_allowed: float, up: np.ndarray | None
) -> tuple[
    Callable[[np.ndarray], np.ndarray],
    Callable[[int, int], bool],
    Callable[[np.ndarray, np.ndarray], np.ndarray],
]:
    """The criterion on windows (``check``: index blocks (k, L) -> (k,) bool), on one
    interval (``ok(i, j)``, inclusive) and on arrays of intervals (``ok_many(i, j)``: (k,)
    starts and ends -> (k,) bool) for rotation matrices ``rot`` (N, 3, 3)."""
    csum = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(rot, axis=0)])
    flat = np.ascontiguousarray(rot.reshape(-1, 9))

    def check(block: np.ndarray) -> np.ndarray:
        a, b = block[:, 0], block[:, -1] + 1
        axis, direction = mean_axes((csum[b] - csum[a]) / (b - a)[:, None, None], up)
        cos = np.einsum("klij,kj,ki->kl", rot[block], axis, direction)
        return (cos >= cos_allowed).all(axis=1)

    def ok(i: int, j: int) -> bool:  # one interval: plain 3x3 algebra, no batching overhead
        mean = (csum[j + 1] - csum[i]) / (j + 1 - i)
        if up is not None:
            axis = up @ mean  # M^T up
        else:
            axis = np.linalg.svd(mean)[2][0]
        axis = axis / max(math.sqrt(axis @ axis), 1e-12)
        direction = mean @ axis
        direction = direction / max(math.sqrt(direction @ direction), 1e-12)
        return bool(np.all((rot[i : j + 1] @ axis) @ direction >= cos_allowed))

    def ok_many(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """``ok`` of every interval [i_k, j_k], in blocks of at most ``MANY_SAMPLES``."""
        i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
        out = np.empty(len(i), bool)
        lengths = j - i + 1
        k = 0
        while k < len(i):
            stop = k + max(1, int(np.searchsorted(np.cumsum(lengths[k:]), MANY_SAMPLES)))
            out[k:stop] = _ok_block(i[k:stop], j[k:stop])
            k = stop
        return out

    def _ok_block(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        axis, direction = mean_axes((csum[j + 1] - csum[i]) / (j + 1 - i)[:, None, None], up)
        lengths = j - i + 1
        offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        owner = np.repeat(np.arange(len(i)), lengths)
        samples = np.arange(int(lengths.sum())) - offsets[owner] + i[owner]
        # direction . (R axis) = <R, direction axis^T>, as one product of flat rows
        weights = (direction[:, :, None] * axis[:, None, :]).reshape(-1, 9)
        cos = np.einsum("kn,kn->k", flat[samples], weights[owner])
        return np.minimum.reduceat(cos, offsets) >= cos_allowed

    return check, ok, ok_many


def detect_axis_hold(s: Signals, config: DetectionConfig) -> list[Feature]:
    ah = config.axis_hold
    margin = config.truth.optional_margin
    v_rest = config.motion.v_rest
    step = decimation(s.dt, RATE)
    t, valid = s.t[::step], s.valid[::step]
    rot = Rotation.from_quat(s.quat[::step]).as_matrix()
    dt = s.dt * step
    sigma = s.sigma_r * np.sqrt(3.0 / max(s.window_w / s.dt, 1.0))
    cos_allowed = math.cos(min(ah.tolerance + K_ANGLE * sigma, math.pi))
    moving_speed = np.where(s.speed >= v_rest, s.speed, 0.0) * s.dt
    travel = np.concatenate([[0.0], np.cumsum(moving_speed)])[np.arange(0, len(s.t), step)]
    min_len = max(2, int(np.ceil(ah.min_duration * (1 - margin) / dt)) + 1)
    up = np.asarray(ah.up, float)
    passes = [up / np.linalg.norm(up), None] if np.linalg.norm(up) > 0 else [None]
    free = valid.copy()  # samples no hold of an earlier pass covers
    out = []
    for prefer in passes:
        bad = np.concatenate([[0], np.cumsum(~free)])
        check, ok, ok_many = hold_test(rot, cos_allowed, prefer)

        def check_free(block: np.ndarray, check=check, bad=bad) -> np.ndarray:
            return (bad[block[:, -1] + 1] == bad[block[:, 0]]) & check(block)

        def ok_free(i: int, j: int, ok=ok, bad=bad) -> bool:
            return bad[j + 1] == bad[i] and ok(i, j)

        def ok_free_many(i: np.ndarray, j: np.ndarray, ok_many=ok_many, bad=bad) -> np.ndarray:
            out = bad[j + 1] == bad[i]
            out[out] = ok_many(i[out], j[out])
            return out

        found = []
        pieces = _longest_in_chains(
            greedy_intervals(len(t), min_len, check_free, ok_free, free),
            ok_free,
            ok_free_many,
            dt,
            min_len,
        )
        for a, b in pieces:
            duration = t[b] - t[a]
            dist = travel[b] - travel[a]
            if duration < ah.min_duration - 0.5 * dt or dist < ah.min_travel:
                continue
            found.append((a, b))
            axis, direction = mean_axes(rot[a : b + 1].mean(axis=0)[None], prefer)
            axis, direction = axis[0], direction[0]
            cos = np.clip(rot[a : b + 1] @ axis @ direction, -1.0, 1.0)
            worst = float(np.arccos(cos.min()))
            s_a = margin_score(ah.tolerance - worst, 0.0, max(sigma, math.radians(1.0)))
            s_t = margin_score(duration, ah.min_duration, max(s.window_w, 0.1))
            s_d = margin_score(dist, ah.min_travel, 0.1 * ah.min_travel)
            out.append(
                Feature(
                    id="",
                    kind="axis_hold",
                    t_start=float(t[a]),
                    t_end=float(t[b]),
                    score=float((s_a * s_t * s_d) ** (1 / 3)),
                    fields={
                        "axis": axis.tolist(),
                        "direction": direction.tolist(),
                        "tolerance": float(ah.tolerance),
                        "max_angle": worst,
                        "travel": float(dist),
                        "upright": prefer is not None,
                    },
                )
            )
        for a, b in found:
            free[a : b + 1] = False
    return out


def _longest_in_chains(
    pieces: list[tuple[int, int]],
    ok: Callable[[int, int], bool],
    ok_many: Callable[[np.ndarray, np.ndarray], np.ndarray],
    dt: float,
    min_len: int,
) -> list[tuple[int, int]]:
    """Pieces that follow each other without a gap are one held phase cut where the hand
    wavered: they are segmented again longest first (``band.longest_intervals`` on a
    ``CHAIN_RATE`` grid of starts and ends, the criterion on every sample), so that the piece a
    person would name, the longest hold, is whole rather than the remainder of an earlier one."""
    step = decimation(dt, CHAIN_RATE)
    out: list[tuple[int, int]] = []
    for chain in chains(pieces):
        if len(chain) < 2:
            out.append(pieces[chain[0]])
            continue
        lo, hi = pieces[chain[0]][0], pieces[chain[-1]][1]
        grid = np.arange(lo, hi + 1, step)
        if grid[-1] != hi:
            grid = np.append(grid, hi)
        coarse = longest_intervals(
            len(grid),
            lambda i, j, grid=grid: ok(int(grid[i]), int(grid[j])),
            max(2, int(math.ceil(min_len / step))),
            np.ones(len(grid), bool),
            lambda i, j, grid=grid: ok_many(grid[i], grid[j]),
        )
        out += [(int(grid[i]), int(grid[j])) for i, j in coarse] or [pieces[k] for k in chain]
    return sorted(out)
