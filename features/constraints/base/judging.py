"""The judge's side of a constraint: the samples it is judged on, its tolerances
(``JudgeConfig``), its measures and verdicts, and the object's motion it measures."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.core import defaults
from tacit.core.errors import InputError

if TYPE_CHECKING:
    from tacit.features.constraints.base.protocol import Constraint

# ----- the samples a constraint is judged on -------------------------------------------------
TIME_EPS = 1e-9  # [s] interval ends are inclusive up to this


def inside(t: np.ndarray, t_start: float, t_end: float) -> np.ndarray:
    """The samples (N,) bool of times ``t`` (N,) [s] a constraint on ``[t_start, t_end]`` is
    judged on: those inside the closed interval; for an interval shorter than the sampling,
    the sample nearest its middle. The optimiser's rows and the judge use this one rule."""
    t = np.asarray(t, float)
    mask = (t >= t_start - TIME_EPS) & (t <= t_end + TIME_EPS)
    if not mask.any():
        mask = np.zeros(len(t), bool)
        mask[int(np.argmin(np.abs(t - 0.5 * (t_start + t_end))))] = True
    return mask


def check_interval(c: Constraint, where: str) -> None:
    if not c.t_end >= c.t_start:
        raise InputError(f"t_end {c.t_end} is before t_start {c.t_start}", where)


# ----- the judge: its tolerances, its measures and the motion it measures ------------------
@dataclass(frozen=True)
class JudgeConfig:
    """The tolerances that decide ``held`` where a constraint gives none of its own (defaults:
    ``core.defaults``, docs/formats.md); the optimiser's rows aim inside them."""

    waypoint_tolerance: float = defaults.WAYPOINT_TOLERANCE  # [m]
    waypoint_orientation_tolerance: float = defaults.ORIENTATION_TOLERANCE  # [rad]
    surface_tolerance: float = defaults.SURFACE_TOLERANCE  # [m] on |height - offset|
    path_tolerance: float = defaults.PATH_TOLERANCE  # [m] in-plane distance to the path
    speed_tolerance: float = defaults.SPEED_LIMIT_TOLERANCE  # [1] held up to (1 + this) max
    constant_speed_tolerance: float = defaults.CONSTANT_SPEED_TOLERANCE  # [1] relative band
    direction_tolerance: float = defaults.DIRECTION_TOLERANCE  # [rad]
    axis_tolerance: float = defaults.AXIS_TOLERANCE  # [rad] angular velocity axis
    rate_tolerance: float = defaults.RATE_TOLERANCE  # [1] relative angular rate band
    frequency_tolerance: float = defaults.FREQUENCY_TOLERANCE  # [1] relative shaking frequency
    amplitude_tolerance: float = defaults.AMPLITUDE_TOLERANCE  # [1] relative shaking amplitude
    v_rest: float = defaults.V_REST  # [m/s] below this the object is at rest (no direction)
    w_rest: float = defaults.W_REST  # [rad/s] below this the angular velocity has no axis
    slack: float = 1e-6  # [m|rad|1] numerical slack on every comparison


@dataclass(frozen=True)
class Measure:
    """One figure that decides ``held``: its worst ``value`` over the interval against its
    ``tolerance``, both in ``unit``. ``name`` is its key in ``metrics.json``; ``what`` the words
    for messages and tables. ``value`` None: not measurable (too few samples)."""

    name: str
    what: str
    value: float | None
    tolerance: float
    unit: str

    def held(self, slack: float) -> bool:
        return self.value is not None and self.value <= self.tolerance + slack

    def excess(self) -> float:
        """How far past its tolerance [unit] (negative inside); infinite when not measurable."""
        return math.inf if self.value is None else self.value - self.tolerance


@dataclass(frozen=True)
class Verdict:
    """A kind's judgement of one constraint: its measures (the first is its main figure) and
    further figures for ``metrics.json`` that do not decide ``held``."""

    measures: tuple[Measure, ...]
    figures: dict[str, Any] = field(default_factory=dict)

    def held(self, slack: float) -> bool:
        return all(m.held(slack) for m in self.measures)


@dataclass(frozen=True, eq=False)
class ObjectMotion:
    """What the held object does, sampled: ``t`` (N,) [s], ``position`` (N, 3) [m],
    ``rotation`` (N) scipy ``Rotation`` (object2world), ``velocity`` (N, 3) [m/s], ``speed``
    (N,) [m/s], ``angular_velocity`` (N, 3) [rad/s], all in the world frame.

    The derivatives are the ones every judge and every optimiser row uses: :func:`velocity`
    (``numpy.gradient`` on the samples' own times) and :func:`angular_velocity` (central
    rotation-log differences)."""

    t: np.ndarray
    position: np.ndarray
    rotation: Any
    velocity: np.ndarray
    speed: np.ndarray
    angular_velocity: np.ndarray

    @classmethod
    def from_poses(cls, t: np.ndarray, object2world: np.ndarray) -> ObjectMotion:
        """From times (N,) [s] and object2world matrices (N, 4, 4)."""
        from scipy.spatial.transform import Rotation

        t = np.asarray(t, float)
        position = np.asarray(object2world[:, :3, 3], float)
        rotation = Rotation.from_matrix(object2world[:, :3, :3])
        v = velocity(t, position)
        return cls(
            t, position, rotation, v, np.linalg.norm(v, axis=1), angular_velocity(t, rotation)
        )


def velocity(t: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Velocities (N, 3) [m/s] of positions (N, 3) at times (N,): ``numpy.gradient``, second
    order inside and at both ends (first order for two samples), any spacing."""
    return np.gradient(position, t, axis=0, edge_order=2 if len(t) > 2 else 1)


def angular_velocity(t: np.ndarray, rotation: Any) -> np.ndarray:
    """World angular velocity (N, 3) [rad/s]: ``log(R[k+1] R[k-1]^T) / (t[k+1] - t[k-1])``
    inside, the one-sided pair at both ends."""
    n = len(t)
    if n < 2:
        return np.zeros((n, 3))
    plus, minus = neighbours(n)
    delta = (rotation[plus] * rotation[minus].inv()).as_rotvec()
    return delta / (t[plus] - t[minus])[:, None]


def neighbours(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (n,) of the later and earlier sample of each sample's central difference."""
    plus = np.r_[np.arange(1, n), n - 1]
    minus = np.r_[0, np.arange(0, n - 1)]
    return plus, minus


def gradient_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The linear operator of :func:`velocity` as a band: columns (N, 3) and weights (N, 3)
    such that ``velocity(t, x)[k] = sum_j weights[k, j] * x[columns[k, j]]``.

    Recovered from ``numpy.gradient`` itself (applied to three combs of period 3: every output
    sample reads at most three neighbouring samples, each of a different comb), so the
    optimiser's rows differentiate exactly as the judge does, on any knot spacing."""
    t = np.asarray(t, float)
    n = len(t)
    lo = np.clip(np.arange(n) - 1, 0, max(n - 3, 0))  # first sample each output may read
    columns = np.zeros((n, 3), int)
    w = np.zeros((n, 3))
    for r in range(3):
        comb = (np.arange(n) % 3 == r).astype(float)
        j = lo + (r - lo) % 3  # the one sample of this comb in [lo, lo + 2]
        ok = j < n
        columns[:, r] = np.where(ok, j, np.arange(n))
        w[:, r] = np.where(ok, velocity(t, comb[:, None])[:, 0], 0.0)
    return columns, w
