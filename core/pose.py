"""Vectorised rigid poses as unit dual quaternions, as the paper uses for trajectory computations.

A pose ``A2B`` maps coordinates in frame A to frame B: ``p_B = R p_A + t``. It is stored as a
unit dual quaternion ``q = r + eps d`` with the rotation ``r`` and ``d = 1/2 (t, 0) r``, both
scalar last ``(x, y, z, w)`` like SciPy and ROS. Every array has a leading sample axis ``N``; a
single pose is ``N = 1``. ``q`` and ``-q`` are the same pose.

The rotation parts use SciPy's ``Rotation`` (imported where it is used: the checks and the
products here are needed by commands that never turn a matrix into a quaternion, and SciPy's
``spatial`` package takes a noticeable part of a second to import); only the dual part needs
the Hamilton product written out. ``log`` returns the se(3) twist ``(v, w)`` in Pinocchio's
``log6`` order (linear first), so ``exp(log(X)) == X`` and ScLERP is ``A exp(tau log(A^-1 B))``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

_EPS = 1e-9
# [1] a quaternion whose norm is outside this range is an error, not rounding (docs/formats.md)
QUAT_NORM_RANGE = (0.5, 2.0)


# ----- validation: the one place that decides whether numbers are a quaternion or a pose -------
def quaternion_norm_ok(norm: np.ndarray | float) -> np.ndarray:
    """Whether quaternion norms (any shape) are finite and within :data:`QUAT_NORM_RANGE`."""
    norm = np.asarray(norm, dtype=float)
    return np.isfinite(norm) & (norm >= QUAT_NORM_RANGE[0]) & (norm <= QUAT_NORM_RANGE[1])


def quaternion_message(norm: float) -> str:
    """What is wrong with a quaternion of this norm, in the words every reader uses."""
    lo, hi = QUAT_NORM_RANGE
    return (
        f"expected a unit quaternion (qx, qy, qz, qw) of norm in [{lo:g}, {hi:g}], "
        f"got norm {norm:.3g}"
    )


def check_quaternion(values, where: str) -> np.ndarray:
    """The unit quaternion (4,) of ``values`` (scalar last), normalised; ``InputError`` at
    ``where`` when they are not 4 finite numbers of a norm in :data:`QUAT_NORM_RANGE`."""
    from tacit.core.errors import InputError

    q = np.asarray(values, dtype=float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise InputError(f"expected 4 finite numbers (qx, qy, qz, qw), got {list(q)}", where)
    norm = float(np.linalg.norm(q))
    if not quaternion_norm_ok(norm):
        raise InputError(quaternion_message(norm), where)
    return q / norm


def check_pose7(values, where: str) -> tuple[np.ndarray, np.ndarray]:
    """``(position (3,) [m], unit quaternion (4,))`` of 7 numbers ``x, y, z, qx, qy, qz, qw`` (the
    layout of ``metrics.json`` and the pose flags); ``InputError`` at ``where`` otherwise."""
    from tacit.core.errors import InputError

    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (7,) or not np.all(np.isfinite(arr[:3])):
        raise InputError(
            f"expected a pose as 7 numbers x,y,z,qx,qy,qz,qw, got {len(arr)} numbers", where
        )
    return arr[:3].copy(), check_quaternion(arr[3:], where)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of scalar-last quaternions, (N, 4) x (N, 4) -> (N, 4); not normalised."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate of scalar-last quaternions (N, 4)."""
    out = np.array(q, dtype=float, copy=True)
    out[..., :3] *= -1.0
    return out


def quat_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) [rad] of scalar-last quaternions (..., 4), not necessarily
    unit: ``Rotation.from_quat(q).as_rotvec()`` computed the same way (normalised by division,
    turned to ``w >= 0``, angle ``2 atan2(|v|, w)``, its series below 1e-3 rad), in NumPy:
    SciPy converts one rotation at a time, which the hundreds of thousands of relative
    orientations of a long demo notice."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = np.moveaxis(q, -1, 0)
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    sign = np.where(w < 0, -1.0, 1.0)
    x, y, z, w = (x / norm) * sign, (y / norm) * sign, (z / norm) * sign, (w / norm) * sign
    angle = 2.0 * np.arctan2(np.sqrt(x * x + y * y + z * z), w)
    small = angle <= 1e-3
    a2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        large = angle / np.sin(angle / 2.0)
    scale = np.where(small, 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0, large)
    return np.stack([scale * x, scale * y, scale * z], axis=-1)


def make_continuous(quat: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions (N, 4) lie in the same hemisphere."""
    quat = np.array(quat, dtype=float, copy=True)
    if len(quat) < 2:
        return quat
    dots = np.einsum("ij,ij->i", quat[1:], quat[:-1])
    flips = np.concatenate([[False], dots < 0.0])
    sign = np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)
    return quat * sign[:, None]


def rotation_angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation from q1 to q2, (N, 4) each; sign of q ignored."""
    dot = np.abs(np.einsum("...i,...i->...", q1, q2))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def _skew(w: np.ndarray) -> np.ndarray:
    """(N, 3) -> (N, 3, 3) cross-product matrices."""
    z = np.zeros(len(w))
    return np.stack(
        [
            np.stack([z, -w[:, 2], w[:, 1]], axis=-1),
            np.stack([w[:, 2], z, -w[:, 0]], axis=-1),
            np.stack([-w[:, 1], w[:, 0], z], axis=-1),
        ],
        axis=1,
    )


def _left_jacobian_coeffs(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients a, b of V = I + a [w] + b [w]^2 for the SE(3) exponential (series near 0)."""
    small = theta < 1e-5
    th = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(th)) / th**2)
    b = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (th - np.sin(th)) / th**3)
    return a, b


def _inverse_left_jacobian_coeff(theta: np.ndarray) -> np.ndarray:
    """Coefficient c of V^-1 = I - 1/2 [w] + c [w]^2."""
    small = theta < 1e-4
    th = np.where(small, 1.0, theta)
    c = (1.0 - th * np.sin(th) / (2.0 * (1.0 - np.cos(th)))) / th**2
    return np.where(small, 1.0 / 12.0 + theta**2 / 720.0, c)


@dataclass(frozen=True, eq=False)
class DualQuaternion:
    """N unit dual quaternions: ``real`` (N, 4) rotation, ``dual`` (N, 4), both scalar last."""

    real: np.ndarray
    dual: np.ndarray

    def __post_init__(self) -> None:
        real = np.atleast_2d(np.asarray(self.real, dtype=float))
        dual = np.atleast_2d(np.asarray(self.dual, dtype=float))
        if real.shape != dual.shape or real.shape[-1] != 4 or real.ndim != 2:
            raise ValueError(
                f"expected real and dual of shape (N, 4), got {real.shape}, {dual.shape}"
            )
        object.__setattr__(self, "real", real)
        object.__setattr__(self, "dual", dual)

    # ----- constructors -------------------------------------------------------------------
    @classmethod
    def identity(cls, n: int = 1) -> DualQuaternion:
        real = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        return cls(real, np.zeros((n, 4)))

    @classmethod
    def from_pq(cls, position: np.ndarray, quat: np.ndarray) -> DualQuaternion:
        """From positions (N, 3) [m] and scalar-last quaternions (N, 4) (normalised here)."""
        position = np.atleast_2d(np.asarray(position, dtype=float))
        quat = np.atleast_2d(np.asarray(quat, dtype=float))
        quat = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
        t = np.concatenate([position, np.zeros((len(position), 1))], axis=-1)
        return cls(quat, 0.5 * quat_multiply(t, quat))

    @classmethod
    def from_matrix(cls, matrix: np.ndarray) -> DualQuaternion:
        """From homogeneous matrices (N, 4, 4) or (4, 4)."""
        from scipy.spatial.transform import Rotation

        matrix = np.asarray(matrix, dtype=float)
        if matrix.ndim == 2:
            matrix = matrix[None]
        quat = Rotation.from_matrix(matrix[:, :3, :3]).as_quat()
        return cls.from_pq(matrix[:, :3, 3], quat)

    @classmethod
    def from_se3(cls, placements) -> DualQuaternion:
        """From a ``pinocchio.SE3`` or a sequence of them."""
        if hasattr(placements, "homogeneous"):
            placements = [placements]
        return cls.from_matrix(np.stack([np.asarray(m.homogeneous) for m in placements]))

    @classmethod
    def exp(cls, twist: np.ndarray) -> DualQuaternion:
        """SE(3) exponential of twists (N, 6) = (v, w), Pinocchio's ``exp6`` convention."""
        from scipy.spatial.transform import Rotation

        twist = np.atleast_2d(np.asarray(twist, dtype=float))
        v, w = twist[:, :3], twist[:, 3:]
        theta = np.linalg.norm(w, axis=-1)
        a, b = _left_jacobian_coeffs(theta)
        wx = _skew(w)
        vmat = np.eye(3) + a[:, None, None] * wx + b[:, None, None] * (wx @ wx)
        position = np.einsum("nij,nj->ni", vmat, v)
        return cls.from_pq(position, Rotation.from_rotvec(w).as_quat())

    # ----- conversions --------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.real)

    def __getitem__(self, index) -> DualQuaternion:
        real, dual = self.real[index], self.dual[index]
        return DualQuaternion(np.atleast_2d(real), np.atleast_2d(dual))

    @property
    def rotation(self) -> Rotation:
        from scipy.spatial.transform import Rotation

        return Rotation.from_quat(self.real)

    @property
    def quat(self) -> np.ndarray:
        """Rotation quaternions (N, 4), scalar last."""
        return self.real

    @property
    def position(self) -> np.ndarray:
        """Translations (N, 3) [m]: t = 2 d r*."""
        return 2.0 * quat_multiply(self.dual, quat_conjugate(self.real))[:, :3]

    def as_matrix(self) -> np.ndarray:
        """Homogeneous matrices (N, 4, 4)."""
        out = np.tile(np.eye(4), (len(self), 1, 1))
        out[:, :3, :3] = self.rotation.as_matrix()
        out[:, :3, 3] = self.position
        return out

    def to_se3(self) -> list:
        """A list of ``pinocchio.SE3``."""
        import pinocchio as pin

        return [pin.SE3(m) for m in self.as_matrix()]

    # ----- algebra ------------------------------------------------------------------------
    def __mul__(self, other: DualQuaternion) -> DualQuaternion:
        """Composition: ``(A2B * C2A) = C2B``; broadcasts N against 1."""
        real = quat_multiply(self.real, other.real)
        dual = quat_multiply(self.real, other.dual) + quat_multiply(self.dual, other.real)
        return DualQuaternion(real, dual)

    def conjugate(self) -> DualQuaternion:
        """Quaternion conjugate of both parts; for unit dual quaternions this is the inverse."""
        return DualQuaternion(quat_conjugate(self.real), quat_conjugate(self.dual))

    def inverse(self) -> DualQuaternion:
        return self.conjugate()

    def transform_points(self, points: np.ndarray) -> np.ndarray:
        """Map points (N, 3) or (3,) from the source frame to the target frame of each pose."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        return self.rotation.apply(points) + self.position

    def relative(self) -> DualQuaternion:
        """Motion between consecutive samples, ``X_i^-1 X_{i+1}`` in the body frame (N-1)."""
        return self[:-1].inverse() * self[1:]

    def log(self) -> np.ndarray:
        """SE(3) logarithm (N, 6) = (v, w), the twist with ``exp(log(X)) == X``."""
        w = self.rotation.as_rotvec()
        theta = np.linalg.norm(w, axis=-1)
        c = _inverse_left_jacobian_coeff(theta)
        wx = _skew(w)
        vinv = np.eye(3) - 0.5 * wx + c[:, None, None] * (wx @ wx)
        v = np.einsum("nij,nj->ni", vinv, self.position)
        return np.concatenate([v, w], axis=-1)

    def sclerp(self, other: DualQuaternion, tau: np.ndarray | float) -> DualQuaternion:
        """Screw-linear interpolation from ``self`` (tau = 0) to ``other`` (tau = 1)."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        delta = (self.inverse() * other).log()
        return self * DualQuaternion.exp(delta * tau[:, None])

    def distance(self, other: DualQuaternion) -> tuple[np.ndarray, np.ndarray]:
        """Position error (N,) [m] and rotation angle (N,) [rad] between two pose arrays."""
        dp = np.linalg.norm(self.position - other.position, axis=-1)
        return dp, rotation_angle_between(self.real, other.real)

    def equivalent(self, other: DualQuaternion, atol: float = 1e-9) -> bool:
        """Same poses up to the q / -q sign, within ``atol``."""
        dp, ang = self.distance(other)
        return bool(np.all(dp <= atol) and np.all(ang <= max(atol, 1e-7)))


Pose = DualQuaternion
