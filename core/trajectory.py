"""The object's pose trajectory: times and ``object2world`` poses, shared by every stage.

File format (docs/formats.md): UTF-8 CSV, header row, required columns ``t,x,y,z,qx,qy,qz,qw``
(others ignored); ``t`` strictly increasing; rows with empty or NaN pose fields are gaps.

Preprocessing, in the order ``preprocess`` applies it:

1. hemisphere continuity of the quaternions (q and -q are the same rotation);
2. glitch rejection: a sample that jumps away from both neighbours and back, by more than
   ``jump_min`` (2 cm) or ``flip_min`` (15 deg) and 8 noise sigmas, becomes a gap (isolated
   tracker jumps and planar-pose flips); unlike a running median this keeps the peaks of a
   fast shake sampled at 30 Hz;
3. resampling to a uniform rate: positions linearly, orientations by nlerp; gaps up to
   ``max_gap`` are interpolated, samples inside longer gaps are kept (interpolated) but marked
   ``valid = False`` so that detectors can split there.

Derivatives (``kinematics``) use a Savitzky-Golay filter (polynomial order 2, window ``window`` s,
at least 5 samples) on the uniform samples: linear velocity and acceleration in the world frame,
speed, and the world-frame angular velocity from central differences of the rotations, smoothed
by the same filter.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from tacit.core.errors import InputError
from tacit.core.fileio import atomic_open
from tacit.core.pose import (
    DualQuaternion,
    make_continuous,
    quat_conjugate,
    quat_multiply,
    quaternion_message,
    quaternion_norm_ok,
)
from tacit.core.signal import savgol_filter
from tacit.core.table import read_table, read_text_file

COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
POSE_COLUMNS = COLUMNS[1:]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Object poses over time.

    t: (N,) [s] strictly increasing. position: (N, 3) [m] object origin in the world (or camera)
    frame. quat: (N, 4) object2world rotation, unit, scalar last. valid: (N,) bool, False where a
    sample lies inside a long tracking gap and was filled in by resampling. source: the file or
    generator it came from, for messages.
    """

    t: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    valid: np.ndarray = field(default=None)  # type: ignore[assignment]
    source: str = "<memory>"

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).reshape(-1)
        position = np.asarray(self.position, dtype=float).reshape(-1, 3)
        quat = np.asarray(self.quat, dtype=float).reshape(-1, 4)
        if not (len(t) == len(position) == len(quat)):
            raise ValueError(f"t {t.shape}, position {position.shape}, quat {quat.shape} differ")
        valid = np.ones(len(t), bool) if self.valid is None else np.asarray(self.valid, bool)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "quat", quat)
        object.__setattr__(self, "valid", valid)

    # ----- basics -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    @property
    def rate(self) -> float:
        """Median sampling rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t))) if len(self) > 1 else 0.0

    def gaps(self, factor: float = 1.5) -> np.ndarray:
        """Tracking gaps (M, 2) [s]: the times of the valid samples before and after every
        interval longer than ``factor`` median periods between valid samples (missing frames,
        empty rows, or samples marked invalid). Timestamp jitter up to 25 % of the period stays
        below 1.5 periods; one missing frame makes about 2."""
        t = self.t[self.valid]
        if len(t) < 2:
            return np.empty((0, 2))
        dt = np.diff(t)
        long = np.flatnonzero(dt > factor * np.median(dt))
        return np.column_stack([t[long], t[long + 1]])

    @property
    def poses(self) -> DualQuaternion:
        """object2world poses as dual quaternions (N)."""
        return DualQuaternion.from_pq(self.position, self.quat)

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.quat)

    def select(self, mask_or_index) -> Trajectory:
        return replace(
            self,
            t=self.t[mask_or_index],
            position=self.position[mask_or_index],
            quat=self.quat[mask_or_index],
            valid=self.valid[mask_or_index],
        )

    def between(self, t_start: float, t_end: float) -> Trajectory:
        return self.select((self.t >= t_start) & (self.t <= t_end))

    def with_tool_offset(self, offset_object: np.ndarray) -> Trajectory:
        """Move the reference point by ``offset_object`` (3,) [m] given in the object frame."""
        offset = np.asarray(offset_object, dtype=float).reshape(3)
        return replace(self, position=self.position + self.rotation.apply(offset))

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (M, 3) and quaternions (M, 4) at ``times`` (M,), clamped to the ends."""
        times = np.clip(np.asarray(times, dtype=float), self.t[0], self.t[-1])
        position = np.stack([np.interp(times, self.t, c) for c in self.position.T], axis=-1)
        quat = Slerp(self.t, self.rotation)(times).as_quat()
        return position, quat

    # ----- I/O ----------------------------------------------------------------------------
    @classmethod
    def read(cls, path: str | os.PathLike) -> Trajectory:
        """Read ``.csv`` (docs/formats.md) or ``.npz``; bad input raises ``InputError``."""
        path = Path(path)
        if path.suffix.lower() == ".npz":
            return _read_npz(path)
        return read_csv(path)

    def write(self, path: str | os.PathLike) -> None:
        path = Path(path)
        if path.suffix.lower() == ".npz":
            with atomic_open(path, "wb") as handle:
                np.savez(handle, t=self.t, position=self.position, quat=self.quat, valid=self.valid)
        else:
            write_csv(self, path)

    # ----- preprocessing ------------------------------------------------------------------
    def continuous(self) -> Trajectory:
        return replace(self, quat=make_continuous(self.quat))

    def reject_glitches(
        self, jump_min: float = 0.02, flip_min: float = math.radians(15)
    ) -> Trajectory:
        """Drop isolated position jumps and orientation flips (``isolated_glitches``), twice:
        a removed glitch can unmask its neighbour."""
        return self.reject_glitches_noise(jump_min, flip_min)[0]

    def reject_glitches_noise(
        self, jump_min: float = 0.02, flip_min: float = math.radians(15)
    ) -> tuple[Trajectory, tuple[float, float]]:
        """``reject_glitches`` and the ``noise()`` of the trajectory it returns. The glitch test
        measures that noise on the same residuals, so when its last pass removes nothing (the
        usual case) the noise is not computed again."""
        traj = self.continuous()
        for _ in range(2):
            if len(traj) < 7:
                return traj, traj.noise()
            res_p, gain = _interp_residual(traj.t, traj.position)
            res_r, _ = _rotvec_residual(traj.t, traj.quat)
            sigma_p, sigma_r = _mad(res_p / gain), _mad(res_r / gain)
            bad = isolated_glitches(res_p, gain, jump_min, sigma_p)
            bad |= isolated_glitches(res_r, gain, flip_min, sigma_r)
            if not bad.any():
                return traj, (sigma_p, sigma_r)
            traj = traj.select(~bad)
        return traj, traj.noise()

    def resample(self, rate: float | None = None, max_gap: float = 0.25) -> Trajectory:
        """Uniform samples at ``rate`` [Hz] (default: the median rate); see the module docstring.

        Orientations are interpolated by normalised linear interpolation of neighbouring
        (sign-aligned) quaternions: between tracker frames the steps are small, nlerp lies on
        the same geodesic as Slerp, and it needs no rotation objects (a long demo's worth of
        them is slow to build).
        """
        if len(self) < 2:
            raise InputError("fewer than 2 valid frames", self.source)
        rate = self.rate if rate is None else float(rate)
        n = int(math.floor(self.duration * rate + 1e-9)) + 1
        times = self.t[0] + np.arange(n) / rate
        idx = np.clip(np.searchsorted(self.t, times, side="right"), 1, len(self) - 1)
        t0, t1 = self.t[idx - 1], self.t[idx]
        w = np.clip((times - t0) / (t1 - t0), 0.0, 1.0)[:, None]
        position = (1.0 - w) * self.position[idx - 1] + w * self.position[idx]
        q = make_continuous(self.quat)
        quat = (1.0 - w) * q[idx - 1] + w * q[idx]
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        valid = (t1 - t0) <= max_gap + 1e-9
        return Trajectory(times, position, quat, valid, self.source)

    def preprocess(self, rate: float | None = None, max_gap: float = 0.25) -> Trajectory:
        """Continuity, glitch rejection and uniform resampling, in that order."""
        return self.reject_glitches().resample(rate, max_gap)

    def kinematics(self, window: float = 0.3) -> Kinematics:
        """Smoothed world-frame derivatives; call on a uniformly sampled trajectory."""
        return Kinematics.of(self, window)

    def noise(self) -> tuple[float, float]:
        """Robust per-axis noise sigmas: position [m] and orientation [rad].

        Each inner sample's residual from the linear interpolation of its two neighbours
        (valid for irregular sampling, where plain second differences would mistake timing
        jitter for noise), normalised by its white-noise gain ``sqrt(1 + w^2 + (1-w)^2)``; a MAD
        over all residual components. Smooth motion contributes little at tracker rates.
        """
        if len(self) < 5:
            return 0.0, 0.0
        res_p, gain = _interp_residual(self.t, self.position)
        res_r, _ = _rotvec_residual(self.t, self.quat)
        return _mad(res_p / gain), _mad(res_r / gain)


GLITCH_SIGMAS = 8.0  # [1] a glitch's residual exceeds this many noise sigmas (and the floor)


def _interp_residual(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residual (N-2, k) of each inner sample against the linear interpolation of its two
    neighbours (irregular timing allowed), and its white-noise gain (N-2, 1)."""
    w = ((t[2:] - t[1:-1]) / (t[2:] - t[:-2]))[:, None]  # weight of the previous sample
    gain = np.sqrt(1.0 + w**2 + (1.0 - w) ** 2)
    return x[1:-1] - (w * x[:-2] + (1.0 - w) * x[2:]), gain


def _rotvec_residual(t: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """As ``_interp_residual`` for orientations: rotation vector of conj(q_mid) q_i, where q_mid
    is the normalised linear interpolation (nlerp) of the neighbours (the steps are small)."""
    w = ((t[2:] - t[1:-1]) / (t[2:] - t[:-2]))[:, None]
    gain = np.sqrt(1.0 + w**2 + (1.0 - w) ** 2)
    q = make_continuous(quat)
    q_mid = w * q[:-2] + (1.0 - w) * q[2:]
    q_mid /= np.linalg.norm(q_mid, axis=-1, keepdims=True)
    d = quat_multiply(quat_conjugate(q_mid), q[1:-1])
    return 2.0 * d[:, :3] * np.sign(d[:, 3:4] + 1e-300), gain


def _mad(x: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(x - np.median(x, axis=0))))


def isolated_glitches(
    res: np.ndarray, gain: np.ndarray, floor: float, sigma: float | None = None
) -> np.ndarray:
    """(N,) bool: samples that jump away from both neighbours and back.

    ``res`` (N-2, k) are the inner samples' interpolation residuals. An isolated jump of size D
    has residual D and both neighbours about -D/2 (opposite direction, half the size); a fast
    oscillation has neighbours of the same sign (or much smaller ones past Nyquist/2), so a
    shake's peaks are not mistaken for glitches, as a running-median test at 30 Hz would.
    Threshold: ``max(floor, GLITCH_SIGMAS sigma)``, ``sigma`` the MAD of ``res / gain`` (given
    when already known).
    """
    n = len(res) + 2
    out = np.zeros(n, dtype=bool)
    if len(res) < 3:
        return out
    sigma = _mad(res / gain) if sigma is None else sigma
    mag = np.linalg.norm(res, axis=-1)
    big = mag > max(floor, GLITCH_SIGMAS * sigma * float(np.median(gain)))
    prev_dot = np.einsum("ij,ij->i", res[1:-1], res[:-2])
    next_dot = np.einsum("ij,ij->i", res[1:-1], res[2:])
    m = mag[1:-1]
    ratio_p, ratio_n = mag[:-2] / np.maximum(m, 1e-12), mag[2:] / np.maximum(m, 1e-12)
    iso = (
        big[1:-1]
        & (prev_dot < 0)
        & (next_dot < 0)
        & (ratio_p > 0.2)
        & (ratio_p < 0.8)
        & (ratio_n > 0.2)
        & (ratio_n < 0.8)
    )
    out[2:-2] = iso
    return out


@dataclass(frozen=True, eq=False)
class Kinematics:
    """Smoothed derivatives of a uniformly sampled trajectory, all (N, ...) in the world frame.

    position (N, 3) [m], velocity (N, 3) [m/s], acceleration (N, 3) [m/s^2], speed (N,) [m/s],
    angular_velocity (N, 3) [rad/s], angular_speed (N,) [rad/s]; dt [s] the sample period.
    """

    t: np.ndarray
    dt: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    speed: np.ndarray
    angular_velocity: np.ndarray
    angular_speed: np.ndarray
    valid: np.ndarray

    @classmethod
    def of(cls, traj: Trajectory, window: float = 0.3) -> Kinematics:
        if len(traj) < 5:
            raise InputError("fewer than 5 samples: cannot estimate velocities", traj.source)
        dt = float(np.median(np.diff(traj.t)))
        n_win = max(5, int(round(window / dt)) | 1)
        n_win = min(n_win, len(traj) if len(traj) % 2 else len(traj) - 1)
        sg = dict(window_length=n_win, polyorder=2)
        position = savgol_filter(traj.position, deriv=0, **sg)
        velocity = savgol_filter(traj.position, deriv=1, delta=dt, **sg)
        acceleration = savgol_filter(traj.position, deriv=2, delta=dt, **sg)
        rot = traj.rotation
        # world-frame angular velocity: R_{i+1} R_{i-1}^T as a rotation vector over 2 dt
        omega = np.zeros((len(traj), 3))
        omega[1:-1] = (rot[2:] * rot[:-2].inv()).as_rotvec() / (2.0 * dt)
        omega[0], omega[-1] = omega[1], omega[-2]
        omega = savgol_filter(omega, deriv=0, **sg)
        return cls(
            t=traj.t,
            dt=dt,
            position=position,
            velocity=velocity,
            acceleration=acceleration,
            speed=np.linalg.norm(velocity, axis=-1),
            angular_velocity=omega,
            angular_speed=np.linalg.norm(omega, axis=-1),
            valid=traj.valid,
        )


# ----- CSV ---------------------------------------------------------------------------------
def read_csv(path: str | os.PathLike, notes: list[str] | None = None) -> Trajectory:
    """Read a demonstration CSV; every bad input raises ``InputError`` naming file and line.
    ``notes`` hears about rows read as gaps (``from_samples``)."""
    data, locate = read_csv_columns(path)
    return from_samples(data[:, 0], data[:, 1:], str(path), locate, notes=notes)


def read_csv_columns(
    path: str | os.PathLike, text: str | None = None
) -> tuple[np.ndarray, Callable[[int], str]]:
    """The ``t,x,y,z,qx,qy,qz,qw`` columns of a demonstration CSV (N, 8), not yet validated
    (empty cells NaN), and ``locate(k)``: ``"demo.csv:12"``, the file line of row k."""
    path = Path(path)
    text = read_text_file(path) if text is None else text
    table = read_table(path, delimiter=",", text=text)
    if table.names is None:
        raise InputError("empty file: expected a header row t,x,y,z,qx,qy,qz,qw", f"{path}:1")
    names = _header(table.names, path)
    data, lines = table.numbers([names.index(c) for c in COLUMNS], COLUMNS)
    if not len(data):
        raise InputError("fewer than 2 valid frames (no data rows)", str(path))
    return data, lambda k: f"{path}:{lines[k]}"


def _header(cells: list[str], path: Path) -> list[str]:
    """The stripped column names; a missing required column raises naming line 1."""
    names = [h.strip() for h in cells]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise InputError(
            f"missing column(s) {','.join(missing)}: header must contain t,x,y,z,qx,qy,qz,qw",
            f"{path}:1",
        )
    return names


def from_samples(
    t: np.ndarray,
    pose: np.ndarray,
    source: str,
    locate: Callable[[int], str],
    t_label: str = "column 't'",
    quat_label: str = "columns 'qx,qy,qz,qw'",
    notes: list[str] | None = None,
) -> Trajectory:
    """Validate raw samples into a ``Trajectory``: the rules of docs/formats.md.

    t: (N,) [s]; pose: (N, 7) ``x y z qx qy qz qw`` (NaN or inf anywhere in a row, or a row cut
    short: a gap, dropped, and one line appended to ``notes`` with the count and the first).
    ``locate(k)`` names sample k in messages (``"demo.csv:12"``); the labels name the time and
    quaternion fields as the source calls them. Times must be finite and strictly increasing,
    quaternion norms in [0.5, 2] (then normalised and made continuous), at least 2 full poses.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    pose = np.asarray(pose, dtype=float).reshape(-1, 7)
    bad_t = np.flatnonzero(~np.isfinite(t))
    if len(bad_t):
        raise InputError(
            f"{t_label}: expected a time in seconds, got an empty/NaN value", locate(bad_t[0])
        )
    not_increasing = np.flatnonzero(np.diff(t) <= 0.0)
    if len(not_increasing):
        k = not_increasing[0] + 1
        raise InputError(
            f"{t_label}: expected strictly increasing times, got {t[k]:g} after {t[k - 1]:g}",
            locate(k),
        )
    ok = np.isfinite(pose.sum(axis=-1))  # a NaN anywhere in the row: a gap
    norm = np.sqrt(np.einsum("ij,ij->i", pose[:, 3:], pose[:, 3:]))
    bad_norm = np.flatnonzero(ok & ~quaternion_norm_ok(norm))
    if len(bad_norm):
        k = bad_norm[0]
        raise InputError(f"{quat_label}: {quaternion_message(norm[k])}", locate(k))
    if ok.sum() < 2:
        raise InputError(f"fewer than 2 valid frames ({int(ok.sum())} with a full pose)", source)
    if not ok.all():
        if notes is not None:
            notes.append(gap_note(pose, ok, locate))
        t, pose, norm = t[ok], pose[ok], norm[ok]
    quat = make_continuous(pose[:, 3:] / norm[:, None])
    return Trajectory(t, pose[:, :3], quat, source=source)


def gap_note(pose: np.ndarray, ok: np.ndarray, locate: Callable[[int], str]) -> str:
    """``"19 of 969 poses ... read as gaps, the first at demo.csv:45"``: what was dropped."""
    bad = np.flatnonzero(~ok)
    values = pose[bad]
    kinds = [
        name
        for name, hit in (
            ("empty/NaN", np.isnan(values).any()),
            ("inf", np.isinf(values).any()),
        )
        if hit
    ]
    return (
        f"{len(bad)} of {len(ok)} poses have {' or '.join(kinds)} values (a tracking gap, or a "
        f"row cut short): read as gaps, the first at {locate(int(bad[0]))}"
    )


_CHUNK = 65536  # rows formatted per string operation


def write_csv(traj: Trajectory, path: str | os.PathLike) -> None:
    """Write ``t,x,y,z,qx,qy,qz,qw`` (invalid samples become gap rows), atomically.

    Poses with 9 significant digits; times with as many as keep 1 us at the largest time
    (9 for a demo under 1000 s; absolute clock times such as UNIX seconds keep their
    fraction). One ``%`` format per block of rows: the C formatter, no per-value Python loop.
    """
    data = np.empty((len(traj), 8))
    data[:, 0], data[:, 1:4], data[:, 4:] = traj.t, traj.position, traj.quat
    data[~traj.valid, 1:] = np.nan
    t_max = float(np.max(np.abs(traj.t))) if len(traj) else 0.0
    t_digits = max(9, int(math.ceil(math.log10(t_max + 1.0))) + 6)
    row = f"%.{t_digits}g" + ",%.9g" * 7 + "\n"
    with atomic_open(path, "w", encoding="utf-8", newline="") as handle:
        handle.write(",".join(COLUMNS) + "\n")
        for start in range(0, len(data), _CHUNK):
            block = data[start : start + _CHUNK]
            text = (row * len(block)) % tuple(block.ravel().tolist())
            handle.write(text.replace("nan", ""))


def _read_npz(path: Path) -> Trajectory:
    """A ``.npz`` with arrays t (N,), position (N, 3), quat (N, 4) and optionally valid (N,)."""
    import tokenize
    import zipfile
    import zlib

    if path.is_file() and not zipfile.is_zipfile(path):
        raise InputError("not a readable .npz file (not a zip archive of arrays)", str(path))
    try:
        data = np.load(path)
        t, position, quat = data["t"], data["position"], data["quat"]
        valid = data["valid"] if "valid" in data else None
        traj = Trajectory(t, position, quat, valid, str(path))
    except FileNotFoundError as err:
        raise InputError("file not found", str(path)) from err
    except KeyError as err:
        raise InputError(f"missing array {err}: expected t, position, quat", str(path)) from err
    except (OSError, ValueError, EOFError, NotImplementedError, zipfile.BadZipFile) as err:
        raise InputError(f"not a readable .npz file ({err})", str(path)) from err
    except (zlib.error, SyntaxError, tokenize.TokenError) as err:  # a damaged member or header
        raise InputError(f"not a readable .npz file ({err})", str(path)) from err
    if len(traj) < 2 or not np.all(np.diff(traj.t) > 0.0):
        raise InputError("array 't': expected at least 2 strictly increasing times", str(path))
    norm = np.linalg.norm(traj.quat, axis=-1)
    finite = np.isfinite(traj.t).all() and np.isfinite(traj.position).all()
    if not finite or not np.all(quaternion_norm_ok(norm)):
        bad = norm[~quaternion_norm_ok(norm)]
        what = quaternion_message(bad[0]) if len(bad) else "expected finite poses"
        raise InputError(f"arrays 'position', 'quat': {what}", str(path))
    return replace(traj, quat=make_continuous(traj.quat / norm[:, None]))
