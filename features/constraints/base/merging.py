"""Compiling approved features into constraints: the settings, drafts, contradictions and
the helpers kinds merge their fields with."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.core import defaults
from tacit.core.pose import rotation_angle_between

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory


# ----- compile -------------------------------------------------------------------------------
@dataclass(frozen=True)
class CompileConfig:
    waypoint_tolerance: float = defaults.WAYPOINT_TOLERANCE  # [m] how close counts as there
    merge_distance: float = 0.05  # [m] overlapping waypoints closer than this are one
    min_overlap: float = 0.1  # [s] intervals sharing less than this do not overlap
    cover_fraction: float = 0.5  # [1] share of a dwell an orientation hold must cover
    path_rate: float = 10.0  # [Hz] samples of a surface-contact path
    end_window: float = 0.2  # [s] start/goal are the mean pose over this much of each end
    # [1] overlapping shakes whose frequencies differ by more than this (relative) contradict:
    # a replay judged at either frequency within this band cannot hold both
    shaking_frequency_tolerance: float = defaults.FREQUENCY_TOLERANCE


@dataclass
class Draft:
    """A constraint being assembled: kind, interval [s from demo start], sources, fields."""

    kind: str
    t_start: float
    t_end: float
    source: list[str]
    index: list[int]  # positions in the features file, for messages
    fields: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass(frozen=True)
class Contradiction:
    """Two approved drafts that cannot both hold, and why (compile names both features)."""

    a: Draft
    b: Draft
    why: str


@dataclass(frozen=True, eq=False)
class CompileContext:
    """What making a constraint from a feature may look at.

    demo: the demonstration (its own clock); t0 [s]: its first sample time (spec time 0);
    surfaces: the features file's surfaces by id; parameters: the file's detector parameters;
    config: the compile settings; where: the features file, for messages.
    """

    demo: Trajectory
    t0: float
    surfaces: dict[str, dict]
    parameters: dict
    config: CompileConfig
    where: str = "features"

    def default(self, section: str, key: str) -> float:
        """A tolerance a feature does not carry: the file's detector parameters, else the
        detector defaults (``features.config.DetectionConfig``: the feature kinds' settings)."""
        table = self.parameters.get(section)
        if isinstance(table, dict) and isinstance(table.get(key), int | float):
            return float(table[key])
        from tacit.features.config import DetectionConfig

        return float(getattr(getattr(DetectionConfig(), section), key))

    def tolerance(self, feature: dict, section: str, key: str = "tolerance") -> float:
        """``feature[key]`` when it carries it, else :meth:`default`."""
        value = feature.get(key)
        return float(value) if value is not None else self.default(section, key)


LENGTH_DIGITS = 6  # [m], [s], [m/s] rounded to micro-units: far below any tracker's noise
UNIT_DIGITS = 9  # unit vectors and quaternions


def rounded(values: Any, digits: int = LENGTH_DIGITS) -> Any:
    """A float or nested lists of floats rounded to ``digits`` (and -0.0 turned into 0.0)."""
    if np.ndim(values) == 0:
        return round(float(values), digits) + 0.0
    return [rounded(v, digits) for v in values]


def unit(vector: Any, digits: int = UNIT_DIGITS) -> list[float]:
    """The unit vector of ``vector``, rounded."""
    v = np.asarray(vector, float)
    return rounded(v / np.linalg.norm(v), digits)


def weights(group: list[Draft]) -> np.ndarray:
    """Interval lengths of ``group`` as weights summing to 1."""
    w = np.array([max(d.duration, 1e-9) for d in group])
    return w / w.sum()


def weighted_mean(group: list[Draft], key: str) -> Any:
    """The length-weighted mean of a field over ``group``, rounded."""
    values = np.asarray([d.fields[key] for d in group], float)
    return rounded(np.einsum("i,i...->...", weights(group), values))


def largest(group: list[Draft], key: str) -> Any:
    return max(d.fields[key] for d in group)


def overlap(a: Draft, b: Draft) -> float:
    """Time both intervals share [s] (negative when they are apart)."""
    return min(a.t_end, b.t_end) - max(a.t_start, b.t_start)


def angle(u: Any, v: Any) -> float:
    """Angle [rad] between two non-zero vectors."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    c = u @ v / (np.linalg.norm(u) * np.linalg.norm(v))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def quat_angle(p: Any, q: Any) -> float:
    """Angle [rad] of the rotation between two unit quaternions (sign ignored)."""
    return float(rotation_angle_between(np.asarray(p, float), np.asarray(q, float)))
