"""The independent checker against hand-computed answers for constructed trajectories.

The object path: ``x(t) = x0 + A sin(w t)`` along the world x axis while the object turns about
the world z axis by ``yaw(t) = B sin(w t)``, one period (4 s) at 100 Hz, realised on the Panda by
accurate IK; so every figure has a closed form: peak speed ``A w``, peak rate ``B w``, path
length ``4 A``, and so on.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.features.spec import (
    AngularVelocity,
    ConstantSpeed,
    Direction,
    OrientationHold,
    Plane,
    Shaking,
    SpecPose,
    SpeedLimit,
    SurfaceContact,
    TaskSpec,
    Waypoint,
)
from tacit.reconstruction.cloning import CloningConfig, clone
from tacit.reconstruction.metrics import (
    Checker,
    comparison_table,
    metrics_document,
    shaking_figures,
)

A = 0.05  # [m] amplitude along x
B = 0.2  # [rad] yaw amplitude about z
W = 2 * np.pi / 4.0  # [rad/s] one period in 4 s
RATE = 100.0  # [Hz]
P0 = np.array([0.45, 0.0, 0.25])  # [m] the Panda's home object position
ACCURATE = CloningConfig(iterations=60, tolerance=1e-10, null_space_gain=0.0, damping=1e-8)


@pytest.fixture(scope="module")
def trajectory(robot):
    t = np.arange(0.0, 4.0 + 0.5 / RATE, 1.0 / RATE)
    position = P0 + np.outer(A * np.sin(W * t), [1.0, 0.0, 0.0])
    quat = Rotation.from_rotvec(np.outer(B * np.sin(W * t), [0.0, 0.0, 1.0])).as_quat()
    result = clone(robot, Trajectory(t, position, quat), ACCURATE)
    assert result.position_error.max() < 1e-7 and result.orientation_error.max() < 1e-6
    return result.t, result.q


def _spec(constraints) -> TaskSpec:
    pose = SpecPose(tuple(P0), (0.0, 0.0, 0.0, 1.0))
    return TaskSpec(4.0, pose, pose, tuple(constraints))


def _path(t0, t1):
    t = np.linspace(t0, t1, 20)
    return tuple((ti, P0[0] + A * np.sin(W * ti), P0[1], P0[2]) for ti in t)


def test_every_kind_against_closed_forms(robot, trajectory):
    peak_speed = A * W  # [m/s]
    spec = _spec(
        [
            # the trough x0 - A is A + 0.03 from a point 3 cm ahead of x0
            Waypoint(
                id="w", t_start=0.0, t_end=4.0, position=tuple(P0 + [0.03, 0, 0]), tolerance=0.01
            ),  # fmt: skip
            Waypoint(
                id="w_held",
                t_start=0.0,
                t_end=0.0,
                position=tuple(P0),
                tolerance=0.001,
                orientation=(0.0, 0.0, 0.0, 1.0),
                orientation_tolerance=0.01,
            ),  # fmt: skip
            SurfaceContact(
                id="s",
                t_start=0.0,
                t_end=4.0,
                plane=Plane((0.0, 0.0, 1.0), (0.0, 0.0, 0.2)),
                offset=0.045,
                path=_path(0.0, 4.0),
            ),  # fmt: skip
            SpeedLimit(id="v", t_start=0.0, t_end=4.0, max_speed=0.8 * peak_speed),
            SpeedLimit(id="v_ok", t_start=0.0, t_end=4.0, max_speed=0.97 * peak_speed),
            ConstantSpeed(id="c", t_start=0.0, t_end=0.5, speed=peak_speed),
            Direction(id="d", t_start=0.1, t_end=0.8, direction=(math.cos(0.2), math.sin(0.2), 0)),
            OrientationHold(
                id="o", t_start=0.0, t_end=4.0, orientation=(0, 0, 0, 1), tolerance=0.1
            ),  # fmt: skip
            AngularVelocity(id="a", t_start=0.0, t_end=0.5, axis=(0, 0, 1), rate=B * W),
        ]
    )
    result = Checker(robot, spec).evaluate(*trajectory, solve_time=0.25)
    by_id = {c["id"]: c for c in result["constraints"]}

    w = by_id["w"]
    assert w["waypoint_error"] == pytest.approx(A + 0.03, abs=1e-6) and not w["held"]
    held = by_id["w_held"]  # zero-length interval: judged at t = 0, exactly on the waypoint
    assert held["samples"] == 1 and held["waypoint_error"] < 1e-6 and held["held"]
    assert held["orientation_error"] < 1e-6

    s = by_id["s"]
    assert s["surface_distance_error"] == pytest.approx(0.005, abs=1e-6) and not s["held"]
    assert s["path_error"] < 2e-3  # the path is sampled at 20 points, linearly interpolated

    v = by_id["v"]
    assert v["peak_speed"] == pytest.approx(peak_speed, rel=1e-4)
    assert v["speed_limit_excess"] == pytest.approx(0.2 * peak_speed, rel=1e-3) and not v["held"]
    v_ok = by_id["v_ok"]  # 3 % over the limit is within the 5 % band: held, excess still shown
    assert v_ok["held"] and v_ok["speed_limit_excess"] == pytest.approx(0.03 * peak_speed, rel=5e-3)

    c = by_id["c"]  # the speed falls from A w to A w cos(pi / 4)
    assert c["constant_speed_error"] == pytest.approx(1 - math.cos(W * 0.5), abs=1e-4)
    assert not c["held"]

    d = by_id["d"]
    assert d["direction_error"] == pytest.approx(0.2, abs=1e-6) and not d["held"]  # > 10 deg

    o = by_id["o"]
    assert o["max_angle"] == pytest.approx(B, abs=1e-6)
    assert o["orientation_error"] == pytest.approx(B - 0.1, abs=1e-6) and not o["held"]

    a = by_id["a"]
    assert a["axis_error"] < 1e-4
    assert a["rate_error"] == pytest.approx(1 - math.cos(W * 0.5), abs=1e-4) and not a["held"]

    assert result["held"] == 2 and result["total"] == 9 and not result["all_held"]
    assert result["path_length"] == pytest.approx(4 * A, rel=1e-4)
    assert result["duration"] == pytest.approx(4.0) and result["samples"] == 401
    assert result["start"]["position_error"] < 1e-6 and result["goal"]["position_error"] < 1e-6
    assert result["solve_time"] == 0.25
    assert result["joint_limits"]["violations"] == 0
    assert result["velocity_limits"]["violations"] == 0


def test_joint_limit_velocity_limit_and_jerk_figures(robot):
    checker = Checker(robot, _spec([]))
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    q = np.tile(robot.q_home, (len(t), 1))
    q[50, 0] = robot.upper[0] + 0.05  # one sample 0.05 rad past the upper limit
    q[60, 2] = robot.lower[2] - 0.02
    result = checker.evaluate(t, q)
    assert result["joint_limits"]["max_violation"] == pytest.approx(0.05, abs=1e-12)
    assert result["joint_limits"]["violations"] == 2

    # joint 1 at a constant velocity 0.3 rad/s above its limit: every sample violates by 0.3
    q = np.tile(robot.q_home, (len(t), 1))
    speed = robot.velocity_limit[1] + 0.3
    q[:, 1] = -1.0 + speed * t
    result = checker.evaluate(t, q)
    assert result["velocity_limits"]["max_violation"] == pytest.approx(0.3, abs=1e-9)
    assert result["velocity_limits"]["violations"] == len(t)
    assert result["jerk"] < 1e-6  # a linear joint motion has no jerk

    # a cubic q = k t^3 / 6 on one joint: third derivative k, RMS over nq joints k / sqrt(nq)
    k = 2.0  # [rad/s^3]
    q = np.tile(robot.q_home, (len(t), 1))
    q[:, 3] += k * t**3 / 6.0
    result = checker.evaluate(t, q)
    assert result["jerk"] == pytest.approx(k / math.sqrt(robot.nq), rel=0.05)
    assert result["max_joint_acceleration"] == pytest.approx(k * t[-1], rel=0.01)  # edge error


def test_shaking_frequency_and_amplitude():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 2.0, 1.0 / 30.0)
    x = 0.3 + 0.02 * t + 0.008 * np.sin(2 * np.pi * 3.2 * t + 0.4)  # drift + 3.2 Hz, 8 mm
    frequency, amplitude = shaking_figures(t, x)
    assert frequency == pytest.approx(3.2, rel=0.02)
    assert amplitude == pytest.approx(0.008, rel=0.05)
    noisy = x + rng.normal(0.0, 0.001, len(t))
    frequency, amplitude = shaking_figures(t, noisy)
    assert frequency == pytest.approx(3.2, rel=0.03)
    assert amplitude == pytest.approx(math.hypot(0.008, math.sqrt(2) * 0.001), rel=0.1)
    assert shaking_figures(t[:5], x[:5]) == (None, None)


def test_shaking_constraint_on_a_robot(robot):
    t = np.arange(0.0, 2.0, 1.0 / 50.0)
    position = P0 + np.outer(0.01 * np.sin(2 * np.pi * 3.0 * t), [0.0, 1.0, 0.0])
    demo = Trajectory(t, position, np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1)))
    cloned = clone(robot, demo, ACCURATE)
    spec = _spec(
        [
            Shaking(id="sh", t_start=0.0, t_end=2.0, frequency=3.0, amplitude=0.01, axis=(0, 1, 0)),
            Shaking(
                id="slow", t_start=0.0, t_end=2.0, frequency=2.0, amplitude=0.01, axis=(0, 1, 0)
            ),  # fmt: skip
        ]
    )
    result = Checker(robot, spec).evaluate(cloned.t, cloned.q)
    sh, slow = result["constraints"]
    assert sh["held"] and sh["frequency_error"] < 0.02 and sh["amplitude_error"] < 0.03
    assert not slow["held"] and slow["frequency_error"] == pytest.approx(0.5, abs=0.02)


def test_metrics_document_keys_and_json(robot, trajectory):
    spec = _spec([SpeedLimit(id="v", t_start=0.0, t_end=4.0, max_speed=0.1)])
    t, q = trajectory
    doc = metrics_document(
        robot, spec.to_dict(), {"optimized": (t, q, 0.5), "cloned": (t, q, None)}
    )
    assert doc["robot"] == "panda" and doc["ee_frame"] == "panda_hand_tcp"
    np.testing.assert_allclose(doc["grasp"], [0, 0, 0, 1, 0, 0, 0], atol=1e-12)  # pi about x
    np.testing.assert_allclose(doc["base"], [0, 0, 0, 0, 0, 0, 1], atol=1e-12)
    assert doc["joint_names"] == robot.joint_names
    for method in ("optimized", "cloned"):
        entry = doc[method]
        for key in ("constraints", "joint_limits", "velocity_limits", "jerk", "duration",
                    "solve_time", "path_length", "held", "total"):  # fmt: skip
            assert key in entry, f"{method}: missing {key}"
    assert doc["cloned"]["solve_time"] is None
    json.dumps(doc, allow_nan=False)  # strict JSON: no NaN or numpy types
    table = comparison_table(doc)
    assert "v" in table and "speed_limit" in table and "held" in table


def test_a_urdf_robot_is_named_by_its_path(robot, trajectory):
    from tacit.robots.registry import load_robot as load

    by_path = load(str(robot.urdf))
    t, q = trajectory
    doc = metrics_document(by_path, _spec([]), {"optimized": (t, q, None)})
    assert doc["robot"] == str(robot.urdf) and doc["ee_frame"] == "panda_hand_tcp"
    assert load(doc["robot"], ee_frame=doc["ee_frame"]).nq == robot.nq


def test_bad_joint_trajectories_are_input_errors(robot):
    checker = Checker(robot, _spec([]))
    with pytest.raises(InputError, match=r"\(3, 7\)"):
        checker.evaluate(np.arange(3.0), np.zeros((3, 6)))
    with pytest.raises(InputError, match="increasing"):
        checker.evaluate(np.array([0.0, 1.0, 1.0]), np.zeros((3, 7)))


def test_a_moved_waypoint_shows_in_the_error(robot, trajectory):
    """At t = 1 s the object is at its crest x0 + A; moving the waypoint 5 cm costs 5 cm."""
    crest = P0 + [A, 0.0, 0.0]
    spec = _spec(
        [
            Waypoint(
                id="as_demonstrated",
                t_start=0.95,
                t_end=1.05,
                position=tuple(crest),
                tolerance=0.01,
            ),  # fmt: skip
            Waypoint(
                id="moved",
                t_start=0.95,
                t_end=1.05,
                position=tuple(crest + [0, 0.05, 0]),
                tolerance=0.01,
            ),  # fmt: skip
        ]
    )
    same, moved = Checker(robot, spec).evaluate(*trajectory)["constraints"]
    expected = A * (1 - math.cos(W * 0.05))
    assert same["held"] and same["waypoint_error"] == pytest.approx(expected, abs=1e-6)
    assert not moved["held"]
    assert moved["waypoint_error"] == pytest.approx(math.hypot(0.05, expected), abs=1e-6)
