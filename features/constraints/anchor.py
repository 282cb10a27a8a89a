"""The start and goal anchors: the spec's poses at the first and the last knot.

Not a constraint kind of the spec (they are its ``start`` and ``goal``), but laid out the same
way: rows at one knot, aimed at ``margin`` of the optimiser's start tolerances (1 cm, 5 deg), a
slack for the diagnosis, and the figures the judge reports (``position_error`` [m],
``orientation_error`` [rad]; they do not count towards ``held``).

What an anchor demands follows the optimiser's ``ends`` (``--ends``): ``full`` (the default)
the whole demonstrated pose; ``position`` the position only, the orientation there left to the
approved holds that cover the anchor's time (their own rows demand it), for an arm that cannot
take the full pose (fewer than 6 joints, or a small arm that reaches the place only otherwise
turned). The errors are reported either way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.features.constraints.base import (
    Attitude,
    Measure,
    ObjectMotion,
    Place,
    Quat,
    Vec3,
    Verdict,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import Aims, KnotContext


ENDS = ("full", "position")  # what the start and goal demand (module docstring)


def full_pose(aims: Aims) -> bool:
    """Do the anchors demand the whole pose (``aims.ends``, ``full`` when not given)."""
    return getattr(aims, "ends", "full") == "full"


@dataclass(frozen=True)
class Anchor:
    """``name`` ("start" or "goal"): the object at ``position`` [m], ``orientation`` (qx, qy,
    qz, qw) at the first (start) or last (goal) sample."""

    name: str
    position: Vec3
    orientation: Quat

    def index(self, n: int) -> int:
        return 0 if self.name == "start" else n - 1

    def rows(self, ctx: KnotContext) -> None:
        aims = ctx.aims
        knot = [self.index(len(ctx.t))]
        ctx.begin(self.name, self.name, self.name)
        slack = ctx.slack(math.pi - aims.margin * aims.start_orientation_tolerance)
        aim = ctx.aim("aim", aims.margin)
        point = ctx.param("position", self.position)
        ctx.within_distance(knot, point, ctx.param("tolerance", aims.start_tolerance), aim, slack)
        if full_pose(aims):
            rotation = ctx.param("rotation", Rotation.from_quat(self.orientation).as_matrix())
            tolerance = ctx.param("rotation_tolerance", aims.start_orientation_tolerance)
            ctx.within_angle(knot, rotation, tolerance, aim, slack)
        ctx.end()

    def demands(self, t: float, aims: Aims) -> tuple[Place, Attitude] | tuple[Place]:
        """The object at the anchor's pose at time ``t`` [s] (its first or last sample), within
        the optimiser's start tolerances (its position only with ``ends`` ``position``)."""
        place = Place((t,), (self.position,), aims.start_tolerance)
        if not full_pose(aims):
            return (place,)
        return (place, Attitude(t, t, self.orientation, aims.start_orientation_tolerance))

    def errors(self, motion: ObjectMotion) -> dict[str, float]:
        """``position_error`` [m] and ``orientation_error`` [rad] at the anchor's sample."""
        k = self.index(len(motion.t))
        target = Rotation.from_quat(self.orientation)
        return {
            "position_error": float(np.linalg.norm(motion.position[k] - self.position)),
            "orientation_error": float((target.inv() * motion.rotation[k]).magnitude()),
        }

    def judge(self, motion: ObjectMotion, aims: Aims) -> Verdict:
        """The anchor's errors against the optimiser's start tolerances (for the diagnosis)."""
        e = self.errors(motion)
        return Verdict(
            (
                Measure(
                    "position_error", "position error", e["position_error"], aims.start_tolerance,
                    "m",
                ),
                Measure(
                    "orientation_error", "orientation error", e["orientation_error"],
                    aims.start_orientation_tolerance, "rad",
                ),
            )
        )  # fmt: skip
