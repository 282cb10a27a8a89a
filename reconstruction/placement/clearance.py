"""How the IK trial's path sits against the world: the arm's collision spheres
(``reconstruction.collision.spheres``, the optimiser's own) at the trial's configurations,
against the plane the candidate base stands on and the scene's obstacles, with the rows' margins
and exemptions (``reconstruction.collision.exempt``): a base from which the arm's warm start
already passes through the plane it stands on or through an obstacle starts the optimiser from
a posture its collision rows refuse."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec
    from tacit.perception.world import World
    from tacit.reconstruction.collision.rows import CollisionSettings
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class Clearance:
    """The trial's path against the world. ``depth`` [m]: the most any moving sphere of the arm
    comes inside its margin of an obstacle (the clearance the rows keep; <= 0: clear), with the
    ``link``, the ``obstacle`` and the time ``t`` [s] of that entry; ``under`` [m]: the same
    against the plane the base stands on alone, i.e. how far that plane would have to lie lower
    for the path to clear it."""

    depth: float
    link: str | None = None
    obstacle: str | None = None
    t: float | None = None
    under: float = -np.inf

    @property
    def clear(self) -> bool:
        return self.depth <= 0.0


CLEAR = Clearance(-np.inf)


class TrialWorld:
    """The arm's spheres and the scene, to measure a trial's path from any candidate base
    (:meth:`measure`). ``world``: the scene's obstacles (None: none); the plane each candidate
    stands on is added as the run adds it (``collision.pipeline.run_world``)."""

    def __init__(
        self,
        robot: Robot,
        spec: TaskSpec,
        world: World | None,
        settings: CollisionSettings,
        carried: tuple[str, np.ndarray] | None = None,
    ):
        from tacit.reconstruction.collision.arm import arm_parts
        from tacit.reconstruction.collision.rows import ArmSpheres
        from tacit.reconstruction.collision.spheres import part_spheres

        self.spec, self.world, self.settings = spec, world, settings
        self.parts = arm_parts(robot, carried)
        self.spheres = ArmSpheres.of(self.parts, part_spheres(self.parts))

    @classmethod
    def of(cls, robot, spec, world, settings, carried=None) -> TrialWorld | None:
        """The trial's world, or None for an arm without collision geometry."""
        if robot._missing_meshes or not robot.collision_model.ngeoms:
            return None
        return cls(robot, spec, world, settings, carried)

    def measure(self, robot: Robot, t: np.ndarray, q: np.ndarray) -> Clearance:
        """The path ``q`` (K, nq) at the times ``t`` (K,) [s] of ``robot`` (placed on the
        candidate base) against its plane and the scene (see :class:`Clearance`)."""
        from tacit.reconstruction.collision.exempt import Exemptions
        from tacit.reconstruction.collision.pipeline import run_world

        t = np.asarray(t, float)
        world = run_world(self.world, robot, True)
        exemptions = Exemptions.of(self.spec, world, robot.base.translation)
        objects = robot.object_placements(q)[:, :3, 3]
        centres = self.spheres.world_centres(robot, q)  # (K, S, 3)
        radius = self.spheres.radius
        s = self.settings
        best, under = Clearance(-np.inf), -np.inf
        for obstacle in world:
            d = obstacle.distance(centres.reshape(-1, 3)).reshape(len(t), -1)  # (K, S)
            for i, part in enumerate(self.parts):
                mine = self.spheres.part == i
                if not mine.any():
                    continue
                exempt = exemptions.exempt(part, obstacle, t, objects)
                margin = exemptions.margin(part, obstacle, t, s.clearance, s.contact_clearance)
                inside = margin[:, None] - (d[:, mine] - radius[mine][None])  # (K, n)
                inside[exempt] = -np.inf
                k, _ = np.unravel_index(int(np.argmax(inside)), inside.shape)
                deepest = float(inside[k].max())
                if obstacle.source == "base":  # the plane the base stands on
                    under = max(under, deepest)
                if deepest > best.depth:
                    best = Clearance(deepest, part.link, obstacle.id, float(t[k]))
        return Clearance(best.depth, best.link, best.obstacle, best.t, under)
