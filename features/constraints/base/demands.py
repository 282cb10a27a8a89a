"""What a constraint asks of any arm, in neutral terms, and each demand's own checks.

``reconstruction.feasibility`` holds the demands against the robot (its reach, its joint
velocity limits at the poses) and against each other (a speed limit between two places too far
apart for it) before the solve, so that a spec that cannot be held is refused naming the
constraint that asks for the impossible; the base placement search reads the places and the
holds. Neither branches on the demand's type: every demand answers the questions of
:class:`Demand` (most with "nothing"), and the holds of the orientation those of :class:`Hold`.
All at the judge's tolerances.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import numpy as np

from tacit.features.constraints.base.judging import TIME_EPS

if TYPE_CHECKING:
    from tacit.features.constraints.base.judging import JudgeConfig
    from tacit.features.constraints.base.protocol import Quat, Vec3


@dataclass(frozen=True)
class Pin:
    """A position a demand fixes: the object's reference point within ``tolerance`` [m] of
    ``point`` (3,) [m] at ``t`` [s], and who fixes it (``owner``, named in the messages)."""

    t: float
    point: np.ndarray
    tolerance: float
    owner: str


class Need(NamedTuple):
    """A speed a demand needs at some pose of its interval: at least ``speed`` of the object's
    ``part`` of motion (``"linear"`` [m/s], ``"angular"`` [rad/s])."""

    speed: float
    part: str


class Misfit(NamedTuple):
    """Why a demand cannot hold (``why``, the words after "cannot be held: ") and how far past
    the possible it is (``severity`` [1], relative)."""

    why: str
    severity: float


class Demand:
    """What every demand answers. The answers here are "nothing"; each demand type overrides
    those it has something to say to."""

    holds_attitude: ClassVar[bool] = False  # a Hold: it keeps some of the orientation

    def pins(self, owner: str) -> list[Pin]:
        """The positions this demand fixes, owned by ``owner`` (a constraint id, an anchor's
        name)."""
        return []

    def need(self) -> Need | None:
        """The speed this demand needs somewhere in its interval (None: none)."""
        return None

    def against_pins(self, pins: Sequence[Pin], judge: JudgeConfig) -> Misfit | None:
        """Why this demand cannot hold between the positions every demand fixes (``pins``,
        sorted in time), if it cannot; None if it can, or fixes nothing of the motion between
        places."""
        return None


# ----- where the object is -------------------------------------------------------------------
@dataclass(frozen=True)
class Place(Demand):
    """The object's reference point within ``tolerance`` [m] of ``points`` (M, 3) [m] at the
    times ``t`` (M,) [s] (a waypoint: its position at both ends of its dwell)."""

    t: tuple[float, ...]
    points: tuple[Vec3, ...]
    tolerance: float

    def pins(self, owner: str) -> list[Pin]:
        return [
            Pin(float(t), np.asarray(p, float), self.tolerance, owner)
            for t, p in zip(self.t, self.points, strict=True)
        ]


# ----- how fast and which way it moves -------------------------------------------------------
def _within(pins: Sequence[Pin], t_start: float, t_end: float) -> list[Pin]:
    return [p for p in pins if t_start - TIME_EPS <= p.t <= t_end + TIME_EPS]


def _pairs(pins: Sequence[Pin]):
    """Every pair of pins ``(a, b)`` with ``a`` strictly earlier, as arrays: dt (P,), the
    displacement (P, 3), both tolerances summed (P,), and the pins; None without a pair."""
    pairs = [(a, b) for a, b in itertools.combinations(pins, 2) if b.t - a.t > TIME_EPS]
    if not pairs:
        return None
    dt = np.array([b.t - a.t for a, b in pairs])
    delta = np.array([b.point - a.point for a, b in pairs])
    tol = np.array([a.tolerance + b.tolerance for a, b in pairs])
    return dt, delta, tol, pairs


@dataclass(frozen=True)
class Pace(Demand):
    """The object's speed over ``t_start``..``t_end`` [s]: at least ``min_speed`` [m/s] at some
    sample of it (a constant speed: at every sample), at most ``max_speed`` at every sample."""

    t_start: float
    t_end: float
    min_speed: float = 0.0
    max_speed: float = math.inf

    def need(self) -> Need | None:
        return Need(self.min_speed, "linear") if self.min_speed > 0 else None

    def against_pins(self, pins: Sequence[Pin], judge: JudgeConfig) -> Misfit | None:
        """Two places in the interval too far apart, less both tolerances, for ``max_speed``
        in the time between them (the worst pair)."""
        if not math.isfinite(self.max_speed):
            return None
        pairs = _pairs(_within(pins, self.t_start, self.t_end))
        if pairs is None:
            return None
        dt, delta, tol, which = pairs
        need = np.maximum(np.linalg.norm(delta, axis=1) - tol, 0.0) / dt  # [m/s]
        k = int(np.argmax(need))
        if need[k] <= self.max_speed * (1.0 + 1e-6):
            return None
        a, b = which[k]
        return Misfit(
            f"between {a.owner} at {a.t:.3g} s and {b.owner} at {b.t:.3g} s the object must "
            f"move at {need[k]:.3g} m/s on average, above the {self.max_speed:.3g} m/s it allows",
            need[k] / self.max_speed - 1.0,
        )


@dataclass(frozen=True)
class Turn(Demand):
    """The object's angular speed at least ``min_rate`` [rad/s] over ``t_start``..``t_end``."""

    t_start: float
    t_end: float
    min_rate: float

    def need(self) -> Need | None:
        return Need(self.min_rate, "angular") if self.min_rate > 0 else None


def _cone_distance(x: np.ndarray, direction: np.ndarray, angle: float) -> np.ndarray:
    """Distance (P,) [m] of vectors x (P, 3) from the cone of half-angle ``angle`` about the
    unit ``direction``."""
    norm = np.linalg.norm(x, axis=1)
    cos = np.clip(x @ direction / np.maximum(norm, 1e-12), -1.0, 1.0)
    theta = np.arccos(cos)
    beside = np.where(theta >= angle + math.pi / 2, norm, norm * np.sin(theta - angle))
    return np.where(theta <= angle, 0.0, beside)


@dataclass(frozen=True)
class Heading(Demand):
    """While moving over ``t_start``..``t_end``, the velocity within ``angle`` [rad] of the
    unit ``direction`` (world): every displacement inside the interval lies in that cone."""

    t_start: float
    t_end: float
    direction: Vec3
    angle: float

    def against_pins(self, pins: Sequence[Pin], judge: JudgeConfig) -> Misfit | None:
        """A displacement between two places in the interval outside the cone by more than
        both tolerances and the slow motion the judge does not judge (``judge.v_rest`` over
        the time between them: below it the object may go any way)."""
        pairs = _pairs(_within(pins, self.t_start, self.t_end))
        if pairs is None:
            return None
        dt, delta, tol, which = pairs
        slop = tol + judge.v_rest * dt
        off = _cone_distance(delta, np.asarray(self.direction, float), self.angle) - slop
        k = int(np.argmax(off))
        if off[k] <= 0:
            return None
        a, b = which[k]
        cos = float(np.clip(delta[k] @ self.direction / np.linalg.norm(delta[k]), -1, 1))
        angle = math.degrees(math.acos(cos))
        return Misfit(
            f"from {a.owner} at {a.t:.3g} s to {b.owner} at {b.t:.3g} s the object moves "
            f"{np.linalg.norm(delta[k]):.3g} m at {angle:.3g} deg from its direction, outside "
            f"its {math.degrees(self.angle):.3g} deg cone by {off[k]:.3g} m",
            float(off[k] / max(slop[k], 1e-9)),
        )


# ----- how it is turned ------------------------------------------------------------------------
def _axis_off(orientation: Quat, axis: Vec3, direction: Vec3) -> float:
    """The angle [rad] between the world ``direction`` and the object ``axis`` turned by
    ``orientation``."""
    from scipy.spatial.transform import Rotation

    turned = Rotation.from_quat(orientation).apply(axis)
    return math.acos(float(np.clip(turned @ np.asarray(direction), -1.0, 1.0)))


class Hold(Demand):
    """A demand that keeps some of the object's orientation over ``t_start``..``t_end`` within
    ``tolerance`` [rad]: the whole of it (``held_orientation``) or axes on world directions
    (``held_axes``). Two holds at once check each other (``misfit``) by double dispatch: each
    says how the other's orientation, or the other's axis, sits against itself."""

    holds_attitude: ClassVar[bool] = True
    t_start: float
    t_end: float
    tolerance: float

    def held_orientation(self) -> Quat | None:
        """The orientation this hold keeps whole (None: only axes)."""
        return None

    def held_axes(self) -> tuple[tuple[Vec3, Vec3], ...]:
        """The (object axis, world direction) pairs this hold keeps (none when it keeps the
        whole orientation: ``held_orientation``)."""
        return ()

    def misfit(self, other: Hold, mine: str, theirs: str) -> tuple[float, str]:
        """How far [rad] this hold (of ``mine``) and ``other`` (of ``theirs``) are from both
        holding, and the words saying so (the tolerances are the caller's to add)."""
        raise NotImplementedError(type(self).__name__)

    def under_orientation(self, orientation: Quat, owner: str, me: str) -> tuple[float, str]:
        """How far [rad] this hold (of ``me``) is from holding under ``owner``'s
        ``orientation``, and the words."""
        raise NotImplementedError(type(self).__name__)

    def under_axis(self, axis: Vec3, direction: Vec3, owner: str, me: str) -> tuple[float, str]:
        """How far [rad] this hold (of ``me``) is from holding with ``owner``'s ``axis`` on its
        ``direction``, and the words."""
        raise NotImplementedError(type(self).__name__)


@dataclass(frozen=True)
class Attitude(Hold):
    """The object's orientation within ``tolerance`` [rad] of ``orientation`` (qx, qy, qz, qw,
    object2world) over ``t_start``..``t_end``."""

    t_start: float
    t_end: float
    orientation: Quat
    tolerance: float

    def held_orientation(self) -> Quat:
        return self.orientation

    def misfit(self, other: Hold, mine: str, theirs: str) -> tuple[float, str]:
        return other.under_orientation(self.orientation, mine, theirs)

    def under_orientation(self, orientation: Quat, owner: str, me: str) -> tuple[float, str]:
        from scipy.spatial.transform import Rotation

        turn = Rotation.from_quat(orientation).inv() * Rotation.from_quat(self.orientation)
        off = float(turn.magnitude())
        return off, f"{owner}'s and {me}'s orientations are {off:.3g} rad apart"

    def under_axis(self, axis: Vec3, direction: Vec3, owner: str, me: str) -> tuple[float, str]:
        off = _axis_off(self.orientation, axis, direction)
        return off, f"{me}'s orientation puts {owner}'s axis {off:.3g} rad from its direction"


@dataclass(frozen=True)
class AxisAttitude(Hold):
    """The object's ``axis`` (unit, object frame) within ``tolerance`` [rad] of the world
    ``direction`` over ``t_start``..``t_end``; rotation about it free."""

    t_start: float
    t_end: float
    axis: Vec3
    direction: Vec3
    tolerance: float

    def held_axes(self) -> tuple[tuple[Vec3, Vec3], ...]:
        return ((self.axis, self.direction),)

    def misfit(self, other: Hold, mine: str, theirs: str) -> tuple[float, str]:
        return other.under_axis(self.axis, self.direction, mine, theirs)

    def under_orientation(self, orientation: Quat, owner: str, me: str) -> tuple[float, str]:
        off = _axis_off(orientation, self.axis, self.direction)
        return off, f"{owner}'s orientation puts {me}'s axis {off:.3g} rad from its direction"

    def under_axis(self, axis: Vec3, direction: Vec3, owner: str, me: str) -> tuple[float, str]:
        """The two axes' angle against their directions' angle: no rotation keeps both when
        these differ by more than the tolerances."""
        axes = math.acos(float(np.clip(np.dot(axis, self.axis), -1.0, 1.0)))
        dirs = math.acos(float(np.clip(np.dot(direction, self.direction), -1.0, 1.0)))
        what = (
            f"{owner}'s and {me}'s axes are {axes:.3g} rad apart, their directions {dirs:.3g} rad"
        )
        return abs(axes - dirs), what
