"""Dual-quaternion poses against SciPy and Pinocchio on random poses."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation, Slerp

from tacit.core.pose import (
    DualQuaternion,
    make_continuous,
    quat_conjugate,
    quat_multiply,
    quat_rotvec,
    rotation_angle_between,
)

N = 200


@pytest.fixture
def poses():
    rng = np.random.default_rng(7)
    a = DualQuaternion.from_pq(
        rng.normal(size=(N, 3)), Rotation.random(N, random_state=1).as_quat()
    )
    b = DualQuaternion.from_pq(
        rng.normal(size=(N, 3)), Rotation.random(N, random_state=2).as_quat()
    )
    return a, b


def se3(matrix):
    return pin.SE3(matrix)


def same_quat(q1, q2, atol=1e-12):
    """q and -q are the same rotation."""
    return np.all(np.minimum(np.abs(q1 - q2).max(-1), np.abs(q1 + q2).max(-1)) <= atol)


def test_pq_matrix_se3_round_trips(poses):
    a, _ = poses
    m = a.as_matrix()
    np.testing.assert_allclose(DualQuaternion.from_matrix(m).as_matrix(), m, atol=1e-12)
    np.testing.assert_allclose(DualQuaternion.from_se3(a.to_se3()).as_matrix(), m, atol=1e-12)
    back = DualQuaternion.from_pq(a.position, a.quat)
    np.testing.assert_allclose(back.position, a.position, atol=1e-12)
    assert same_quat(back.quat, a.quat)
    np.testing.assert_allclose(m[:, :3, :3], Rotation.from_quat(a.quat).as_matrix(), atol=1e-12)


def test_product_inverse_and_points_match_pinocchio(poses):
    a, b = poses
    ab = (a * b).as_matrix()
    ai = a.inverse().as_matrix()
    pts = np.random.default_rng(3).normal(size=(N, 3))
    moved = a.transform_points(pts)
    for i in range(N):
        ma, mb = se3(a.as_matrix()[i]), se3(b.as_matrix()[i])
        np.testing.assert_allclose(ab[i], (ma * mb).homogeneous, atol=1e-12)
        np.testing.assert_allclose(ai[i], ma.inverse().homogeneous, atol=1e-12)
        np.testing.assert_allclose(moved[i], ma.act(pts[i]), atol=1e-12)
    np.testing.assert_allclose(
        (a * a.inverse()).as_matrix(), np.tile(np.eye(4), (N, 1, 1)), atol=1e-12
    )


def test_sign_of_quaternion_does_not_matter(poses):
    a, _ = poses
    flipped = DualQuaternion(-a.real, -a.dual)
    np.testing.assert_allclose(flipped.as_matrix(), a.as_matrix(), atol=1e-12)
    assert flipped.equivalent(a)


def test_log_exp_match_pinocchio_log6_exp6(poses):
    a, _ = poses
    twist = a.log()
    theta = np.linalg.norm(twist[:, 3:], axis=1)
    # the SE(3) log is ill-conditioned as the angle approaches pi; compare away from it
    ok = theta < np.pi - 0.1
    assert ok.sum() > N // 2
    for i in np.flatnonzero(ok):
        np.testing.assert_allclose(twist[i], pin.log6(se3(a.as_matrix()[i])).vector, atol=1e-12)
    np.testing.assert_allclose(DualQuaternion.exp(twist).as_matrix(), a.as_matrix(), atol=1e-12)
    small = DualQuaternion.exp(np.full((4, 6), 1e-9)).as_matrix()
    reference = pin.exp6(pin.Motion(np.full(6, 1e-9))).homogeneous
    np.testing.assert_allclose(small, np.tile(reference, (4, 1, 1)), atol=1e-15)


def test_sclerp_matches_pinocchio_and_slerp(poses):
    a, b = poses
    for tau in (0.0, 0.3, 1.0):
        mid = a.sclerp(b, np.full(N, tau))
        for i in range(0, N, 10):
            ma, mb = se3(a.as_matrix()[i]), se3(b.as_matrix()[i])
            ref = ma * pin.exp6(tau * pin.log6(ma.inverse() * mb))
            np.testing.assert_allclose(mid.as_matrix()[i], ref.homogeneous, atol=1e-10)
    # the rotation part of ScLERP is SciPy's Slerp
    mid = a.sclerp(b, np.full(N, 0.4))
    for i in range(0, N, 10):
        rots = Rotation.from_quat([a.quat[i], b.quat[i]])
        assert same_quat(Slerp([0, 1], rots)(0.4).as_quat(), mid.quat[i], atol=1e-10)


def test_relative_motion_recomposes(poses):
    a, _ = poses
    rel = a.relative()
    np.testing.assert_allclose((a[:-1] * rel).as_matrix(), a[1:].as_matrix(), atol=1e-12)


def test_helpers():
    rng = np.random.default_rng(0)
    q = Rotation.random(50, random_state=4).as_quat()
    signs = np.where(rng.random(50) < 0.5, -1.0, 1.0)[:, None]
    cont = make_continuous(q * signs)
    assert np.all(np.einsum("ij,ij->i", cont[1:], cont[:-1]) >= 0)
    assert same_quat(cont, q)
    r = Rotation.from_rotvec([[0.3, 0, 0]])
    assert rotation_angle_between(r.as_quat(), -np.array([[0, 0, 0, 1.0]])) == pytest.approx(0.3)
    ab = quat_multiply(q[:-1], q[1:])
    expected = (Rotation.from_quat(q[:-1]) * Rotation.from_quat(q[1:])).as_quat()
    assert same_quat(ab, expected, atol=1e-12)


def test_quat_rotvec_is_scipys():
    """Random, tiny, near-half-turn and relative orientations, any norm and either sign: what
    Rotation.from_quat(q).as_rotvec() gives, to rounding (bit for bit where NumPy's sin and
    arctan2 are the C library's)."""
    rng = np.random.default_rng(5)
    n = 20000
    unit = Rotation.random(n, random_state=6).as_quat()
    near = unit + rng.normal(size=unit.shape) * 1e-3
    cases = [
        rng.normal(size=(n, 4)) * rng.uniform(0.5, 2.0, size=(n, 1)),
        np.column_stack(
            [rng.normal(size=(n, 3)) * 10 ** rng.uniform(-12, -2, size=(n, 1)),
             rng.choice([-1.0, 1.0], n)]
        ),  # angles around the series' 1e-3 rad switch, and far below it
        np.column_stack([rng.normal(size=(n, 3)), rng.normal(size=n) * 1e-7]),  # near pi
        quat_multiply(quat_conjugate(unit), near / np.linalg.norm(near, axis=1, keepdims=True)),
        np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -2.0], [1.0, 0.0, 0.0, 0.0]]),
    ]  # fmt: skip
    for q in cases:
        theirs = Rotation.from_quat(q).as_rotvec()
        np.testing.assert_allclose(quat_rotvec(q), theirs, rtol=1e-14, atol=1e-15)
    stacked = quat_rotvec(cases[0].reshape(100, 200, 4))
    np.testing.assert_allclose(stacked.reshape(-1, 3), Rotation.from_quat(cases[0]).as_rotvec(),
                               rtol=1e-14, atol=1e-15)  # fmt: skip
