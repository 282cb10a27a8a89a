"""The IK trial of candidate bases: does the arm, standing there, reach every place and follow
the demonstrated path between them (``robots.ik.HoldIK`` along the keys), reaching the places
well inside their tolerances and keeping its links clear of the plane it stands on and of the
scene's obstacles?"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tacit.reconstruction.placement.attitude import Key
from tacit.reconstruction.placement.clearance import CLEAR, Clearance
from tacit.reconstruction.placement.plan import PlacementConfig, base_pose
from tacit.robots.ik import HoldIK

if TYPE_CHECKING:
    from tacit.reconstruction.placement.clearance import TrialWorld
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class _Trial:
    """What IK made of the keys from one base: the owner of the first place it cannot reach
    (None: every place reached), whether it followed the demonstrated path between them
    (warm-started key to key), the configuration (nq,) it started from, the configurations
    (n_keys, nq) it followed the path with, whether that path is smooth (no jump to another
    configuration: no joint faster than its velocity limit between keys), how near the edge of
    its tolerance it reached the places (``edge``: the largest share, ``HoldIK.shortfall``;
    ``inside``: within the share the optimiser aims at) and how it sits against the world
    (``clearance``)."""

    failed: str | None
    follows: bool
    q_start: np.ndarray | None = None
    q_path: np.ndarray | None = None
    smooth: bool = True  # no joint moved between keys faster than its velocity limit allows
    edge: float = 0.0  # [1] the largest share of a place's tolerance the path misses it by
    inside: bool = True  # every place reached within the share of its tolerance aimed at
    clearance: Clearance = CLEAR

    @property
    def rank(self) -> tuple:
        """Lower is better: every place reached, the path followed, smoothly, clear of the
        world, the places inside the optimiser's aim; then the shallower in the world, then the
        nearer the places."""
        return (
            self.failed is not None,
            not self.follows,
            not self.smooth,
            not self.clearance.clear,
            not self.inside,
            max(self.clearance.depth, 0.0),
            self.edge,
        )

    @property
    def good(self) -> bool:
        return not any(self.rank[:5])


def _trial(
    robot: Robot,
    keys: list[Key],
    config: PlacementConfig,
    rng: np.random.Generator,
    world: TrialWorld | None = None,
    aim: float = 1.0,
    prior: np.ndarray | None = None,
) -> _Trial:
    """IK along the keys in time order from this robot's base. The first key from home and
    random seeds (``prior`` (nq,) before them: the start of a trial from a base nearby, which
    this one improves on; its solution is tried first): up to ``branches`` distinct solutions,
    then the one clearest of ``world`` (where the wrist hangs about the object's first pose
    decides much of what the arm passes through), then the farthest from the joint limits. From
    each, every next key warm-started from the last. The first branch that follows the whole
    path smoothly, clear of ``world`` (the arm's spheres, ``TrialWorld.measure``) and reaching
    every place within ``aim`` [1] of its tolerance (the optimiser's aim: where the trial
    reaches a place only near the edge, a joint at its limit, the optimiser cannot reach inside
    it either) wins; else the best of those that follow (:attr:`_Trial.rank`). If none follows,
    each place is tried on its own (from home and random seeds): reachable places, the path not
    followed."""
    reacher = HoldIK(robot, config.ik_position, config.ik_orientation, rng)
    times = np.array([k.t for k in keys])
    first = []
    seeds = reacher.seeds(2 * config.branches)
    for seed in seeds if prior is None else [prior, *seeds]:
        q = reacher.solve(keys[0], seed, 300)
        if q is not None and all(np.abs(q - other).max() > 0.1 for other in first):
            first.append(q)
        if world is None and len(first) >= config.branches:
            break
    if not first:
        return _Trial(keys[0].owner if keys[0].place else _first_place(keys), False)
    lead = [first.pop(0)] if prior is not None and np.abs(first[0] - prior).max() < 0.5 else []
    first.sort(key=lambda q: -reacher.margin(q))
    if world is not None and first:  # the clearest of the world first, then off the limits

        def depth(q: np.ndarray) -> float:
            return max(world.measure(robot, times[:1], q[None]).depth, 0.0)

        clearest = min(range(len(first)), key=lambda i: depth(first[i]))
        first.insert(0, first.pop(clearest))
    first = (lead + first)[: config.branches]
    # [rad] the most each joint may change between keys: its velocity limit over the time
    # between them, and a little for keys at about the same time
    speed = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 10.0)
    allowed = np.diff(times)[:, None] * speed[None, :] + config.key_jump
    best = None
    for q0 in first:
        path = [q0]
        for key in keys[1:]:
            q = reacher.solve(key, path[-1], 100)
            if q is None:
                break
            path.append(q)
        else:
            q_path = np.array(path)
            smooth = bool(np.all(np.abs(np.diff(q_path, axis=0)) <= allowed))
            clearance = CLEAR if world is None else world.measure(robot, times, q_path)
            edge = max((reacher.shortfall(k, q) for k, q in zip(keys, q_path, strict=True)
                        if k.place), default=0.0)  # fmt: skip
            trial = _Trial(None, True, q0, q_path, smooth, edge, edge <= aim, clearance)
            if trial.good:
                return trial
            if best is None or trial.rank < best.rank:
                best = trial
    if best is not None:
        return best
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
    world: TrialWorld | None = None,
    lower: Callable[[np.ndarray, float], np.ndarray | None] | None = None,
    aim: float = 1.0,
) -> tuple[np.ndarray | None, _Trial | None, int, dict[str, int]]:
    """The first candidate whose trial (:func:`_trial`, ``world`` and ``aim`` its own) is good
    (every place reached within ``aim`` of its tolerance, the path followed smoothly, clear of
    ``world``), else the best trial of any (:attr:`_Trial.rank`), with its candidate; how many
    were tried; and per owner how often it was the first place out of reach (None: no
    candidate reaches them all).

    ``lower(candidate, by)``: where the base stands on a guessed level (no surface known), the
    candidate standing ``by`` [m] lower, or None where the rule forbids it (a place out of
    reach from there). A trial that follows the path but passes through the plane the base
    stands on is then tried again from the base lowered by that depth (and ``lower_step``),
    starting from the configuration the trial started from, at most ``lower_rounds`` times, as
    long as that trial ranks better: the table the demonstration was on lay under the hand that
    held the object, not at the object's own height."""
    rng = np.random.default_rng(ik_seed)
    failed: dict[str, int] = {}
    best = None
    tried = 0
    for candidate in candidates[: max(1, config.candidates)]:
        tried += 1
        trial = _trial(robot.placed(base=base_pose(*candidate)), keys, config, rng, world, aim)
        for _ in range(config.lower_rounds if lower is not None else 0):
            if not trial.follows or trial.clearance.under <= 0.0:
                break
            lowered = lower(candidate, trial.clearance.under + config.lower_step)
            if lowered is None:
                break
            again = _trial(robot.placed(base=base_pose(*lowered)), keys, config, rng, world, aim,
                           trial.q_start)  # fmt: skip
            if again.rank >= trial.rank:
                break
            candidate, trial = lowered, again
        if trial.good:
            return candidate, trial, tried, failed
        if trial.failed is None:
            if best is None or trial.rank < best[1].rank:
                best = (candidate, trial)
        else:
            failed[trial.failed] = failed.get(trial.failed, 0) + 1
    if best is None:
        return None, None, tried, failed
    return best[0], best[1], tried, failed
