"""The arm as spheres: a set per collision shape, covering its convex hull, cached on disk.

For the optimiser the arm is a union of spheres (as cuRobo's sphere sets): each part's convex
hull (``collision.arm.Part``) is covered by spheres centred inside it, each of radius its
centre's depth inside the hull plus ``excess``. Such a sphere exceeds the hull by at most
``excess`` anywhere (it lies inside the hull grown by ``excess``: the hull is convex), and the
greedy cover adds spheres, largest count of uncovered surface samples first, until every sample
of the hull's surface (its vertices and ``surface_samples`` points on its faces) is inside one.
Candidate centres are a grid inside the hull at ``spacing`` of its smallest extent.

The gripper's parts and the carried object, which come near the surfaces they touch, get a
finer set (``fine_excess``); the others at most ``max_spheres`` each, the last of which grow to
cover what the greedy spheres left (their excess is then larger than ``excess``: measured by
:func:`sphere_excess`). Fitting takes seconds per arm; the sets are cached in
``$XDG_CACHE_HOME/tacit/spheres`` (``~/.cache`` without it; ``TACIT_CACHE=off`` disables)
under a digest of the hulls and the settings, so a changed mesh or setting is fitted afresh.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

from tacit.core.fileio import cache_folder
from tacit.reconstruction.collision.arm import Part

VERSION = 1


@dataclass(frozen=True)
class SphereSettings:
    excess: float = 0.01  # [m] how far a greedy sphere may exceed its hull
    max_spheres: int = 40  # [1] per part; the last ones grow to cover what is left
    # the gripper and the carried object come near the surfaces they touch: finer sets
    fine_excess: float = 0.003  # [m]
    fine_max_spheres: int = 150  # [1]
    surface_samples: int = 600  # [1] points on a hull's faces that must be covered
    grid: int = 8  # [1] candidate centres per smallest extent of the hull
    seed: int = 0


def fit_spheres(hull: np.ndarray, settings: SphereSettings | None = None) -> np.ndarray:
    """Spheres (S, 4) ``[x, y, z, r]`` [m] covering the convex hull of ``hull`` (M, 3)."""
    settings = settings or SphereSettings()
    hull = np.asarray(hull, float)
    ch = ConvexHull(hull)
    planes = ch.equations  # n . x + b <= 0 inside
    rng = np.random.default_rng(settings.seed)
    tri = hull[ch.simplices]  # (F, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face = rng.choice(len(tri), settings.surface_samples, p=area / area.sum())
    a, b = rng.random((2, settings.surface_samples, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    surface = tri[face, 0] + a * (tri[face, 1] - tri[face, 0]) + b * (tri[face, 2] - tri[face, 0])
    surface = np.concatenate([hull[ch.vertices], surface])
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    step = max(float((hi - lo).min()) / settings.grid, 1e-3)
    axes = [np.arange(lo[i] + step / 2, hi[i], step) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    depth = -(grid @ planes[:, :3].T + planes[:, 3]).max(axis=1)
    keep = depth > 0
    centres, radius = grid[keep], depth[keep] + settings.excess
    if len(centres) == 0:  # a hull thinner than the grid: one sphere about its centre
        centre = 0.5 * (lo + hi)
        return np.r_[centre, np.linalg.norm(hull - centre, axis=1).max()][None]
    d2 = ((centres[:, None, :] - surface[None]) ** 2).sum(-1)  # (C, M)
    covers = d2 <= radius[:, None] ** 2
    uncovered = np.ones(len(surface), bool)
    chosen: list[int] = []
    while uncovered.any() and len(chosen) < settings.max_spheres:
        count = (covers & uncovered).sum(axis=1)
        best = int(np.argmax(count))
        if count[best] == 0:
            break
        chosen.append(best)
        uncovered &= ~covers[best]
    if not chosen:
        chosen = [int(np.argmax(depth[keep]))]
    out = np.c_[centres[chosen], radius[chosen]]
    if uncovered.any():  # what the greedy spheres left: each sample grows the nearest sphere
        dist = np.sqrt(d2[chosen][:, uncovered])  # (S, m)
        grow = dist - out[:, 3:4]
        owner = np.argmin(grow, axis=0)
        for s in range(len(out)):
            mine = owner == s
            if mine.any():
                out[s, 3] = max(out[s, 3], float(dist[s, mine].max()) + 1e-6)
    return out


def cache_dir() -> Path | None:
    """Where the sphere sets are kept; None when ``TACIT_CACHE=off``."""
    return cache_folder("spheres")


def part_spheres(parts: list[Part], settings: SphereSettings | None = None) -> list[np.ndarray]:
    """Every part's spheres (S_i, 4) in its geometry frame, from the cache when there."""
    settings = settings or SphereSettings()
    digest = hashlib.sha1(repr((VERSION, settings)).encode())
    for p in parts:
        digest.update(np.round(p.hull, 9).tobytes())
    folder = cache_dir()
    path = None if folder is None else folder / f"{digest.hexdigest()[:20]}.npz"
    if path is not None and path.is_file():
        try:
            with np.load(path) as data:
                return [data[f"part{i}"] for i in range(len(parts))]
        except (OSError, KeyError, ValueError):
            pass  # a broken cache file is fitted afresh
    out = [fit_spheres(p.hull, _settings_of(p, settings)) for p in parts]
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez(tmp, **{f"part{i}": s for i, s in enumerate(out)})
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only cache costs a refit next time, nothing else
    return out


def _settings_of(part: Part, settings: SphereSettings) -> SphereSettings:
    from dataclasses import replace

    if part.role in ("gripper", "object"):
        return replace(settings, excess=settings.fine_excess, max_spheres=settings.fine_max_spheres)
    return settings


def sphere_excess(hull: np.ndarray, spheres: np.ndarray, directions: int = 200) -> float:
    """How far [m] the spheres reach beyond the hull at most (sampled on each sphere: the
    largest face-plane distance, a lower bound of the true excess that is exact in front of a
    face)."""
    planes = ConvexHull(np.asarray(hull, float)).equations
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(directions, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    points = (spheres[:, None, :3] + spheres[:, None, 3:] * dirs[None]).reshape(-1, 3)
    return float(max((points @ planes[:, :3].T + planes[:, 3]).max(), 0.0))
