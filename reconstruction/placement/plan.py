"""What ``--base auto`` is told (:class:`PlacementConfig`) and what it decided
(:class:`BasePlan`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.robots.reach import Reach

AUTO = "auto"
EE = "ee"


@dataclass(frozen=True)
class PlacementConfig:
    """How ``--base auto`` chooses the base (units in the comments)."""

    reach_margin: float = 0.9  # [1] of the arm's reach from the shoulder the task may use
    clearance: float = 0.15  # [m] base axis to every demonstrated point (at most reach / 4)
    comfort: float = 0.55  # [1] of the reach from the shoulder the search prefers the task at
    support_tilt: float = math.radians(15.0)  # [rad] a support's normal from the world z
    support_slack: float = 0.02  # [m] a support may lie this far above the lowest point
    grid: int = 41  # [1] candidate positions per side of the search grid
    candidates: int = 12  # [1] best candidates tried by IK at the task's poses
    spacing: float = 0.1  # [m] candidates tried by IK at least this far apart (see _spread)
    branches: int = 3  # [1] start configurations the IK trial follows the path from
    path_rate: float = 5.0  # [Hz] demonstrated points the base keeps clear of
    trial_rate: float = 2.0  # [Hz] demonstrated poses the IK trial follows between the places
    ik_position: float = 0.01  # [m] the IK trial reaches each pose this closely ...
    ik_orientation: float = math.radians(5.0)  # [rad] ... and this closely where it counts
    key_jump: float = 0.1  # [rad] a joint may change between keys beyond its velocity limit's
    lower_rounds: int = 3  # [1] times a guessed level is lowered under the trial's arm
    lower_step: float = 0.005  # [m] lowered this much more than the arm passed below it
    optimise: bool = False  # base x, y, z, yaw decision variables of the NLP (else the guess)
    optimise_yaw: bool = True  # with ``optimise``: the yaw too (else the search's)


@dataclass(frozen=True)
class Support:
    """The plane the base stands on: unit ``normal`` (3,), a ``point`` (3,) [m] on it, and
    ``what`` it is (for metrics.json and messages); ``floor`` [m]: the lowest the base may
    stand, the plane's lowest height under the task (a tilted table falls away from the task,
    and a base there would stand below the surface the task touches). ``guessed``: no surface
    is known, the plane is a level guessed from the task (``supports.support_of``), which the
    search may lower under the arm (``trial.try_by_ik``)."""

    normal: np.ndarray
    point: np.ndarray
    what: str
    floor: float = -math.inf
    guessed: bool = False  # no surface known: a level guessed from the task, lowered as needed

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The base's z [m] at world (x, y): the plane's (its normal is near z: never vertical),
        at least ``floor``."""
        n, p = self.normal, self.point
        return np.maximum(p[2] - (n[0] * (x - p[0]) + n[1] * (y - p[1])) / n[2], self.floor)


def base_pose(x: float, y: float, z: float, yaw: float) -> pin.SE3:
    """base2world of an upright base at (x, y, z) [m] turned by ``yaw`` [rad] about z."""
    return pin.SE3(pin.utils.rotate("z", float(yaw)), np.array([x, y, z], float))


@dataclass(frozen=True, eq=False)
class BasePlan:
    """What ``--base auto`` decided before the solve, and what the NLP keeps to.

    guess: (4,) ``x, y, z`` [m] and ``yaw`` [rad] of the base found by the search; support: the
    plane it stands on (None: ``z_min <= z <= z_max``); clear_points (M, 2) [m]: world xy the
    base axis keeps ``clearance`` [m] from; limit [m]: the largest distance from the shoulder
    to the object (the reach with margin, plus the grasp's offset); search_time [s]."""

    guess: np.ndarray
    support: Support | None
    z_min: float
    z_max: float
    clear_points: np.ndarray
    clearance: float
    reach: Reach
    limit: float
    optimise: bool
    search_time: float
    tried: int = 0  # candidates tried by IK
    optimise_yaw: bool = True
    q_start: np.ndarray | None = None  # (nq,) [rad] where the IK trial started the path from
    # (times (M,) [s], object2world rotations (M, 3, 3)) along the path the trial followed
    followed: tuple[np.ndarray, np.ndarray] | None = None
    followed_q: np.ndarray | None = None  # (M, nq) [rad] the configurations it followed it with
    # how the trial's path sat against the world (placement.clearance.Clearance; None: unknown)
    trial_clearance: Any = None
    trial_edge: float | None = None  # [1] the largest share of a place's tolerance it missed by

    def joint_path(self, t: np.ndarray) -> np.ndarray | None:
        """The configurations the trial followed the path with, at times ``t`` (K,) [s]
        (between its keys by PCHIP, per joint; clamped to its first and last key), (K, nq);
        None when it did not follow the path. The warm start's seeds, knot by knot."""
        if self.followed is None or self.followed_q is None:
            return None
        from scipy.interpolate import PchipInterpolator

        times = self.followed[0]
        keep = np.r_[True, np.diff(times) > 1e-9]
        if keep.sum() < 2:
            return np.repeat(self.followed_q[:1], len(t), axis=0)
        spline = PchipInterpolator(times[keep], self.followed_q[keep], axis=0)
        return spline(np.clip(np.asarray(t, float), times[keep][0], times[keep][-1]))

    def followed_path(self, reference: Trajectory) -> Trajectory:
        """``reference`` with the orientations the IK trial followed the path with (between
        its keys by Slerp): the warm start's guide. The rotation about a held axis is free,
        and so is the orientation where nothing holds it; the demonstrated one (another
        robot's wrist, a person's hand) may not suit this arm at all (its wrist at a limit),
        while the trial's is one this arm holds, continuous from the start to the goal. The
        positions, and the reference the free knots are pulled to, stay the demonstration's."""
        if self.followed is None:
            return reference
        from dataclasses import replace

        from scipy.spatial.transform import Rotation, Slerp

        times, rotations = self.followed
        keep = np.r_[True, np.diff(times) > 1e-9]
        if keep.sum() < 2:
            return reference
        slerp = Slerp(times[keep], Rotation.from_matrix(rotations[keep]))
        t = np.clip(reference.t, times[keep][0], times[keep][-1])
        return replace(reference, quat=slerp(t).as_quat())

    @property
    def pose(self) -> pin.SE3:
        return base_pose(*self.guess)

    def summary(self) -> str:
        """One line: where the base stands and on what."""
        x, y, z, yaw = (float(v) for v in self.guess)
        on = self.describe()["stands_on"]
        return (
            f"base at x {x:.3f} m, y {y:.3f} m, z {z:.3f} m, yaw {math.degrees(yaw):.1f} deg, "
            f"standing on {on}"
        )

    def _trial_entries(self) -> dict[str, Any]:
        """Of the path the IK trial followed (none when it did not): ``trial_clear`` (the arm's
        spheres within no margin of the plane or the scene), ``trial_deepest`` (when not clear:
        the entry deepest inside its margin) and ``trial_edge`` [1] (the largest share of a
        place's tolerance the trial missed it by)."""
        c = self.trial_clearance
        out: dict[str, Any] = {}
        if self.followed is None:
            return out
        if c is not None and math.isfinite(c.depth):
            out["trial_clear"] = bool(c.clear)
            if not c.clear:
                out["trial_deepest"] = {"link": c.link, "obstacle": c.obstacle,
                                        "t": c.t, "depth": float(c.depth)}  # fmt: skip
        if self.trial_edge is not None:
            out["trial_edge"] = float(self.trial_edge)
        return out

    def describe(self) -> dict[str, Any]:
        """The rule as applied, for ``metrics.json`` (``placement``)."""
        return {
            "base": AUTO,
            "stands_on": self.support.what if self.support is not None else (
                f"at or below the demonstration's lowest point (z <= {self.z_max:.4g} m)"
            ),
            "reach": self.reach.radius,
            "reach_limit": self.limit,
            "clearance": self.clearance,
            "optimised": self.optimise,
            "candidates_tried": self.tried,
            "follows_the_path": self.followed is not None,
            **self._trial_entries(),
            "search_time": self.search_time,
        }  # fmt: skip
