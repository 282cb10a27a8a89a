"""CasADi kinematics against Pinocchio: poses, Jacobians, finite differences, every robot."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tacit.core.errors import InputError
from tacit.robots.kinematics import SymbolicKinematics, frame_id
from tacit.robots.registry import known_robots, load_robot, robots_dir

N_CONFIGS = 1000


def _random_configurations(model: pin.Model, n: int, seed: int) -> np.ndarray:
    """(n, nq) uniform configurations inside the limits (unit (cos, sin) for continuous joints)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lowerPositionLimit, -2 * np.pi)
    hi = np.minimum(model.upperPositionLimit, 2 * np.pi)
    q = rng.uniform(lo, hi, size=(n, model.nq))
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 2:  # continuous: (cos, sin) of a uniform angle
            angle = rng.uniform(-np.pi, np.pi, n)
            q[:, joint.idx_q], q[:, joint.idx_q + 1] = np.cos(angle), np.sin(angle)
    return q


def _pinocchio_reference(model: pin.Model, fid: int, q: np.ndarray):
    data = model.createData()
    p = np.empty((len(q), 3))
    rot = np.empty((len(q), 3, 3))
    jac = np.empty((len(q), 6, model.nv))
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        p[i], rot[i] = data.oMf[fid].translation, data.oMf[fid].rotation
        jac[i] = pin.computeFrameJacobian(model, data, qi, fid, pin.LOCAL_WORLD_ALIGNED)
    return p, rot, jac


def _check_against_pinocchio(model, kin, q, label):
    p_ref, rot_ref, jac_ref = _pinocchio_reference(model, frame_id(model, kin.frame), q)
    p, rot = kin.evaluate(q)
    jac = kin.evaluate(q, "jac")
    err_p = np.abs(p - p_ref).max()
    err_r = np.abs(rot - rot_ref).max()
    err_j = np.abs(jac - jac_ref).max()
    assert err_p < 1e-10, f"{label}: position differs from Pinocchio by {err_p:.2e} m"
    assert err_r < 1e-10, f"{label}: rotation differs from Pinocchio by {err_r:.2e}"
    assert err_j < 1e-9, f"{label}: LOCAL_WORLD_ALIGNED Jacobian differs by {err_j:.2e}"


@pytest.mark.parametrize("name", known_robots())
def test_registered_robot_matches_pinocchio(name):
    robot = load_robot(name)
    kin = robot.kinematics
    assert kin is robot.kinematics  # built once per robot
    assert kin.frame == robot.ee_frame and kin.nq == robot.nq
    q = _random_configurations(robot.model, N_CONFIGS, seed=len(name))
    _check_against_pinocchio(robot.model, kin, q, name)


@pytest.mark.parametrize(
    "urdf, frame",
    [
        # continuous joints (RUBZ, q = (cos, sin), nq=9 > nv=6) and fixed finger frames
        ("kinova_description/robots/kinova.urdf", "j2s6s200_link_finger_tip_2"),
        # prismatic PY and PrismaticUnaligned finger joints, full (unreduced) model
        ("panda_description/urdf/panda.urdf", "panda_rightfinger"),
        ("so_arm_description/urdf/so100.urdf", "jaw"),  # RX/RY/RZ mixed axes
    ],
)
def test_raw_models_with_every_joint_type(urdf, frame):
    model = pin.buildModelFromUrdf(str(robots_dir() / urdf))
    kin = SymbolicKinematics(model, frame=frame)
    q = _random_configurations(model, N_CONFIGS, seed=7)
    _check_against_pinocchio(model, kin, q, f"{urdf}:{frame}")


def test_finite_differences_and_object_frame():
    robot = load_robot(
        "panda", base=pin.SE3(pin.utils.rotate("z", 0.7), np.array([0.1, -0.2, 0.3]))
    )
    kin = SymbolicKinematics(robot)
    q = _random_configurations(robot.model, 5, seed=3)
    h = 1e-6
    for qi in q:
        jac = np.asarray(kin.jac(qi))
        obj_jac = np.asarray(kin.object_jac(qi))
        for k in range(robot.nv):
            dq = np.zeros(robot.nq)
            dq[k] = h
            for fun, ref in ((kin.fk, jac), (kin.object_fk, obj_jac)):
                p_plus, r_plus = (np.asarray(v) for v in fun(qi + dq))
                p_minus, r_minus = (np.asarray(v) for v in fun(qi - dq))
                v_fd = (p_plus - p_minus).ravel() / (2 * h)
                w_fd = pin.log3(r_plus @ r_minus.T) / (2 * h)
                np.testing.assert_allclose(ref[:3, k], v_fd, atol=1e-7, err_msg=f"dp/dq{k}")
                np.testing.assert_allclose(ref[3:, k], w_fd, atol=1e-7, err_msg=f"w/dq{k}")
    # the base and the grasp are applied: compare with Pinocchio-based placements of the robot
    p, rot = kin.evaluate(q)
    ee = robot.ee_placements(q)
    np.testing.assert_allclose(p, ee[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(rot, ee[:, :3, :3], atol=1e-12)
    p_obj, rot_obj = kin.evaluate(q, "object_fk")
    obj = robot.object_placements(q)
    np.testing.assert_allclose(p_obj, obj[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(rot_obj, obj[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(np.asarray(kin.fk_matrix(q[0])), ee[0], atol=1e-12)


def test_functions_embed_in_mapped_symbolic_expressions():
    import casadi as ca

    robot = load_robot("ur5")
    kin = SymbolicKinematics(robot)
    n = 50
    qs = ca.MX.sym("Q", robot.nq, n)
    p, _ = kin.fk.map(n)(qs)
    cost = ca.sumsqr(p)
    grad = ca.Function("grad", [qs], [ca.gradient(cost, qs)])
    q = _random_configurations(robot.model, n, seed=1)
    g = np.asarray(grad(q.T))
    jac = kin.evaluate(q, "jac")
    p_num, _ = kin.evaluate(q)
    expected = 2.0 * np.einsum("nij,ni->jn", jac[:, :3, :], p_num)  # d|p|^2/dq = 2 J_v^T p
    np.testing.assert_allclose(g, expected, atol=1e-10)


def test_rejects_unsupported_joint_and_unknown_frame():
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "float")
    with pytest.raises(InputError, match="float"):
        SymbolicKinematics(model)
    with pytest.raises(InputError, match="no_such_frame"):
        SymbolicKinematics(load_robot("panda"), frame="no_such_frame")


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_joint_frames_and_points_are_pinocchios_joint_placements(name):
    """``joint_frames`` (what the collision rows share per knot) and ``joint_points`` give
    Pinocchio's ``oMi`` of every joint, and points on them, to 1e-12."""
    robot = load_robot(name)
    model = robot.model
    kin = SymbolicKinematics(model)
    joints = list(range(1, model.njoints))
    point = np.array([0.03, -0.02, 0.05])
    frames = kin.joint_frames(joints)
    points = kin.joint_points([(j, point) for j in joints])
    data = model.createData()
    for q in _random_configurations(model, 20, seed=3):
        pin.forwardKinematics(model, data, q)
        f = np.asarray(frames(q))
        got = np.asarray(points(q))
        for c, j in enumerate(joints):
            rot, p = data.oMi[j].rotation, data.oMi[j].translation
            assert np.allclose(f[:9, c].reshape(3, 3, order="F"), rot, atol=1e-12)
            assert np.allclose(f[9:, c], p, atol=1e-12)
            assert np.allclose(got[:, c], rot @ point + p, atol=1e-12)
