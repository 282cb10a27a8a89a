"""A rigid move of the world, as the task editor applies it (``features.edit``).

``RigidMove(rotation, translation)`` maps a world point ``p`` to ``R p + t``, a world direction
``v`` to ``R v`` and an object2world orientation ``q`` to ``R q`` (the object turns with the
world; an axis in the object frame stays what it is). Each constraint kind says which of its
fields are which (``Constraint.moved_fields``) and which are rates (``retime_fields``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

VERTICAL_TOLERANCE = 1e-9  # [1] |R z - z| below this is a turn about z


@dataclass(frozen=True, eq=False)
class RigidMove:
    """``rotation`` (3, 3) and ``translation`` (3,) [m] of the world's new pose in the old."""

    rotation: np.ndarray
    translation: np.ndarray

    @classmethod
    def shift(cls, delta) -> RigidMove:
        return cls(np.eye(3), np.asarray(delta, float).reshape(3))

    @classmethod
    def from_pose7(cls, values) -> RigidMove:
        """From ``[x, y, z, qx, qy, qz, qw]`` (the quaternion normalised)."""
        values = np.asarray(values, float).reshape(7)
        return cls(Rotation.from_quat(values[3:]).as_matrix(), values[:3].copy())

    @property
    def keeps_vertical(self) -> bool:
        """A turn about z (and a shift): gravity's direction is unchanged."""
        return bool(np.abs(self.rotation[:, 2] - [0.0, 0.0, 1.0]).max() < VERTICAL_TOLERANCE)

    def point(self, p) -> tuple[float, ...]:
        return tuple(float(v) for v in self.rotation @ np.asarray(p, float) + self.translation)

    def points(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) world points moved."""
        return np.asarray(p, float) @ self.rotation.T + self.translation

    def vector(self, v) -> tuple[float, ...]:
        return tuple(float(x) for x in self.rotation @ np.asarray(v, float))

    def orientation(self, q) -> tuple[float, ...]:
        """An object2world quaternion ``(qx, qy, qz, qw)`` turned with the world."""
        turned = Rotation.from_matrix(self.rotation) * Rotation.from_quat(np.asarray(q, float))
        out = turned.as_quat()
        if np.dot(out, q) < 0:  # keep the sign closest to the original (same rotation)
            out = -out
        return tuple(float(v) for v in out)

    def orientations(self, q: np.ndarray) -> np.ndarray:
        """(N, 4) object2world quaternions turned with the world, the sign of each continuous
        with the previous one (the first's closest to its original)."""
        q = np.atleast_2d(np.asarray(q, float))
        out = (Rotation.from_matrix(self.rotation) * Rotation.from_quat(q)).as_quat()
        steps = np.r_[np.sign(out[0] @ q[0]) or 1.0, np.sign(np.sum(out[1:] * out[:-1], axis=1))]
        steps[steps == 0] = 1.0
        return out * np.cumprod(steps)[:, None]
