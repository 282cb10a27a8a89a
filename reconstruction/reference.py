"""The demonstration as the reconstruction uses it: in spec time (its first sample at 0) and
smoothed into the reference the optimiser's free knots are pulled toward and the DMP learns."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tacit.core.signal import savgol_filter
from tacit.core.trajectory import Trajectory

MIN_REPLAY_RATE = 20.0  # [Hz] docs/formats.md: replays are written at least this densely


def demo_in_spec_time(demo: Trajectory) -> Trajectory:
    """The demonstration with its first sample at ``t = 0`` (spec times count from there)."""
    return replace(demo, t=demo.t - demo.t[0])


def smoothed_reference(demo: Trajectory, window: float = 0.5) -> Trajectory:
    """The smoothed demonstration: glitches rejected, resampled at its own rate, positions by a
    Savitzky-Golay filter of ``window`` [s], quaternions filtered alike and renormalised."""
    uniform = demo.preprocess()
    kin = uniform.kinematics(window=window)
    n_win = max(5, int(round(window * uniform.rate)) | 1)
    n_win = min(n_win, len(uniform) if len(uniform) % 2 else len(uniform) - 1)
    quat = uniform.quat
    if n_win >= 5:
        quat = savgol_filter(quat, n_win, min(2, n_win - 1))
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return Trajectory(uniform.t, kin.position, quat, uniform.valid, demo.source)
