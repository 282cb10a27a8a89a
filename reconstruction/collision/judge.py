"""The independent collision judge: coal on the URDF's collision meshes (their convex hulls)
against the same obstacles, on a dense resampling of a replay.

Nothing here comes from the optimiser's spheres. The replay is resampled at ``rate`` (>= 100 Hz)
through the one interpolation of its knots (``reconstruction.interpolation.KnotSpline``); at
every sample every arm part (``collision.arm.Part``: link hulls, the fingers' boxes, the carried
object) is placed by Pinocchio's forward kinematics. A broad phase bounds every pair's distance
from below (a part's bounding sphere against the obstacle's exact signed distance, which is
1-Lipschitz; two parts' bounding spheres); coal measures exactly only the pairs whose bound is
below ``broad`` or below the smallest exact distance found so far, so the minimum clearance is
exact and a sample in collision is never missed. Self-collision: the pairs of
``collision.arm.self_pairs``. A sample is in collision when a pair that is not exempt there
(``collision.exempt``) is closer than ``-tolerance`` (penetration).

Per method: ``min_clearance`` [m] (the smallest signed distance of a pair that is not exempt;
negative: the depth of the deepest penetration), ``samples`` in collision and ``of`` samples,
``rate`` [Hz], ``worst``: {``link``, ``obstacle`` (an obstacle id, or ``self:<link>``), ``t``,
``depth``} (the deepest pair, or the nearest when none collides, ``depth`` then negative), and
``intervals``: the times [s] where it collides, ``[[t0, t1], ...]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tacit.reconstruction.collision.arm import Part, arm_parts, joint_placements, self_pairs
from tacit.reconstruction.collision.coal_shapes import DistanceQuery, hull_shape, obstacle_shape

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec
    from tacit.perception.world import World
    from tacit.reconstruction.collision.exempt import Exemptions
    from tacit.robots.registry import Robot

JUDGE_RATE = 100.0  # [Hz] the dense resampling
BROAD = 0.02  # [m] pairs whose lower bound is below this are measured exactly
TOLERANCE = 1e-4  # [m] penetration below this is contact, not collision


@dataclass
class CollisionJudge:
    """The judge of one robot (placed), one world and one spec's exemptions."""

    robot: Robot
    world: World
    exemptions: Exemptions
    carried: tuple[str, np.ndarray] | None = None
    rate: float = JUDGE_RATE
    parts: list[Part] = field(init=False)
    pairs: list[tuple[int, int]] = field(init=False)

    def __post_init__(self) -> None:
        self.parts = arm_parts(self.robot, self.carried)
        self.pairs = self_pairs(self.robot, self.parts)
        self._part_shapes = [hull_shape(p) for p in self.parts]
        self._obstacle_shapes = [obstacle_shape(o) for o in self.world]

    def placements(self, q: np.ndarray) -> np.ndarray:
        """part2world (N, P, 4, 4) along ``q`` (N, nq)."""
        joints = joint_placements(self.robot, q)
        base = self.robot.base.homogeneous
        local = np.stack([p.placement for p in self.parts])  # (P, 4, 4)
        index = [p.joint for p in self.parts]
        return base @ joints[:, index] @ local

    def judge(self, t: np.ndarray, q: np.ndarray) -> dict:
        """The ``collisions`` entry of a replay: knots ``t`` (K,) [s], ``q`` (K, nq) [rad]."""
        from tacit.reconstruction.interpolation import KnotSpline

        spline = KnotSpline.through(t, q)
        samples = spline.sample(self.rate)
        ts, qs = samples.t, samples.q
        poses = self.placements(qs)  # (N, P, 4, 4)
        object_position = self.robot.object_placements(qs)[:, :3, 3]
        centre = np.stack([p.bounding_sphere[0] for p in self.parts])
        radius = np.array([p.bounding_sphere[1] for p in self.parts])
        world_centre = np.einsum("npij,pj->npi", poses[..., :3, :3], centre) + poses[..., :3, 3]
        bounds, samples, first, second, selfs = [], [], [], [], []
        for o_index, obstacle in enumerate(self.world):
            for p_index, part in enumerate(self.parts):
                bound = obstacle.distance(world_centre[:, p_index]) - radius[p_index]
                keep = np.flatnonzero(~self.exemptions.exempt(part, obstacle, ts, object_position))
                bounds.append(bound[keep])
                samples.append(keep)
                first.append(np.full(len(keep), p_index))
                second.append(np.full(len(keep), o_index))
                selfs.append(np.zeros(len(keep), bool))
        every = np.arange(len(ts))
        for i, j in self.pairs:
            d = np.linalg.norm(world_centre[:, i] - world_centre[:, j], axis=1)
            bounds.append(d - radius[i] - radius[j])
            samples.append(every)
            first.append(np.full(len(ts), i))
            second.append(np.full(len(ts), j))
            selfs.append(np.ones(len(ts), bool))
        if not bounds:
            return _entry(None, 0, len(ts), self.rate, None, [])
        candidates = tuple(np.concatenate(a) for a in (bounds, samples, first, second, selfs))
        return self._narrow(candidates, ts, poses)

    def _narrow(self, candidates: tuple, ts: np.ndarray, poses: np.ndarray) -> dict:
        """Exact distances in the order of the lower bounds, until no bound can be nearer than
        the nearest found (nor below ``BROAD``, nor negative)."""
        bounds, samples, first, second, selfs = candidates
        n_samples = len(ts)
        if not len(bounds):
            return _entry(None, 0, n_samples, self.rate, None, [])
        order = np.argsort(bounds, kind="stable")
        query = DistanceQuery()  # keys: (sample, part) for a part's pose, an obstacle's index
        best = np.inf
        worst = None
        colliding = np.zeros(n_samples, bool)
        for k in order:
            bound, n, i, j = bounds[k], int(samples[k]), int(first[k]), int(second[k])
            if bound >= max(BROAD, best) and bound >= 0.0:
                break  # every later bound is larger: nothing nearer, nothing in collision
            if selfs[k]:
                d = query.distance(self._part_shapes[i], poses[n, i], self._part_shapes[j],
                                   poses[n, j], (n, i), (n, j))  # fmt: skip
                other = f"self:{self.parts[j].link}"
            else:
                shape, pose = self._obstacle_shapes[j]
                d = query.distance(self._part_shapes[i], poses[n, i], shape, pose, (n, i), j)
                other = self.world.obstacles[j].id
            if d < -TOLERANCE:
                colliding[n] = True
            if d < best:
                best = d
                worst = {"link": self.parts[i].link, "obstacle": other, "t": float(ts[n]),
                         "depth": float(-d)}  # fmt: skip
        return _entry(best, int(colliding.sum()), n_samples, self.rate, worst,
                      _intervals(ts, colliding))  # fmt: skip


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    out = []
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        out.append([float(t[a]), float(t[b - 1])])
    return out


def _entry(best, samples, of, rate, worst, intervals) -> dict:
    return {
        "min_clearance": None if best is None or not np.isfinite(best) else float(best),
        "samples": int(samples),
        "of": int(of),
        "rate": float(rate),
        "worst": worst,
        "intervals": intervals,
    }


def collision_judge(
    robot: Robot,
    world: World,
    spec: TaskSpec,
    carried: tuple[str, np.ndarray] | None = None,
    rate: float = JUDGE_RATE,
) -> CollisionJudge:
    """The judge of ``robot`` (as placed) in ``world`` with ``spec``'s exemptions."""
    from tacit.reconstruction.collision.exempt import Exemptions

    exemptions = Exemptions.of(spec, world, robot.base.translation)
    return CollisionJudge(robot, world, exemptions, carried, rate)
