"""Naive cloning: IK tracking of known reachable paths, joint limits, noise and gaps."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.reconstruction.cloning import CloningConfig, clone, ee_targets, solve_ik
from tacit.robots.registry import load_robot


def _joint_space_demo(robot, duration=6.0, rate=30.0, amplitude=0.25, seed=0):
    """A smooth joint trajectory around home and the object path it produces (ground truth)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    freq = rng.uniform(0.05, 0.2, robot.nq)  # [Hz]
    phase = rng.uniform(0, 2 * np.pi, robot.nq)
    q = robot.q_home + amplitude * (np.sin(2 * np.pi * freq * t[:, None] + phase) - np.sin(phase))
    q = np.clip(q, robot.lower, robot.upper)
    object2world = robot.object_placements(q)
    quat = Rotation.from_matrix(object2world[:, :3, :3]).as_quat()
    return Trajectory(t, object2world[:, :3, 3], quat, source="joint-space demo"), q


@pytest.mark.parametrize("name", ["panda", "ur5", "z1"])
def test_clone_tracks_a_reachable_path_within_limits(name):
    robot = load_robot(name)
    demo, _ = _joint_space_demo(robot)
    result = clone(robot, demo)
    assert result.q.shape == (len(demo), robot.nq)
    np.testing.assert_array_equal(result.t, demo.t)
    assert robot.within_limits(result.q).all()
    # independent check of the tracking error by Pinocchio FK of the returned joints
    achieved = robot.object_placements(result.q)
    err = np.linalg.norm(achieved[:, :3, 3] - demo.position, axis=1)
    assert err.max() < 1e-3, f"{name}: worst tracking error {err.max() * 1e3:.3f} mm"
    angle = Rotation.from_matrix(achieved[:, :3, :3]).inv() * demo.rotation
    assert angle.magnitude().max() < 1e-3
    np.testing.assert_allclose(result.position_error, err, atol=1e-12)
    assert result.residual.shape == (len(demo), 2)


def test_clone_follows_the_noise_of_the_raw_demo():
    robot = load_robot("panda")
    demo, _ = _joint_space_demo(robot, seed=1)
    rng = np.random.default_rng(2)
    sigma = 0.0025  # [m] tracker jitter
    noisy = Trajectory(demo.t, demo.position + rng.normal(0, sigma, demo.position.shape), demo.quat)
    result = clone(robot, noisy)
    achieved = robot.object_placements(result.q)[:, :3, 3]
    assert np.linalg.norm(achieved - noisy.position, axis=1).max() < 1e-3  # tracks the noise
    deviation = np.linalg.norm(achieved - demo.position, axis=1)  # so it is off the clean path
    assert np.sqrt(np.mean(deviation**2)) == pytest.approx(np.sqrt(3) * sigma, rel=0.15)


def test_clone_keeps_joint_limits_when_the_demo_is_out_of_reach():
    robot = load_robot("panda")
    demo, _ = _joint_space_demo(robot, duration=3.0)
    far = Trajectory(demo.t, demo.position + [1.5, 0.0, 0.0], demo.quat)  # 1.5 m further out
    result = clone(robot, far)
    assert robot.within_limits(result.q).all()
    assert result.position_error.min() > 0.3  # it cannot get there, and says so


def test_clone_skips_gaps_and_refuses_empty_demos():
    robot = load_robot("ur5")
    demo, _ = _joint_space_demo(robot, duration=2.0)
    valid = np.ones(len(demo), bool)
    valid[10:20] = False
    result = clone(robot, Trajectory(demo.t, demo.position, demo.quat, valid))
    np.testing.assert_array_equal(result.t, demo.t[valid])
    with pytest.raises(InputError, match="fewer than 2"):
        clone(robot, Trajectory(demo.t[:1], demo.position[:1], demo.quat[:1]))


def test_solve_ik_reaches_a_forward_kinematics_pose():
    robot = load_robot("xarm7")
    rng = np.random.default_rng(5)
    q_true = np.clip(robot.q_home + rng.uniform(-0.4, 0.4, robot.nq), robot.lower, robot.upper)
    ee2world = robot.ee_placements(q_true)[0]
    q, pos_err, rot_err = solve_ik(robot, ee2world, config=CloningConfig(first_iterations=500))
    assert pos_err < 2e-5 and rot_err < 1e-4
    np.testing.assert_allclose(robot.ee_placements(q)[0], ee2world, atol=1e-4)


def test_ee_targets_undo_the_grasp_and_the_base():
    base = pin.SE3(pin.utils.rotate("z", 0.3), np.array([0.2, 0.1, 0.0]))
    robot = load_robot("panda", base=base)
    q = robot.q_home[None]
    object2world = robot.object_placements(q)
    ee2base = ee_targets(robot, object2world)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q[0])
    np.testing.assert_allclose(ee2base[0], data.oMf[robot.ee_frame_id].homogeneous, atol=1e-12)


def test_clone_times_count_from_the_demo_start():
    robot = load_robot("panda")
    demo, _ = _joint_space_demo(robot, duration=1.0)
    shifted = Trajectory(demo.t + 1234.5, demo.position, demo.quat)
    result = clone(robot, shifted)
    np.testing.assert_allclose(result.t, demo.t, atol=1e-9)
