"""The IK trial of candidate bases: does the arm, standing there, reach every place and follow
the demonstrated path between them (``robots.ik.HoldIK`` along the keys)?"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tacit.reconstruction.placement.attitude import Key
from tacit.reconstruction.placement.plan import PlacementConfig, base_pose
from tacit.robots.ik import HoldIK

if TYPE_CHECKING:
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class _Trial:
    """What IK made of the keys from one base: the owner of the first place it cannot reach
    (None: every place reached), whether it followed the demonstrated path between them
    (warm-started key to key), the configuration (nq,) it started from, the configurations
    (n_keys, nq) it followed the path with, and whether that path is smooth (no jump to another
    configuration: no joint faster than its velocity limit between keys)."""

    failed: str | None
    follows: bool
    q_start: np.ndarray | None = None
    q_path: np.ndarray | None = None
    smooth: bool = True  # no joint moved between keys faster than its velocity limit allows


def _trial(
    robot: Robot, keys: list[Key], config: PlacementConfig, rng: np.random.Generator
) -> _Trial:
    """IK along the keys in time order from this robot's base. The first key from home and
    random seeds: up to ``branches`` distinct solutions, farthest from the joint limits first;
    from each, every next key warm-started from the last. The first branch that follows the
    whole path wins; if none does, each place is tried on its own (from home and random
    seeds): reachable places, the path not followed."""
    reacher = HoldIK(robot, config.ik_position, config.ik_orientation, rng)
    first = []
    for seed in reacher.seeds(2 * config.branches):
        q = reacher.solve(keys[0], seed, 300)
        if q is not None and all(np.abs(q - other).max() > 0.1 for other in first):
            first.append(q)
        if len(first) >= config.branches:
            break
    if not first:
        return _Trial(keys[0].owner if keys[0].place else _first_place(keys), False)
    first.sort(key=lambda q: -reacher.margin(q))
    times = np.array([k.t for k in keys])
    # [rad] the most each joint may change between keys: its velocity limit over the time
    # between them, and a little for keys at about the same time
    speed = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 10.0)
    allowed = np.diff(times)[:, None] * speed[None, :] + config.key_jump
    jumpy = None
    for q0 in first:
        path = [q0]
        for key in keys[1:]:
            q = reacher.solve(key, path[-1], 100)
            if q is None:
                break
            path.append(q)
        else:
            q_path = np.array(path)
            if np.all(np.abs(np.diff(q_path, axis=0)) <= allowed):
                return _Trial(None, True, q0, q_path)
            jumpy = jumpy or _Trial(None, True, q0, q_path, smooth=False)
    if jumpy is not None:
        return jumpy
    for key in keys[1:]:
        if key.place and reacher.anywhere(key) is None:
            return _Trial(key.owner, False)
    return _Trial(None, False, first[0])


def rotations_followed(
    robot: Robot, guess: np.ndarray, keys: list[Key], trial: _Trial
) -> tuple[np.ndarray, np.ndarray] | None:
    """Key times (M,) and the object's rotations (M, 3, 3) along the path the trial followed
    from ``guess`` (None when it did not follow it): what the spec holds, and where it leaves
    the rotation free the turn toward the attitude reference the arm managed."""
    if trial.q_path is None:
        return None
    placed = robot.placed(base=base_pose(*guess))
    return np.array([k.t for k in keys]), placed.object_placements(trial.q_path)[:, :3, :3]


def _first_place(keys: list[Key]) -> str:
    return next((k.owner for k in keys if k.place), keys[0].owner)


def try_by_ik(
    robot: Robot,
    keys: list[Key],
    candidates: list[np.ndarray],
    config: PlacementConfig,
    ik_seed: int,
) -> tuple[np.ndarray | None, _Trial | None, int, dict[str, int]]:
    """The first candidate from which IK reaches every place and follows the path between them
    (:func:`_trial`), else the first that reaches every place, with its trial; how many were
    tried; and per owner how often it was the first place out of reach (None: no candidate
    reaches them all)."""
    rng = np.random.default_rng(ik_seed)
    failed: dict[str, int] = {}
    reaching = following = None
    tried = 0
    for candidate in candidates[: max(1, config.candidates)]:
        tried += 1
        trial = _trial(robot.placed(base=base_pose(*candidate)), keys, config, rng)
        if trial.failed is None and trial.follows and trial.smooth:
            return candidate, trial, tried, failed
        if trial.failed is None and trial.follows:
            following = following or (candidate, trial)
        elif trial.failed is None:
            reaching = reaching or (candidate, trial)
        else:
            failed[trial.failed] = failed.get(trial.failed, 0) + 1
    chosen = following or reaching
    if chosen is None:
        return None, None, tried, failed
    return chosen[0], chosen[1], tried, failed
