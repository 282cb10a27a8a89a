"""tacit export: a replay at a controller's rate (CSV, ROS 2 YAML, ROS 2 bag), limits checked."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from tacit.cli import main
from tacit.reconstruction import export
from tacit.reconstruction.io import write_joint_csv
from tacit.robots.registry import load_robot

DURATION = 2.0  # [s]
KNOT_RATE = 20.0  # [Hz]


def _min_jerk(robot, duration: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """A minimum-jerk move from home by ``reach`` [rad] on every joint, at the knot rate."""
    t = np.linspace(0.0, duration, int(round(duration * KNOT_RATE)) + 1)
    s = t / duration
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    step = reach * np.array([1.0, -0.5, 0.8, 0.6, -1.0, 0.7, 1.0])[: robot.nq]
    return t, robot.q_home + np.outer(shape, step)


def _folder(tmp_path, robot, t, q, payload: float = 0.0, name: str = "rec"):
    folder = tmp_path / name
    folder.mkdir()
    write_joint_csv(folder / "optimized.csv", t, q, robot.joint_names)
    metrics = {
        "robot": "panda",
        "ee_frame": robot.ee_frame,
        "grasp": list(pin.SE3ToXYZQUAT(robot.grasp)),
        "base": [0.1, -0.2, 0.0, 0.0, 0.0, 0.0, 1.0],
        "payload": payload,
        "methods": ["optimized"],
    }
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return folder


@pytest.fixture(scope="module")
def replay(robot):
    return _min_jerk(robot, DURATION, 0.3)


def test_csv_columns_rest_to_rest_and_through_the_knots(tmp_path, robot, replay, capsys):
    t, q = replay
    folder = _folder(tmp_path, robot, t, q, payload=1.0)
    out = tmp_path / "traj.csv"
    assert main([
        "export", str(folder), "--format", "csv", "--rate", "1000", "--out", str(out)
    ]) == 0  # fmt: skip
    assert "2001 samples at 1000 Hz" in capsys.readouterr().out
    header = out.read_text().splitlines()[0].split(",")
    names = robot.joint_names
    assert header == ["t", *names, *[f"{n}.vel" for n in names],
                      *[f"{n}.acc" for n in names], *[f"{n}.effort" for n in names]]  # fmt: skip
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    nq = robot.nq
    ts, qs, qd, qdd, tau = (table[:, 0], table[:, 1 : 1 + nq], table[:, 1 + nq : 1 + 2 * nq],
                            table[:, 1 + 2 * nq : 1 + 3 * nq], table[:, 1 + 3 * nq :])  # fmt: skip
    assert np.allclose(np.diff(ts), 1e-3, atol=1e-9) and ts[-1] == pytest.approx(DURATION)
    # through every knot (every 50th sample at 1 kHz), at rest at both ends
    assert np.abs(qs[::50] - q).max() < 1e-9
    assert np.abs(qd[[0, -1]]).max() < 1e-9 and np.abs(qdd[[0, -1]]).max() < 1e-9
    # the velocity column is the derivative of the position column
    fd = np.gradient(qs, ts, axis=0)
    assert np.abs(fd[5:-5] - qd[5:-5]).max() < 1e-4
    # efforts: Pinocchio's RNEA of that state with 1 kg at the object frame (gravity unturned:
    # the base is only shifted)
    loaded = pin.Model(robot.model)
    f = robot.model.frames[robot.ee_frame_id]
    point = (f.placement * robot.grasp).translation
    loaded.inertias[f.parentJoint] += pin.Inertia(1.0, point, np.zeros((3, 3)))
    data = loaded.createData()
    for i in (0, 700, 1500):
        ref = pin.rnea(loaded, data, qs[i], qd[i], qdd[i])
        assert np.allclose(tau[i], ref, atol=1e-6)


def test_yaml_is_a_ros2_joint_trajectory(tmp_path, robot, replay):
    import yaml

    t, q = replay
    folder = _folder(tmp_path, robot, t, q)
    out = tmp_path / "traj.yaml"
    assert (
        main(["export", str(folder), "--format", "yaml", "--rate", "100", "--out", str(out)]) == 0
    )
    doc = yaml.safe_load(out.read_text())
    assert list(doc) == ["header", "joint_names", "points"]
    assert doc["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert doc["joint_names"] == robot.joint_names
    assert len(doc["points"]) == 201
    p = doc["points"][150]
    assert list(p) == ["positions", "velocities", "accelerations", "effort", "time_from_start"]
    assert p["time_from_start"] == {"sec": 1, "nanosec": 500_000_000}
    assert np.allclose(p["positions"], q[30], atol=1e-12)  # 1.5 s is knot 30


def test_bag_holds_the_one_message(tmp_path, robot, replay):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    t, q = replay
    folder = _folder(tmp_path, robot, t, q)
    out = tmp_path / "traj_bag"
    argv = ["export", str(folder), "--format", "bag", "--rate", "500", "--out", str(out),
            "--topic", "/arm/joint_trajectory"]  # fmt: skip
    assert main(argv) == 0
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(out) as reader:
        messages = list(reader.messages())
        assert [c.topic for c in reader.connections] == ["/arm/joint_trajectory"]
    assert len(messages) == 1
    connection, _, raw = messages[0]
    msg = store.deserialize_cdr(raw, connection.msgtype)
    assert list(msg.joint_names) == robot.joint_names
    assert len(msg.points) == 1001
    last = msg.points[-1]
    assert (last.time_from_start.sec, last.time_from_start.nanosec) == (2, 0)
    assert np.allclose(last.positions, q[-1], atol=1e-12)
    assert np.abs(last.velocities).max() < 1e-9


def test_a_replay_over_a_limit_names_the_joint_and_the_time(tmp_path, robot, capsys):
    t, q = _min_jerk(robot, 1.2, 1.5)  # 1.5 rad in 1.2 s: peak 2.34 rad/s > 2.175 (joint 1)
    folder = _folder(tmp_path, robot, t, q)
    out = tmp_path / "fast.csv"
    code = main(["export", str(folder), "--format", "csv", "--rate", "1000", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "joint panda_joint1 exceeds its velocity limit at t = " in err
    assert not out.exists()
    exported = export.sample(robot, t, q, 1000.0)
    with pytest.raises(export.InputError, match=r"t = \d\.\d{4} s"):
        export.check_limits(exported, export.robot_limits(robot))


def test_panda_jerk_limits_are_the_datasheet_s(robot):
    from tacit.reconstruction.problem import OptimizerOptions

    assert np.allclose(export.jerk_limits(robot), [7500, 3750, 5000, 6250, 7500, 10000, 10000])
    assert export.DEFAULT_ACCELERATION == OptimizerOptions().acceleration_limit
    ur5 = export.robot_limits(load_robot("ur5"))
    assert np.all(ur5.jerk == export.DEFAULT_JERK_LIMIT) and np.all(ur5.acceleration == 10.0)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--method", "dmp"], "no replay of method 'dmp' here"),
        (["--rate", "5"], "below the replay's own 20 Hz"),
        (["--rate", "0"], "expected a positive rate"),
        (["--rate", "nan"], "expected a positive rate"),
    ],
)
def test_bad_requests_are_one_line_exit_2(tmp_path, robot, replay, capsys, extra, message):
    t, q = replay
    folder = _folder(tmp_path, robot, t, q)
    out = tmp_path / "x.csv"
    argv = ["export", str(folder), "--format", "csv", "--rate", "1000", "--out", str(out)]
    if extra[0] == "--rate":
        argv[argv.index("--rate") + 1] = extra[1]
    else:
        argv += extra
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_the_bag_definition_is_the_typestore_own():
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    msgdef, _ = store.generate_msgdef(export.JOINT_TRAJECTORY, ros_version=2)
    assert export.JOINT_TRAJECTORY_MSGDEF == msgdef
    assert export.JOINT_TRAJECTORY_RIHS01 == store.hash_rihs01(export.JOINT_TRAJECTORY)


@pytest.mark.parametrize(
    "names",
    [("a", "bb", "ccc"), ("joint_1", "joint_2"), tuple(f"panda_joint{i}" for i in range(1, 8))],
)
def test_the_bag_message_is_byte_identical_to_rosbags_own(names):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    rng = np.random.default_rng(len(names))
    n = len(names)
    t = np.array([0.0, 0.001, 1.5, 2.000000001, 2.5])  # odd and even counts of each layout
    values = [rng.normal(size=(len(t), n)) for _ in range(4)]
    exported = export.Exported(t, values[0], values[1], values[2], values[2], values[3],
                               names, 1000.0)  # fmt: skip
    duration = types["builtin_interfaces/msg/Duration"]
    points = [
        types["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=values[0][i], velocities=values[1][i], accelerations=values[2][i],
            effort=values[3][i], time_from_start=duration(*export._duration(t[i])),
        )
        for i in range(len(t))
    ]  # fmt: skip
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
    )
    message = types[export.JOINT_TRAJECTORY](header=header, joint_names=list(names), points=points)
    assert export.joint_trajectory_cdr(exported) == store.serialize_cdr(
        message, export.JOINT_TRAJECTORY
    )
