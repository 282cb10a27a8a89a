"""ROS bags: tests write ROS 1 bags and ROS 2 bags (sqlite3 and mcap) with rosbags' own writers
and read them back; every pose message type, topic and frame choice, and broken bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from readers_truth import assert_same_poses, truth
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tacit.core.errors import InputError
from tacit.perception.readers import ReadOptions, read_demo, read_recording

T, P, Q = truth()
EPOCH = 1_700_000_000_000_000_000  # [ns] stamps are absolute: the demo starts at t = 0
STORAGES = ("ros1", "sqlite3", "mcap")


def typestore(storage: str):
    if storage == "ros1":
        ts = get_typestore(Stores.ROS1_NOETIC)
        ts.register(
            get_types_from_msg(
                "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
            )
        )
        return ts
    return get_typestore(Stores.ROS2_HUMBLE)


class Messages:
    """Builds the pose message types of one type store from (stamp, position, quaternion)."""

    def __init__(self, ts):
        self.ts = ts
        self.types = ts.types

    def header(self, ns: int, frame: str = "world"):
        time = self.types["builtin_interfaces/msg/Time"](ns // 10**9, ns % 10**9)
        fields = self.types["std_msgs/msg/Header"].__dataclass_fields__
        if "seq" in fields:
            return self.types["std_msgs/msg/Header"](0, time, frame)
        return self.types["std_msgs/msg/Header"](time, frame)

    def pose(self, p, q):
        g = self.types
        return g["geometry_msgs/msg/Pose"](
            g["geometry_msgs/msg/Point"](*p), g["geometry_msgs/msg/Quaternion"](*q)
        )

    def transform(self, ns, p, q, child):
        g = self.types
        tr = g["geometry_msgs/msg/Transform"](
            g["geometry_msgs/msg/Vector3"](*p), g["geometry_msgs/msg/Quaternion"](*q)
        )
        return g["geometry_msgs/msg/TransformStamped"](self.header(ns), child, tr)

    def make(self, msgtype: str, ns: int, p, q):
        g = self.types
        if msgtype == "geometry_msgs/msg/PoseStamped":
            return g[msgtype](self.header(ns), self.pose(p, q))
        if msgtype == "geometry_msgs/msg/Pose":
            return self.pose(p, q)
        if msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
            cov = g["geometry_msgs/msg/PoseWithCovariance"](self.pose(p, q), np.zeros(36))
            return g[msgtype](self.header(ns), cov)
        if msgtype == "nav_msgs/msg/Odometry":
            cov = g["geometry_msgs/msg/PoseWithCovariance"](self.pose(p, q), np.zeros(36))
            twist = g["geometry_msgs/msg/TwistWithCovariance"](
                g["geometry_msgs/msg/Twist"](
                    g["geometry_msgs/msg/Vector3"](0, 0, 0), g["geometry_msgs/msg/Vector3"](0, 0, 0)
                ),
                np.zeros(36),
            )
            return g[msgtype](self.header(ns), "object", cov, twist)
        if msgtype == "geometry_msgs/msg/TransformStamped":
            return self.transform(ns, p, q, "object")
        if msgtype == "tf2_msgs/msg/TFMessage":
            other = self.transform(ns, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0), "camera")
            return g[msgtype]([other, self.transform(ns, p, q, "object")])
        raise KeyError(msgtype)


def write_bag(path: Path, storage: str, topics: dict[str, str], stamps=None, extra=(), poses=None):
    """A bag with one message per truth sample on each topic ({topic: msgtype}); ``extra``:
    (topic, msgtype) pairs of other types (one empty-ish message each); ``poses``: (t, p, q)
    instead of the module's truth."""
    t, p, q = poses if poses is not None else (T, P, Q)
    ts = typestore(storage)
    build = Messages(ts)
    received = EPOCH + np.round(t * 1e9).astype(np.int64) + 3_000_000  # 3 ms after the stamp
    stamps = received - 3_000_000 if stamps is None else stamps
    if storage == "ros1":
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), ts.serialize_cdr
    with writer:
        conns = {t: writer.add_connection(t, m, typestore=ts) for t, m in topics.items()}
        for topic, msgtype in extra:
            c = writer.add_connection(topic, msgtype, typestore=ts)
            msg = ts.types[msgtype](*[] if msgtype == "std_msgs/msg/Empty" else ["hello"])
            writer.write(c, int(stamps[0]), serialize(msg, msgtype))
        for k, ns in enumerate(stamps):
            for topic, msgtype in topics.items():
                msg = build.make(msgtype, int(ns), p[k], q[k])
                writer.write(conns[topic], int(received[k]), serialize(msg, msgtype))
    return path


def bag_path(tmp_path, storage, name="run"):
    return tmp_path / (f"{name}.bag" if storage == "ros1" else name)


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize(
    "msgtype",
    [
        "geometry_msgs/msg/PoseStamped",
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        "geometry_msgs/msg/TransformStamped",
        "nav_msgs/msg/Odometry",
    ],
)
def test_stamped_pose_messages_round_trip(tmp_path, storage, msgtype):
    path = write_bag(bag_path(tmp_path, storage), storage, {"/object": msgtype})
    rec = read_recording(path)
    # float64 stamps relative to the first: exact to the nanosecond
    assert_same_poses(rec.trajectory, T - T[0], P, Q, atol=1e-12, t_atol=1e-9)
    assert rec.t_origin == pytest.approx(EPOCH * 1e-9, abs=1e-6)
    assert rec.units == "m" and rec.reader == "ROS bag"


@pytest.mark.parametrize("storage", STORAGES)
def test_tf_needs_the_child_frame(tmp_path, storage):
    path = write_bag(bag_path(tmp_path, storage), storage, {"/tf": "tf2_msgs/msg/TFMessage"})
    with pytest.raises(InputError, match="camera, object: choose one with --frame") as err:
        read_demo(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)
    traj = read_demo(path, ReadOptions(frame="object"))
    assert_same_poses(traj, T - T[0], P, Q, atol=1e-12)
    with pytest.raises(InputError, match="no transform of frame tool"):
        read_demo(path, ReadOptions(frame="tool"))


@pytest.mark.parametrize("storage", STORAGES)
def test_pose_without_header_uses_receive_times(tmp_path, storage):
    path = write_bag(bag_path(tmp_path, storage), storage, {"/p": "geometry_msgs/msg/Pose"})
    rec = read_recording(path)
    assert_same_poses(rec.trajectory, T - T[0], P, Q, atol=1e-12)
    assert any("no header" in n for n in rec.notes)


@pytest.mark.parametrize("storage", STORAGES)
def test_several_pose_topics_need_topic(tmp_path, storage):
    topics = {"/a": "geometry_msgs/msg/PoseStamped", "/b": "nav_msgs/msg/Odometry"}
    extra = [("/chatter", "std_msgs/msg/String")]
    path = write_bag(bag_path(tmp_path, storage), storage, topics, extra=extra)
    with pytest.raises(InputError) as err:
        read_demo(path)
    message = str(err.value)
    assert "/a (PoseStamped), /b (Odometry)" in message and "--topic" in message
    assert "/chatter" not in message and "\n" not in message
    assert_same_poses(read_demo(path, ReadOptions(topic="/b")), T - T[0], P, Q, atol=1e-12)
    with pytest.raises(InputError, match="no topic /c"):
        read_demo(path, ReadOptions(topic="/c"))
    with pytest.raises(InputError, match="/chatter is std_msgs/msg/String"):
        read_demo(path, ReadOptions(topic="/chatter"))


def test_no_pose_topic_lists_the_topics(tmp_path):
    path = write_bag(tmp_path / "s.bag", "ros1", {}, extra=[("/chatter", "std_msgs/msg/String")])
    with pytest.raises(InputError, match=r"no pose topic .* its topics: /chatter"):
        read_demo(path)


def test_unordered_and_repeated_stamps(tmp_path):
    stamps = EPOCH + np.round(T * 1e9).astype(np.int64)
    stamps[[10, 11]] = stamps[[11, 10]]  # published out of order
    stamps[20] = stamps[19]  # a repeated stamp
    path = write_bag(tmp_path / "o.bag", "ros1", {"/p": "geometry_msgs/msg/PoseStamped"}, stamps)
    rec = read_recording(path)
    keep = np.setdiff1d(np.arange(len(T)), [20])
    order = keep.copy()
    order[[10, 11]] = [11, 10]
    assert_same_poses(rec.trajectory, T[keep] - T[0], P[order], Q[order], atol=1e-12)
    assert any("sorted" in n for n in rec.notes) and any("repeat" in n for n in rec.notes)


def test_a_long_run_needs_units_even_in_metres(tmp_path):
    """A bag says metres (REP 103), yet a 20 m run without --units is refused like any other
    source: --units m says it is right."""
    topics = {"/odom": "nav_msgs/msg/Odometry"}
    path = write_bag(tmp_path / "far.bag", "ros1", topics, poses=(T, 100 * P, Q))
    with pytest.raises(InputError, match=r"span .* m \(ROS \(REP 103\) says m\).*--units mm"):
        read_demo(path)
    assert read_demo(path, ReadOptions(units="m")).position.max() > 10


@pytest.mark.parametrize("storage", STORAGES)
def test_truncated_and_garbage_bags_are_one_line_errors(tmp_path, storage):
    path = write_bag(bag_path(tmp_path, storage), storage, {"/p": "geometry_msgs/msg/PoseStamped"})
    files = [path] if storage == "ros1" else [f for f in path.iterdir() if f.suffix != ".yaml"]
    for f in files:
        data = f.read_bytes()
        f.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="not a readable ROS bag") as err:
        read_demo(path)
    assert "\n" not in str(err.value) and str(err.value).startswith(str(path))
    garbage = tmp_path / (
        "g.bag" if storage == "ros1" else f"g.{'db3' if storage == 'sqlite3' else 'mcap'}"
    )
    garbage.write_bytes(b"\x00not a bag" * 100)
    with pytest.raises(InputError, match="not a readable ROS bag"):
        read_demo(garbage)


def test_convert_a_bag_from_the_command_line(tmp_path, capsys):
    from tacit.cli import main
    from tacit.core.trajectory import Trajectory

    path = write_bag(tmp_path / "run", "mcap", {"/p": "geometry_msgs/msg/PoseStamped"})
    out = tmp_path / "demo.csv"
    assert main(["convert", str(path), "--out", str(out)]) == 0
    assert "read 200 poses" in capsys.readouterr().out
    assert_same_poses(Trajectory.read(out), T - T[0], P, Q, atol=1e-9)
    both = write_bag(
        tmp_path / "two.bag",
        "ros1",
        {"/a": "geometry_msgs/msg/PoseStamped", "/b": "geometry_msgs/msg/PoseStamped"},
    )
    out2 = tmp_path / "two.csv"
    assert main(["convert", str(both), "--out", str(out2)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/a (PoseStamped), /b (PoseStamped)" in err
    assert not out2.exists()
    assert main(["convert", str(both), "--topic", "/b", "--out", str(out2)]) == 0
    assert_same_poses(Trajectory.read(out2), T - T[0], P, Q, atol=1e-9)
