"""``dmp``: a Cartesian dynamic movement primitive (``movement_primitives.dmp.CartesianDMP``).

The DMP imitates the smoothed demonstration (the object's positions and orientations in the
world, ``CartesianDMP.imitate``), is configured with the spec's start and goal
(``configure(start_y=..., goal_y=...)``), so that an edited start or goal moves it, and takes the
spec's duration as its execution time; its open-loop roll-out (``open_loop``) is sampled at the
replay times. Position and orientation are separate transformation systems (Ude et al. 2014 for
the orientation), each a critically damped spring toward the goal plus a learnt forcing term.

Settings (:class:`DMPConfig`):

- it imitates the same smoothed demonstration the optimiser is pulled toward
  (``reconstruct.smoothed_reference``, Savitzky-Golay over 0.5 s), which also smooths a 3 Hz
  shake away; ``smoothing_window`` sets another window (a shorter one keeps the shake and more
  of the tracker's noise; ``benchmarks/reconstruction.py --dmp-window`` compares them);
- **weights per dimension**: 10 per second of demonstration (at least 10): one radial basis
  function every 0.1 s of the canonical phase, so that it can follow a few hertz (a 20 s
  demonstration: 200 weights per dimension, 1200 in all). Fewer per second cannot represent a
  3 Hz shake even from a lightly smoothed demonstration, and the library's default of 10 per
  dimension rounds the pauses away, missing the waypoints (docs/guide/reconstruction.md has the
  figures);
- ``smooth_scaling`` (Pastor et al. 2009): a moved goal is blended in as the phase decays
  rather than pulled toward from the first instant; the library's ``alpha_y = 25`` and
  ``beta_y = alpha_y / 4`` (critically damped);
- it imitates that demonstration resampled at 30 Hz (the smoothing leaves nothing near 15 Hz,
  and the fit's per-sample orientation loop costs in proportion to the samples) and is rolled
  out at 10 ms steps, also the orientation's Euler step (finer steps cost time and change the
  judged figures little); the roll-out lags the imitated path by a few millimetres at speed
  (the library's integration), whatever the number of weights.

pytransform3d's quaternions are scalar first (w, x, y, z), tacit's scalar last: they are
converted here, at this edge, and nowhere else. A DMP knows nothing of waypoints, contact,
speed limits or upright holds: it reproduces the demonstrated shape, bent toward the new goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from tacit.core.trajectory import Trajectory
from tacit.reconstruction.baselines.base import Baseline, BaselineInputs

WXYZ = [3, 0, 1, 2]  # scalar-last (x, y, z, w) -> pytransform3d's scalar-first (w, x, y, z)
XYZW = [1, 2, 3, 0]  # and back


@dataclass(frozen=True)
class DMPConfig:
    """Settings of the DMP baseline (see the module docstring for the choices)."""

    weights_per_second: float = 10.0  # [1/s] basis functions per dimension per second of demo
    min_weights: int = 10  # [1] per dimension, for short demonstrations
    # [s] Savitzky-Golay window of the demonstration it imitates; None: the reconstruction's own
    # smoothed demonstration (ReconstructionConfig.reference_window, 0.5 s)
    smoothing_window: float | None = None
    imitation_rate: float = 30.0  # [Hz] the smoothed demonstration is resampled at this rate
    dt: float = 0.01  # [s] roll-out step (and the orientation's Euler step)
    smooth_scaling: bool = True  # Pastor et al. 2009: blend a moved goal in along the phase
    alpha_y: float = 25.0  # [1] spring of the transformation system; beta_y = alpha_y / 4
    regularization: float = 0.0  # [1] ridge coefficient of the weight fit

    def n_weights(self, duration: float) -> int:
        """Weights per dimension for a demonstration of ``duration`` [s]."""
        return max(self.min_weights, int(math.ceil(self.weights_per_second * duration - 1e-9)))


def _aligned(quat: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``quat`` (4,) or its negative, whichever is nearer ``like`` (4,): the same rotation,
    on the hemisphere of the demonstration the DMP learnt."""
    quat = np.asarray(quat, float)
    return -quat if float(np.dot(quat, like)) < 0.0 else quat


def resampled(trajectory: Trajectory, rate: float) -> Trajectory:
    """``trajectory`` at ``rate`` [Hz] from its first to its last sample (positions linear,
    orientations Slerp), the last sample kept."""
    n = max(2, int(math.ceil(trajectory.duration * rate - 1e-9)) + 1)
    t = np.linspace(trajectory.t[0], trajectory.t[-1], n)
    return Trajectory(t, *trajectory.sample(t), source=trajectory.source)


def fit_dmp(reference: Trajectory, config: DMPConfig | None = None):
    """A ``CartesianDMP`` imitating ``reference`` (object2world, its first sample at t = 0,
    uniformly sampled, hemisphere-continuous quaternions), execution time its duration."""
    from movement_primitives.dmp import CartesianDMP
    from threadpoolctl import threadpool_limits

    config = config or DMPConfig()
    t = reference.t - reference.t[0]
    dmp = CartesianDMP(
        execution_time=float(t[-1]),
        dt=config.dt,
        n_weights_per_dim=config.n_weights(float(t[-1])),
        int_dt=config.dt,
        smooth_scaling=config.smooth_scaling,
        alpha_y=config.alpha_y,
        beta_y=config.alpha_y / 4.0,
    )
    y = np.hstack([reference.position, reference.quat[:, WXYZ]])  # (N, 7) pytransform3d order
    # the fit's matrices are small (weights x weights): threaded BLAS only adds the threads'
    # overhead there, the more so on a loaded machine
    with threadpool_limits(limits=1, user_api="blas"):
        dmp.imitate(t, y, regularization_coefficient=config.regularization)
    return dmp


def roll_out(
    dmp,
    start: tuple[np.ndarray, np.ndarray],
    goal: tuple[np.ndarray, np.ndarray],
    duration: float,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The DMP configured from ``start`` to ``goal`` (each ``(position (3,) [m], quaternion
    (4,) scalar last)``) over ``duration`` [s], rolled out open loop and sampled at ``t``
    (N,) [s]. Returns positions (N, 3) and quaternions (N, 4, scalar last)."""
    q_start = _aligned(start[1], dmp.start_y[3:][XYZW])
    q_goal = _aligned(goal[1], dmp.goal_y[3:][XYZW])
    if not math.isclose(dmp.execution_time_, duration, rel_tol=0, abs_tol=1e-9):
        dmp.execution_time_ = float(duration)  # temporal scaling keeps the learnt weights
    dmp.configure(
        start_y=np.r_[np.asarray(start[0], float), q_start[WXYZ]],
        goal_y=np.r_[np.asarray(goal[0], float), q_goal[WXYZ]],
    )
    times, y = dmp.open_loop()
    path = Trajectory(times, y[:, :3], y[:, 3:][:, XYZW], source="dmp")
    return path.sample(t)


class DMP(Baseline):
    """A Cartesian DMP of the smoothed demonstration, to the spec's start and goal."""

    name: ClassVar[str] = "dmp"
    ORDER: ClassVar[int] = 20
    needs_demo: ClassVar[bool] = True
    summary: ClassVar[str] = (
        "Cartesian dynamic movement primitive of the demonstration, to the spec's start and goal"
    )

    def __init__(self, config: DMPConfig | None = None):
        self.config = config or DMPConfig()

    def object_path(self, inputs: BaselineInputs) -> Trajectory:
        from tacit.reconstruction.reference import smoothed_reference

        if inputs.demo is None or inputs.reference is None:
            raise ValueError("dmp needs a demonstration")
        window = self.config.smoothing_window
        smoothed = inputs.reference
        if window is not None:
            smoothed = smoothed_reference(inputs.demo, window)
        dmp = fit_dmp(resampled(smoothed, self.config.imitation_rate), self.config)
        spec = inputs.spec
        position, quat = roll_out(
            dmp,
            (spec.start.position, spec.start.orientation),
            (spec.goal.position, spec.goal.orientation),
            spec.duration,
            inputs.t,
        )
        return Trajectory(inputs.t, position, quat, source="dmp")
