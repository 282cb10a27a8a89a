"""What a constraint asks of any arm, in neutral terms (``reconstruction.feasibility`` checks
them against the robot and against each other before the solve)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tacit.features.constraints.base.protocol import Quat, Vec3


# ----- demands: what a constraint asks of any arm --------------------------------------------
# Neutral, as drawings are: ``reconstruction.feasibility`` checks them against the robot (its
# reach, its joint velocity limits at the poses) and against each other (a speed limit between
# two places too far apart for it) before the solve, so that a spec that cannot be held is
# refused naming the constraint that asks for the impossible. All at the judge's tolerances.
@dataclass(frozen=True)
class Place:
    """The object's reference point within ``tolerance`` [m] of ``points`` (M, 3) [m] at the
    times ``t`` (M,) [s] (a waypoint: its position at both ends of its dwell)."""

    t: tuple[float, ...]
    points: tuple[Vec3, ...]
    tolerance: float


@dataclass(frozen=True)
class Pace:
    """The object's speed over ``t_start``..``t_end`` [s]: at least ``min_speed`` [m/s] at some
    sample of it (a constant speed: at every sample), at most ``max_speed`` at every sample."""

    t_start: float
    t_end: float
    min_speed: float = 0.0
    max_speed: float = math.inf


@dataclass(frozen=True)
class Turn:
    """The object's angular speed at least ``min_rate`` [rad/s] over ``t_start``..``t_end``."""

    t_start: float
    t_end: float
    min_rate: float


@dataclass(frozen=True)
class Heading:
    """While moving over ``t_start``..``t_end``, the velocity within ``angle`` [rad] of the
    unit ``direction`` (world): every displacement inside the interval lies in that cone."""

    t_start: float
    t_end: float
    direction: Vec3
    angle: float


@dataclass(frozen=True)
class Attitude:
    """The object's orientation within ``tolerance`` [rad] of ``orientation`` (qx, qy, qz, qw,
    object2world) over ``t_start``..``t_end``."""

    t_start: float
    t_end: float
    orientation: Quat
    tolerance: float


@dataclass(frozen=True)
class AxisAttitude:
    """The object's ``axis`` (unit, object frame) within ``tolerance`` [rad] of the world
    ``direction`` over ``t_start``..``t_end``; rotation about it free."""

    t_start: float
    t_end: float
    axis: Vec3
    direction: Vec3
    tolerance: float


Demand = Place | Pace | Turn | Heading | Attitude | AxisAttitude
