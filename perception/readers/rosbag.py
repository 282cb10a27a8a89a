"""ROS 1 bags and ROS 2 bags (sqlite3 or mcap), through the pure-Python ``rosbags``.

Pose messages (``POSE_TYPES``): ``geometry_msgs`` PoseStamped, PoseWithCovarianceStamped,
TransformStamped and Pose, ``nav_msgs/Odometry`` and ``tf2_msgs/TFMessage`` (the transform of
one child frame, ``--frame CHILD``, in its parent frame as published: no chaining). Times are
the message header stamps (nanoseconds since the epoch), starting at 0 at the first pose; a
message without a header (Pose) or with unset stamps uses the bag's receive time. Messages are
ordered by stamp; a repeated stamp keeps its first pose. Positions are metres (REP 103).

Which topic: ``--topic``, else the only pose topic of the bag (``/tf_static`` is not a
trajectory and is only read when named); several pose topics and no ``--topic`` is an error
listing them. ROS 2 bags without message definitions are read with the Humble type store.
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.progress import progress
from tacit.perception.readers.base import ReadOptions, Samples

TF = "tf2_msgs/msg/TFMessage"
POSE_TYPES = {
    "geometry_msgs/msg/PoseStamped": "PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped": "PoseWithCovarianceStamped",
    "geometry_msgs/msg/TransformStamped": "TransformStamped",
    "geometry_msgs/msg/Pose": "Pose",
    "nav_msgs/msg/Odometry": "Odometry",
    TF: "TFMessage",
}
TRANSFORM_TYPES = (TF, "geometry_msgs/msg/TransformStamped")
STATIC_TOPICS = ("/tf_static",)
BAG_SUFFIXES = (".bag", ".db3", ".mcap")


def _pose_of(msgtype: str) -> Callable[[Any], tuple[Any, Any, Any]]:
    """(header or None, position-like, quaternion-like) of one message."""
    if msgtype == "geometry_msgs/msg/PoseStamped":
        return lambda m: (m.header, m.pose.position, m.pose.orientation)
    if msgtype in ("geometry_msgs/msg/PoseWithCovarianceStamped", "nav_msgs/msg/Odometry"):
        return lambda m: (m.header, m.pose.pose.position, m.pose.pose.orientation)
    if msgtype == "geometry_msgs/msg/TransformStamped":
        return lambda m: (m.header, m.transform.translation, m.transform.rotation)
    if msgtype == "geometry_msgs/msg/Pose":
        return lambda m: (None, m.position, m.orientation)
    raise KeyError(msgtype)


class RosbagReader:
    name = "ROS bag"
    options = frozenset({"topic", "frame", "rate", "units"})

    def sniff(self, path: Path) -> bool:
        return _bag_path(path) is not None

    def read(self, path: Path, options: ReadOptions) -> Samples:
        from rosbags.highlevel import AnyReader

        bag = _bag_path(path)
        where = str(path)
        try:
            with AnyReader([bag], default_typestore=_default_typestore()) as reader:
                topic, connections = _choose_topic(reader.connections, options, where)
                return _read_topic(reader, topic, connections, options, where)
        except InputError:
            raise
        except _bag_errors() as err:
            reason = " ".join(str(err).split()) or type(err).__name__
            raise InputError(f"not a readable ROS bag ({reason})", where) from err


def _bag_errors() -> tuple[type[BaseException], ...]:
    """What a damaged bag raises inside ``rosbags`` (a truncated or garbled chunk, a malformed
    sqlite database, a length field gone wild): bad input, never an internal error."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    try:  # rosbags reads ROS 2 sqlite3 bags with apsw when it is installed
        from apsw import Error as ApswError
    except ImportError:  # pragma: no cover - apsw is a dependency of rosbags
        ApswError = sqlite3.Error  # noqa: N806
    return (
        AnyReaderError,
        ApswError,
        AssertionError,
        OverflowError,
        MemoryError,
        NotImplementedError,
        Reader1Error,
        Reader2Error,
        SerdeError,
        sqlite3.Error,
        struct.error,
        OSError,
        EOFError,
        ValueError,
        KeyError,
        IndexError,
        UnicodeDecodeError,
    )


def _default_typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _bag_path(path: Path) -> Path | None:
    """What ``rosbags`` opens: a ``.bag``, ``.db3`` or ``.mcap`` file, or a ROS 2 bag folder
    (``metadata.yaml``; a folder holding one storage file and no metadata opens that file)."""
    if path.is_file():
        return path if path.suffix.lower() in BAG_SUFFIXES else None
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return path
        files = [p for p in path.iterdir() if p.suffix.lower() in (".db3", ".mcap")]
        if len(files) == 1:
            return files[0]
    return None


def _choose_topic(connections, options: ReadOptions, where: str):
    by_topic: dict[str, list] = {}
    for c in connections:
        by_topic.setdefault(c.topic, []).append(c)
    kinds = {t: cs[0].msgtype for t, cs in by_topic.items()}
    poses = {t: k for t, k in kinds.items() if k in POSE_TYPES}

    def listing(topics) -> str:
        return ", ".join(f"{t} ({POSE_TYPES.get(kinds[t], kinds[t])})" for t in sorted(topics))

    if options.topic is not None:
        if options.topic not in kinds:
            raise InputError(
                f"no topic {options.topic} in the bag; its pose topics: {listing(poses) or 'none'}",
                where,
            )
        if options.topic not in poses:
            raise InputError(
                f"topic {options.topic} is {kinds[options.topic]}: expected one of "
                + ", ".join(POSE_TYPES.values()),
                where,
            )
        return options.topic, by_topic[options.topic]
    candidates = [t for t in poses if t not in STATIC_TOPICS]
    if options.frame is not None:
        candidates = [t for t in candidates if poses[t] in TRANSFORM_TYPES]
    if not candidates:
        others = ", ".join(f"{t} ({k})" for t, k in sorted(kinds.items())) or "none"
        raise InputError(
            "no pose topic (" + ", ".join(POSE_TYPES.values()) + f") in the bag; its topics: "
            f"{others}",
            where,
        )
    if len(candidates) > 1:
        raise InputError(
            f"{len(candidates)} pose topics: {listing(candidates)}; choose one with --topic",
            where,
        )
    return candidates[0], by_topic[candidates[0]]


def _read_topic(reader, topic: str, connections, options: ReadOptions, where: str) -> Samples:
    msgtype = connections[0].msgtype
    total = sum(c.msgcount for c in connections)
    stamps, received, values, index = [], [], [], []
    frame_ids: set[str] = set()
    messages = progress(reader.messages(connections=connections), f"read {topic}", total)
    if msgtype in TRANSFORM_TYPES:
        children: set[str] = set()
        for k, (c, t_bag, raw) in enumerate(messages):
            msg = reader.deserialize(raw, c.msgtype)
            transforms = msg.transforms if msgtype == TF else [msg]
            for tr in transforms:
                children.add(tr.child_frame_id)
                if options.frame is not None and tr.child_frame_id != options.frame:
                    continue
                _append(stamps, values, tr.header, tr.transform.translation, tr.transform.rotation)
                received.append(t_bag)
                index.append(k)
                frame_ids.add(tr.header.frame_id)
        if options.frame is None and len(children) > 1:
            raise InputError(
                f"{topic} carries the frames {', '.join(sorted(children))}: choose one with "
                "--frame CHILD",
                where,
            )
        if options.frame is not None and not values:
            raise InputError(
                f"no transform of frame {options.frame} on {topic}; its child frames: "
                f"{', '.join(sorted(children)) or 'none'}",
                where,
            )
        child = options.frame or next(iter(children), "")
    else:
        if options.frame is not None:
            raise InputError(
                f"--frame selects a tf child frame, but {topic} is {POSE_TYPES[msgtype]}",
                "--frame",
            )
        pose_of = _pose_of(msgtype)
        for k, (c, t_bag, raw) in enumerate(messages):
            header, p, q = pose_of(reader.deserialize(raw, c.msgtype))
            _append(stamps, values, header, p, q)
            received.append(t_bag)
            index.append(k)
            if header is not None:
                frame_ids.add(header.frame_id)
        child = ""
    if not values:
        raise InputError(f"no messages on {topic}", where)
    return _samples(topic, msgtype, child, frame_ids, stamps, received, values, index, where)


def _append(stamps: list, values: list, header, p, q) -> None:
    stamps.append(
        None if header is None else header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
    )
    values.append((p.x, p.y, p.z, q.x, q.y, q.z, q.w))


def _samples(
    topic, msgtype, child, frame_ids, stamps, received, values, index, where: str
) -> Samples:
    notes = []
    name = POSE_TYPES[msgtype]
    if stamps[0] is None:
        t = np.asarray(received, dtype=np.int64)
        notes.append(f"{topic} ({name}) has no header: times are the bag's receive times")
    else:
        t = np.asarray(stamps, dtype=np.int64)
        if not t.any():
            t = np.asarray(received, dtype=np.int64)
            notes.append(f"{topic}: header stamps are unset (0): times are the bag's receive times")
    data = np.asarray(values, dtype=float)
    index = np.asarray(index)
    order = np.argsort(t, kind="stable")
    if np.any(order != np.arange(len(t))):
        notes.append(
            f"{topic}: {int(np.sum(np.diff(t) < 0))} message(s) out of stamp order, sorted"
        )
    t, data, index = t[order], data[order], index[order]
    repeated = np.flatnonzero(np.diff(t) == 0) + 1
    if len(repeated):
        keep = np.ones(len(t), bool)
        keep[repeated] = False
        t, data, index = t[keep], data[keep], index[keep]
        notes.append(f"{topic}: {len(repeated)} message(s) repeat a stamp, the first kept")
    frames = ", ".join(sorted(f for f in frame_ids if f)) or "unnamed"
    what = f"{child} in {frames}" if child else f"frame {frames}"
    return Samples(
        t=t,
        position=data[:, :3],
        quat=data[:, 3:],
        locate=lambda k: f"{where}: {topic} message {int(index[k]) + 1}",
        time_unit="ns",
        units="m",
        units_from="ROS (REP 103)",
        absolute=True,
        t_label="header stamp",
        quat_label="orientation",
        notes=notes,
        description=f"{topic} ({name}, {what})",
    )


READER = RosbagReader()
