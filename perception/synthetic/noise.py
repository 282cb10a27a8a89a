"""What an AprilTag tracker makes of a true motion: sampling, jitter, tremor, dropouts, glitches.

Levels (per-axis position jitter sigma, orientation jitter sigma, ...) are in ``LEVELS``; the
rate is the tracker's nominal frame rate (30-120 Hz). Hand tremor (8-12 Hz, sub-millimetre) is
treated as noise: the ground truth is the intended motion without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory


@dataclass(frozen=True)
class NoiseModel:
    position_sigma: float = 0.0015  # [m] per-axis white jitter
    orientation_sigma: float = math.radians(0.5)  # [rad] per-axis white jitter
    tremor_amplitude: float = 0.0003  # [m] physiological tremor, 8-12 Hz
    timing_jitter: float = 0.15  # [1] of the sample period, uniform +-
    dropout_rate: float = 0.05  # [1/s] bursts of missing frames
    dropout_frames: tuple[int, int] = (2, 8)  # burst length range [frames]
    outlier_rate: float = 0.002  # [1/frame] isolated position jumps of 3-10 cm
    flip_rate: float = 0.002  # [1/frame] isolated orientation flips of 20-50 deg


LEVELS: dict[str, NoiseModel] = {
    "none": NoiseModel(0.0, 0.0, 0.0, 0.0, 0.0, (2, 8), 0.0, 0.0),
    "low": NoiseModel(0.0005, math.radians(0.2), 0.0001, 0.05, 0.02, (1, 4), 0.0005, 0.0005),
    "default": NoiseModel(),
    "high": NoiseModel(0.003, math.radians(1.0), 0.0006, 0.25, 0.15, (3, 15), 0.005, 0.005),
}


def noise_model(level: str) -> NoiseModel:
    if level not in LEVELS:
        raise InputError(f"unknown noise level '{level}': expected {', '.join(LEVELS)}", "--noise")
    return LEVELS[level]


def observe(
    clean: Trajectory, rate: float, model: NoiseModel, rng: np.random.Generator
) -> Trajectory:
    """Sample ``clean`` as a tracker at ``rate`` [Hz] would, with ``model``'s imperfections.

    Dropped frames are removed (the CSV writer leaves them out or writes empty rows).
    """
    if not (10.0 <= rate <= 1000.0):
        raise InputError(f"expected a tracker rate in [10, 1000] Hz, got {rate:g}", "--rate")
    n = int(math.floor(clean.duration * rate)) + 1
    times = clean.t[0] + np.arange(n) / rate
    times[1:-1] += rng.uniform(-1.0, 1.0, n - 2) * model.timing_jitter / rate
    position, quat = clean.sample(times)
    if model.tremor_amplitude > 0:
        freq = rng.uniform(8.0, 12.0, 3)
        phase = rng.uniform(0, 2 * math.pi, 3)
        position = position + model.tremor_amplitude * np.sin(
            2 * math.pi * freq * times[:, None] + phase
        )
    position = position + rng.normal(0.0, model.position_sigma, position.shape)
    rot = Rotation.from_quat(quat)
    if model.orientation_sigma > 0:
        rot = Rotation.from_rotvec(rng.normal(0.0, model.orientation_sigma, (n, 3))) * rot
    # isolated glitches, never on the first or last frame
    inner = np.arange(1, n - 1)
    jumps = inner[rng.random(n - 2) < model.outlier_rate]
    if len(jumps):
        direction = rng.normal(size=(len(jumps), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        position[jumps] += direction * rng.uniform(0.03, 0.10, (len(jumps), 1))
    flips = inner[rng.random(n - 2) < model.flip_rate]
    if len(flips):
        axis = np.column_stack([rng.normal(size=(len(flips), 2)), np.zeros(len(flips))])
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        angle = rng.uniform(math.radians(20), math.radians(50), (len(flips), 1))
        rot_arr = rot.as_quat()
        rot_arr[flips] = (
            Rotation.from_rotvec(axis * angle) * Rotation.from_quat(rot_arr[flips])
        ).as_quat()
        rot = Rotation.from_quat(rot_arr)
    keep = np.ones(n, bool)
    bursts = rng.poisson(model.dropout_rate * clean.duration)
    for start in rng.integers(1, max(n - 1, 2), bursts):
        keep[start : start + rng.integers(model.dropout_frames[0], model.dropout_frames[1] + 1)] = (
            False
        )
    keep[0] = keep[-1] = True
    quat = rot.as_quat()
    # a tracker does not care about the quaternion's sign: flip some at random
    quat *= np.where(rng.random(n) < 0.5, -1.0, 1.0)[:, None] if model.position_sigma > 0 else 1.0
    return Trajectory(times[keep], position[keep], quat[keep], source=clean.source)
