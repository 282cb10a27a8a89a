"""Surfaces inferred from the motion alone (``tacit detect --infer-surfaces``; beyond the paper).

Kinesthetic and motion-capture users rarely have a scan of the scene, yet wiping or writing
shows the surface in the motion itself: the object slides within a few millimetres of one plane.
``infer_surfaces`` finds such planes and returns them as ordinary surfaces marked ``inferred``;
``surface_proximity`` then proposes the stretches on them, which compile to ``surface_contact``
like any other.

Method, on the smoothed positions decimated to at most ``RATE`` Hz:

1. sliding samples: moving (speed >= ``v_rest``), valid, not oscillating, and not already
   within ``d_max`` of a surface of the scene (a given surface explains them);
2. RANSAC over seeded random triples of sliding samples (``HYPOTHESES``): a plane's support is
   the number of sliding samples within the tolerance ``tol = max(infer_distance, 3 sigma_s)``
   (``sigma_s``: the smoothed position noise) that lie in runs of at least ``min_duration``
   (a stretch, not samples that cross the plane);
3. the best plane is refitted by SVD on its supporting samples (twice). A stretch counts as
   contact only when the object came to it from off the plane and left it to the same side
   (the last sample before it and the first after it that lie more than ``OFF`` from the
   plane are on one side): a polyline of free-space reaches lies in a plane too, but it is not
   approached and left like a surface. The plane is kept when its stretches span an area (the
   rms spread along the minor in-plane axis is at least ``infer_spread``: a single straight
   stroke lies in every plane through its line, so it defines none) and their support is at
   least ``MIN_RELATIVE_SUPPORT`` of the first plane's;
4. its samples are removed and the search repeats, for at most ``MAX_SURFACES`` planes.

The surface's plane passes through the reference point's sliding path (offset about 0), its
axes are the in-plane principal directions, its extent the path's bounding rectangle along them,
and its normal points to the side the approaches and lifts come from. On an inferred surface a
proximity stretch is where the object stays within ``tol`` of it (``inferred_tolerance``), not the
``d_max`` of a scanned surface: the stretch that showed the plane is the contact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tacit.features.config import DetectionConfig
from tacit.features.detectors.band import decimation
from tacit.features.detectors.common import runs, to_mask
from tacit.features.detectors.signals import Signals
from tacit.features.detectors.surface_proximity import inferred_tolerance, near_surface
from tacit.perception.surfaces import Surface

RATE = 60.0  # [Hz] inference runs at most at this rate
HYPOTHESES = 600  # [1] RANSAC triples
MAX_SURFACES = 3  # [1]
REFITS = 2  # [1] least-squares refits of the best plane
OFF = 0.01  # [m] (or 5 tolerances) off the plane: where an approach comes from
MIN_RELATIVE_SUPPORT = 0.5  # [1] of the first plane's support
SEED = 0  # fixed: the same demo gives the same surfaces


def _supported(near: np.ndarray, min_len: int) -> np.ndarray:
    """(K, N) bool: samples of ``near`` (K, N) that lie in runs of at least ``min_len``."""
    k, n = near.shape
    padded = np.zeros((k, n + 2), bool)
    padded[:, 1:-1] = near
    edges = np.diff(padded.view(np.int8), axis=1)
    starts, stops = np.nonzero(edges == 1), np.nonzero(edges == -1)
    length = stops[1] - starts[1]  # runs in row-major order: starts and stops pair up
    keep = length >= min_len
    out = np.zeros((k, n + 1), np.int64)
    np.add.at(out, (starts[0][keep], starts[1][keep]), 1)
    np.add.at(out, (stops[0][keep], stops[1][keep]), -1)
    return np.cumsum(out[:, :n], axis=1) > 0


def _fit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid (3,), principal axes (3, 3) (rows: major, minor, normal), rms spreads (3,)."""
    centroid = points.mean(axis=0)
    _, sv, vt = np.linalg.svd(points - centroid, full_matrices=False)
    return centroid, vt, sv / math.sqrt(len(points))


def infer_surfaces(
    s: Signals, config: DetectionConfig, surfaces: Sequence[Any] = ()
) -> list[Surface]:
    """Planes the object slides on, as ``Surface`` objects (ids ``inferred-<k>``, ``inferred``
    true), largest support first; empty when the motion shows none. ``surfaces``: the scene's
    own surfaces, whose stretches are not inferred again."""
    sp = config.surface_proximity
    step = decimation(s.dt, RATE)
    position = s.position[::step]
    sliding = (s.speed >= config.motion.v_rest) & s.valid & ~s.oscillating
    for surface in surfaces:
        sliding &= ~near_surface(s, config, surface)
    sliding = sliding[::step]
    dt = s.dt * step
    min_len = max(2, int(math.ceil(sp.min_duration / dt)) + 1)
    tol = inferred_tolerance(s, config)
    rng = np.random.default_rng(SEED)
    found: list[Surface] = []
    first = 0  # support [samples] of the first plane kept
    while len(found) < MAX_SURFACES and np.count_nonzero(sliding) >= min_len:
        idx = np.flatnonzero(sliding)
        triples = idx[rng.integers(0, len(idx), (HYPOTHESES, 3))]
        a, b, c = (position[triples[:, k]] for k in range(3))
        normal = np.cross(b - a, c - a)
        norm = np.linalg.norm(normal, axis=1)
        good = norm > (5.0 * tol) ** 2  # three points far enough apart, not on one line
        if not good.any():
            break
        normal = normal[good] / norm[good, None]
        offset = np.einsum("kj,kj->k", normal, a[good])
        near = (np.abs(position @ normal.T - offset).T <= tol) & sliding
        support = _supported(near, min_len)
        best = int(np.argmax(support.sum(axis=1)))
        members = support[best]
        if np.count_nonzero(members) < min_len:
            break
        side = 0
        for _ in range(REFITS + 1):
            centroid, frame, _ = _fit(position[members])
            d = (position - centroid) @ frame[2]
            near = (np.abs(d) <= tol) & sliding
            members, side = _approached(_supported(near[None], min_len)[0], d, max(OFF, 5 * tol))
            if np.count_nonzero(members) < min_len:
                break
        sliding &= ~near  # these samples lie on this plane: they cannot show another
        support = np.count_nonzero(members)
        if support < max(min_len, MIN_RELATIVE_SUPPORT * first):
            continue
        centroid, frame, spread = _fit(position[members])
        if spread[1] < sp.infer_spread:
            continue  # a line, not an area: its plane is undetermined
        first = first or support
        sid = f"inferred-{len(found)}"
        found.append(_surface(sid, position[members], centroid, frame, side))
    return found


def _approached(members: np.ndarray, d: np.ndarray, off: float) -> tuple[np.ndarray, int]:
    """The runs of ``members`` (N,) that are entered from and left to one side of the plane
    (signed distances ``d`` (N,) [m], beyond ``off``), and that side (+1, -1; 0: none)."""
    far = np.flatnonzero(np.abs(d) > off)
    start, stop = runs(members)
    if len(far) == 0 or len(start) == 0:
        return np.zeros_like(members), 0
    before = np.searchsorted(far, start) - 1  # last far sample before each run
    after = np.searchsorted(far, stop)  # first far sample after it
    ok = (before >= 0) & (after < len(far))
    side_in = np.sign(d[far[np.clip(before, 0, len(far) - 1)]])
    side_out = np.sign(d[far[np.clip(after, 0, len(far) - 1)]])
    ok &= side_in == side_out
    if not ok.any():
        return np.zeros_like(members), 0
    weight = (stop - start)[ok] * side_in[ok]
    return to_mask(start[ok], stop[ok], len(members)), int(np.sign(weight.sum()) or 1)


def _surface(
    sid: str, path: np.ndarray, centroid: np.ndarray, frame: np.ndarray, side: int
) -> Surface:
    """The plane through ``path`` (M, 3), its normal to ``side`` of ``frame[2]``."""
    u, n = frame[0], frame[2] * (1.0 if side >= 0 else -1.0)
    v = np.cross(n, u)
    uv = (path - centroid) @ np.stack([u, v]).T
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    point = centroid + 0.5 * (lo[0] + hi[0]) * u + 0.5 * (lo[1] + hi[1]) * v
    half = 0.5 * (hi - lo)
    extent = np.stack([-half, half], axis=1)
    return Surface(sid, n, point, np.stack([u, v]), extent, len(path), inferred=True)
