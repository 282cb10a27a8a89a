"""Contact is not collision: which (part, obstacle) pairs are exempt when, and the margins.

Exempt by design (docs/formats.md, "Collisions"): only ever against a *support* (a scene
surface's slab, a plane):

- the carried object against the support of an approved ``surface_contact`` over the contact's
  interval and ``approach`` seconds either side of it (the approach into it and the lift off);
- the carried object against any support while it rests: at its start (until it is first
  farther than ``rest_distance`` from the spec's start), at its goal (from when it is last
  farther than that from the goal) and over every ``waypoint`` interval (the halts);
- the base link against the support it stands on (one within ``stand_distance`` of the base);
- the object in the fingers is no pair at all (``collision.arm.self_pairs``).

Margins for the optimiser: ``clearance`` for every pair, but the gripper's parts keep
``contact_clearance`` from the support of an approved contact over that contact's window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec
    from tacit.perception.world import Obstacle, World
    from tacit.reconstruction.collision.arm import Part


@dataclass(frozen=True)
class Exemptions:
    """The exemptions of one spec in one world (see the module docstring)."""

    contacts: tuple[tuple[float, float, frozenset[str]], ...]  # (t0, t1, support ids)
    halts: tuple[tuple[float, float], ...]  # waypoint intervals [s]
    start: np.ndarray  # (3,) [m]
    goal: np.ndarray
    stands_on: frozenset[str]  # the supports the base stands on
    rest_distance: float = 0.02  # [m]

    @classmethod
    def of(
        cls,
        spec: TaskSpec,
        world: World,
        base_position: np.ndarray,
        approach: float = 0.5,
        rest_distance: float = 0.02,
        stand_distance: float = 0.02,
        plane_distance: float = 0.03,
    ) -> Exemptions:
        supports = [o for o in world if o.role == "support"]
        contacts, halts = [], []
        for c in spec.constraints:
            if c.kind == "surface_contact":
                point = np.asarray(c.plane.point, float)[None]
                ids = frozenset(o.id for o in supports
                                if abs(float(o.distance(point)[0])) < plane_distance)  # fmt: skip
                contacts.append((c.t_start - approach, c.t_end + approach, ids))
            elif c.kind == "waypoint":
                halts.append((c.t_start, c.t_end))
        base = np.asarray(base_position, float)[None]
        stands = frozenset(
            o.id for o in supports if abs(float(o.distance(base)[0])) < stand_distance
        )
        return cls(
            tuple(contacts), tuple(halts), np.asarray(spec.start.position, float),
            np.asarray(spec.goal.position, float), stands, rest_distance,
        )  # fmt: skip

    def resting(self, t: np.ndarray, object_position: np.ndarray) -> np.ndarray:
        """(N,) bool: the object rests at its start, its goal or a halt at the times ``t``."""
        t = np.asarray(t, float)
        far_start = np.linalg.norm(object_position - self.start, axis=1) > self.rest_distance
        far_goal = np.linalg.norm(object_position - self.goal, axis=1) > self.rest_distance
        out = np.zeros(len(t), bool)
        first = int(np.argmax(far_start)) if far_start.any() else len(t)
        out[:first] = True
        last = len(t) - 1 - int(np.argmax(far_goal[::-1])) if far_goal.any() else -1
        out[last + 1 :] = True
        for t0, t1 in self.halts:
            out |= (t >= t0) & (t <= t1)
        return out

    def in_contact(self, obstacle: str, t: np.ndarray) -> np.ndarray:
        """(N,) bool: ``obstacle`` is an approved contact's support at the times ``t``."""
        out = np.zeros(len(t), bool)
        for t0, t1, ids in self.contacts:
            if obstacle in ids:
                out |= (t >= t0) & (t <= t1)
        return out

    def exempt(
        self, part: Part, obstacle: Obstacle, t: np.ndarray, object_position: np.ndarray
    ) -> np.ndarray:
        """(N,) bool: the pair is exempt at the times ``t`` (object positions (N, 3) there)."""
        n = len(t)
        if obstacle.role != "support":
            return np.zeros(n, bool)
        if part.role == "base":
            return np.full(n, obstacle.id in self.stands_on)
        if part.role == "object":
            return self.in_contact(obstacle.id, t) | self.resting(t, object_position)
        return np.zeros(n, bool)

    def margin(
        self, part: Part, obstacle: Obstacle, t: np.ndarray, clearance: float, contact: float
    ) -> np.ndarray:
        """(N,) [m] the clearance the optimiser keeps between the pair at the times ``t``."""
        out = np.full(len(t), float(clearance))
        if part.role in ("gripper", "object") and obstacle.role == "support":
            out[self.in_contact(obstacle.id, t)] = min(float(contact), float(clearance))
        return out
