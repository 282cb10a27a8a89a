"""A replay at a controller's rate: the one interpolation through the knots, sampled, checked
against the arm's limits and written as CSV, a ROS 2 ``trajectory_msgs/JointTrajectory`` YAML or
a ROS 2 bag (docs/formats.md, "tacit export").

The replay is a method's joint CSV in a reconstruction folder (``optimized.csv``, ...) with the
robot, ee frame, grasp, base and payload its ``metrics.json`` records. Between its samples the
motion is :class:`reconstruction.interpolation.KnotSpline` (the quintic rest-to-rest spline the
dense judges and the metrics also sample), so position, velocity, acceleration and jerk are
continuous and the export starts and ends at rest. Efforts are ``pinocchio.rnea`` on the
sampled states with the payload's point mass at the object frame and gravity turned into the
base frame (independent of the optimiser's CasADi dynamics, which the benchmark compares).

Every sample is checked against the velocity (URDF), acceleration (the robot's, else the
optimiser's default), jerk (:func:`jerk_limits`) and effort (URDF) limits; the first excess is an
``InputError`` naming the joint, the limit and the time, and nothing is written.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError

FORMATS = ("csv", "yaml", "bag")
DEFAULT_TOPIC = "/joint_trajectory"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
# The message's definition and type hash as ROS 2 Humble's typestore (rosbags) gives them,
# written out so that a bag is written without loading every ROS 2 message type; a test
# compares them with the typestore's own.
JOINT_TRAJECTORY_RIHS01 = "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"
_SEPARATOR = "=" * 80
JOINT_TRAJECTORY_MSGDEF = "\n".join([
    "std_msgs/Header header", "string[] joint_names",
    "trajectory_msgs/JointTrajectoryPoint[] points", _SEPARATOR,
    "MSG: std_msgs/Header", "builtin_interfaces/Time stamp", "string frame_id", _SEPARATOR,
    "MSG: builtin_interfaces/Time", "int32 sec", "uint32 nanosec", _SEPARATOR,
    "MSG: trajectory_msgs/JointTrajectoryPoint", "float64[] positions", "float64[] velocities",
    "float64[] accelerations", "float64[] effort", "builtin_interfaces/Duration time_from_start",
    _SEPARATOR, "MSG: builtin_interfaces/Duration", "int32 sec", "uint32 nanosec", "",
])  # fmt: skip
# [rad/s^3] when a robot has no jerk limits of its own: half the Panda datasheet's smallest
# wrist value, a conservative figure for a small electric arm's joint controller
DEFAULT_JERK_LIMIT = 5000.0
# [rad/s^2] when the robot has no acceleration limits: the optimiser's own default
# (``OptimizerOptions.acceleration_limit``; not imported, to keep CasADi out of the export)
DEFAULT_ACCELERATION = 10.0
MAX_RATE = 10000.0  # [Hz] above this a sample step is below any joint controller's period
# [1] limits are compared with this relative slack (rounding of the spline's evaluation)
LIMIT_SLACK = 1e-6


@dataclass(frozen=True)
class Limits:
    """Per-joint limits (nq,) in model order; ``inf`` where none is known."""

    velocity: np.ndarray  # [rad/s | m/s]
    acceleration: np.ndarray  # [rad/s^2]
    jerk: np.ndarray  # [rad/s^3]
    effort: np.ndarray  # [N m | N]


@dataclass(frozen=True)
class Exported:
    """A replay sampled at ``rate`` [Hz]: ``t`` (N,) [s] from 0, ``q``, ``qd``, ``qdd``,
    ``qddd``, ``effort`` (N, nq) and the joint names in model order."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray
    effort: np.ndarray
    joint_names: tuple[str, ...]
    rate: float


# [rad/s^3] in model order, for the registered arms whose maker publishes them: the Franka
# Emika Panda datasheet (joints 1..7)
JERK_LIMITS: dict[str, tuple[float, ...]] = {
    "panda": (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
}


def jerk_limits(robot) -> np.ndarray:
    """Jerk limits (nq,) [rad/s^3]: :data:`JERK_LIMITS` for a registered arm on its default
    chain (the same condition as its acceleration limits), else :data:`DEFAULT_JERK_LIMIT`."""
    own = JERK_LIMITS.get(getattr(robot, "source", ""))
    if own is not None and robot.acceleration_limit is not None and len(own) == robot.nq:
        return np.asarray(own, float)
    return np.full(robot.nq, DEFAULT_JERK_LIMIT)


def robot_limits(robot) -> Limits:
    """The limits an export is checked against (see the module docstring)."""
    v = robot.velocity_limit
    v = np.where((v > 0) & np.isfinite(v), v, np.inf)
    a = robot.acceleration_limit
    if a is None:
        a = np.full(robot.nq, DEFAULT_ACCELERATION)
    return Limits(v, np.asarray(a, float), jerk_limits(robot), effort_limits(robot))


def effort_limits(robot) -> np.ndarray:
    """The URDF's effort limits (nv,) [N m | N]; ``inf`` where it gives 0 (none)."""
    limit = np.asarray(robot.model.effortLimit, float).copy()
    return np.where(np.isfinite(limit) & (limit > 0), limit, np.inf)


def efforts(robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, payload: float = 0.0):
    """Joint efforts (N, nv) [N m | N] by ``pinocchio.rnea`` with the payload [kg] at the object
    frame and gravity in the base frame (``robots.dynamics``)."""
    import pinocchio as pin

    from tacit.robots.dynamics import base_gravity, payload_site, with_payload

    joint, point = payload_site(robot)
    model = with_payload(robot.model, joint, point, payload)
    model.gravity.linear = base_gravity(robot.base)
    data = model.createData()
    out = np.empty((len(q), robot.nv))
    for i in range(len(q)):
        out[i] = pin.rnea(model, data, q[i], qd[i], qdd[i])
    return out


def sample(robot, t: np.ndarray, q: np.ndarray, rate: float, payload: float = 0.0) -> Exported:
    """The replay ``(t, q)`` through its :class:`KnotSpline`, at ``rate`` [Hz], times from 0."""
    from tacit.reconstruction.interpolation import KnotSpline

    check_rate(rate, t)
    s = KnotSpline.through(t, q).sample(rate)
    tau = efforts(robot, s.q, s.qd, s.qdd, payload)
    names = tuple(robot.joint_names)
    return Exported(s.t - s.t[0], s.q, s.qd, s.qdd, s.qddd, tau, names, float(rate))


def check_rate(rate: float, t: np.ndarray) -> None:
    """A rate [Hz] a controller can be given: finite, at least the replay's own sample rate
    (below it the samples would skip the knots' motion) and at most :data:`MAX_RATE`."""
    own = (len(t) - 1) / float(t[-1] - t[0])
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(f"expected a positive rate in Hz, got {rate!r}", "--rate")
    if rate < own * (1 - 1e-6):
        raise InputError(
            f"{rate:g} Hz is below the replay's own {own:.4g} Hz: the samples would skip "
            "its knots; give at least that",
            "--rate",
        )
    if rate > MAX_RATE:
        raise InputError(f"{rate:g} Hz is above {MAX_RATE:g} Hz, no controller runs so fast",
                         "--rate")  # fmt: skip


def check_limits(exported: Exported, limits: Limits, where: str = "replay") -> None:
    """``InputError`` at the earliest sample where a joint exceeds a limit (velocity,
    acceleration, jerk, effort), naming the joint, the value, the limit and the time."""
    checks = (
        ("velocity", exported.qd, limits.velocity, "rad/s"),
        ("acceleration", exported.qdd, limits.acceleration, "rad/s^2"),
        ("jerk", exported.qddd, limits.jerk, "rad/s^3"),
        ("effort", exported.effort, limits.effort, "N m"),
    )
    first = None
    for what, values, limit, unit in checks:
        over = np.abs(values) > limit * (1 + LIMIT_SLACK)
        if over.any():
            i, j = np.unravel_index(np.argmax(over), over.shape)  # earliest sample, first joint
            if first is None or i < first[0]:
                first = (i, j, what, abs(values[i, j]), limit[j], unit)
    if first is not None:
        i, j, what, value, limit, unit = first
        raise InputError(
            f"joint {exported.joint_names[j]} exceeds its {what} limit at t = "
            f"{exported.t[i]:.4f} s: {value:.4g} > {limit:.4g} {unit} (the replay cannot be "
            "sent to the controller as it is)",
            where,
        )


def columns(exported: Exported) -> list[str]:
    """The CSV header: ``t``, every joint, then its ``.vel``, ``.acc`` and ``.effort`` columns."""
    names = list(exported.joint_names)
    return (
        ["t", *names] + [f"{n}.vel" for n in names] + [f"{n}.acc" for n in names]
        + [f"{n}.effort" for n in names]
    )  # fmt: skip


def write_csv(path: str | os.PathLike, exported: Exported) -> None:
    """CSV: ``t`` [s] to the microsecond, positions, velocities, accelerations and efforts with
    12 significant digits (far below any encoder's resolution), written atomically."""
    from tacit.core.fileio import atomic_open

    table = np.column_stack([exported.t, exported.q, exported.qd, exported.qdd, exported.effort])
    fmt = ["%.6f"] + ["%.12g"] * (table.shape[1] - 1)
    with atomic_open(path, "w", encoding="utf-8", newline="") as handle:
        handle.write(",".join(columns(exported)) + "\n")
        np.savetxt(handle, table, fmt=fmt, delimiter=",")


def _duration(seconds: float) -> tuple[int, int]:
    """``builtin_interfaces/Duration`` ``(sec, nanosec)`` of ``seconds`` (rounded to the ns)."""
    ns = int(round(seconds * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def trajectory_message(exported: Exported) -> dict:
    """The ``trajectory_msgs/JointTrajectory`` as a ROS 2 YAML document (``ros2 topic echo``'s
    field names and order; the header's stamp 0, the controller starting it on receipt)."""
    t, q, qd, qdd, tau = (exported.t, exported.q.tolist(), exported.qd.tolist(),
                          exported.qdd.tolist(), exported.effort.tolist())  # fmt: skip
    points = []
    for i in range(len(t)):
        sec, nanosec = _duration(float(t[i]))
        points.append({
            "positions": q[i],
            "velocities": qd[i],
            "accelerations": qdd[i],
            "effort": tau[i],
            "time_from_start": {"sec": sec, "nanosec": nanosec},
        })  # fmt: skip
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(exported.joint_names),
        "points": points,
    }


def write_yaml(path: str | os.PathLike, exported: Exported) -> None:
    """The JointTrajectory as YAML, written with PyYAML's C writer (``CSafeDumper``) when the
    library has it, atomically."""
    import yaml

    from tacit.core.fileio import atomic_open

    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    with atomic_open(path, "w", encoding="utf-8") as handle:
        yaml.dump(trajectory_message(exported), handle, Dumper=dumper, sort_keys=False,
                  default_flow_style=False)  # fmt: skip


def _align(buffer: bytearray, to: int) -> None:
    """Pad the CDR payload (after its 4-byte encapsulation header) to a multiple of ``to``."""
    buffer.extend(b"\0" * (-(len(buffer) - 4) % to))


def _cdr_string(buffer: bytearray, text: str) -> None:
    raw = text.encode("utf-8") + b"\0"
    _align(buffer, 4)
    buffer.extend(np.uint32(len(raw)).tobytes() + raw)


def joint_trajectory_cdr(exported: Exported) -> bytes:
    """The ``trajectory_msgs/msg/JointTrajectory`` as ROS 2 serialises it (CDR, little endian):
    the header and names field by field, the points as one NumPy record array (every point has
    the same layout, so one stride fits all). Byte-identical to ``rosbags``' own
    ``serialize_cdr`` (tested), which builds one object per point: at 1 kHz, thousands of
    them."""
    buffer = bytearray(b"\x00\x01\x00\x00")  # CDR_LE encapsulation
    buffer.extend(np.array([0, 0], "<u4").tobytes())  # header.stamp (sec, nanosec) = 0
    _cdr_string(buffer, "")  # header.frame_id
    _align(buffer, 4)
    buffer.extend(np.uint32(len(exported.joint_names)).tobytes())
    for name in exported.joint_names:
        _cdr_string(buffer, name)
    _align(buffer, 4)
    buffer.extend(np.uint32(len(exported.t)).tobytes())
    ns = np.round(np.asarray(exported.t, float) * 1e9).astype(np.int64)
    columns = (exported.q, exported.qd, exported.qdd, exported.effort)
    n, phase, i, count = len(exported.joint_names), (len(buffer) - 4) % 8, 0, len(ns)
    while i < count:  # the points' layouts repeat with a period of 1 or 2 after at most one
        after = (phase + _point_fields(phase, n, "0")[1]) % 8
        if after == phase:
            buffer.extend(_records([phase], columns, ns, i, count, n))
            break
        if (after + _point_fields(after, n, "1")[1]) % 8 == phase:
            buffer.extend(_records([phase, after], columns, ns, i, count, n))
            break
        buffer.extend(_records([phase], columns, ns, i, i + 1, n))
        i, phase = i + 1, after
    return bytes(buffer)


def _records(phases: list[int], columns, ns: np.ndarray, start: int, stop: int, n: int) -> bytes:
    """Points ``start:stop`` as records of ``len(phases)`` points laid out from those phases."""
    layouts = [_point_fields(p, n, str(k)) for k, p in enumerate(phases)]
    per = len(phases)
    records = np.zeros(-(-(stop - start) // per), dtype=np.dtype(sum((f for f, _ in layouts), [])))
    for k in range(per):
        take = slice(start + k, stop, per)
        rows = len(ns[take])
        for name, values in zip(_POINT_ARRAYS, columns, strict=True):
            records[f"{name}_n{k}"][:rows] = n
            records[f"{name}{k}"][:rows] = values[take]
        records[f"sec{k}"][:rows] = ns[take] // 1_000_000_000
        records[f"nanosec{k}"][:rows] = ns[take] % 1_000_000_000
    raw = records.tobytes()
    unused = len(records) * per - (stop - start)  # the last record's empty points
    return raw[: len(raw) - sum(size for _, size in layouts[per - unused :])] if unused else raw


_POINT_ARRAYS = ("positions", "velocities", "accelerations", "effort")


def _point_fields(phase: int, n: int, tag: str) -> tuple[list[tuple], int]:
    """The record fields of one ``JointTrajectoryPoint`` of ``n`` joints starting ``phase``
    bytes past an 8-byte boundary, and its size: each float64 sequence's length (uint32) is
    followed by padding to 8 when it does not end on one."""
    fields: list[tuple] = []
    pos = phase
    for name in _POINT_ARRAYS:
        fields.append((f"{name}_n{tag}", "<u4"))
        pos += 4
        if pos % 8:
            fields.append((f"{name}_pad{tag}", "<u4"))
            pos += 4
        fields.append((f"{name}{tag}", "<f8", (n,)))
        pos += 8 * n
    fields += [(f"sec{tag}", "<i4"), (f"nanosec{tag}", "<u4")]
    return fields, pos + 8 - phase


def write_bag(path: str | os.PathLike, exported: Exported, topic: str = DEFAULT_TOPIC) -> None:
    """A ROS 2 bag folder (sqlite3 storage, rosbags) with the one JointTrajectory message on
    ``topic`` at bag time 0; staged beside ``path`` and moved into place when complete."""
    from rosbags.rosbag2 import Writer

    from tacit.core.fileio import staged_folder

    data = joint_trajectory_cdr(exported)
    path = Path(path)
    with staged_folder(path) as stage:
        bag = stage / "bag"
        with Writer(bag, version=8) as writer:
            connection = writer.add_connection(
                topic, JOINT_TRAJECTORY, msgdef=JOINT_TRAJECTORY_MSGDEF,
                rihs01=JOINT_TRAJECTORY_RIHS01,
            )  # fmt: skip
            writer.write(connection, 0, data)
        for item in bag.iterdir():
            item.rename(stage / item.name)
        bag.rmdir()


def write(path: str | os.PathLike, exported: Exported, fmt: str, topic: str = DEFAULT_TOPIC):
    """Write ``exported`` as ``fmt`` (one of :data:`FORMATS`)."""
    if fmt == "csv":
        write_csv(path, exported)
    elif fmt == "yaml":
        write_yaml(path, exported)
    elif fmt == "bag":
        write_bag(path, exported, topic)
    else:
        raise InputError(f"unknown format {fmt!r}: expected one of {', '.join(FORMATS)}",
                         "--format")  # fmt: skip


# ----- a reconstruction folder ----------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FolderReplay:
    """One method of a reconstruction folder: the robot as placed, ``t``, ``q``, the payload."""

    robot: object
    t: np.ndarray
    q: np.ndarray
    payload: float
    method: str


def read_folder(folder: str | os.PathLike, method: str = "optimized") -> FolderReplay:
    """The replay of ``method`` in a ``reconstruct`` output folder, with the robot, ee frame,
    base, grasp and payload its ``metrics.json`` records (defaults: panda, its ee frame, the
    world origin, the top grasp, 0 kg)."""
    import pinocchio as pin

    from tacit.core.fileio import read_json
    from tacit.core.pose import check_pose7
    from tacit.reconstruction.io import read_joint_csv
    from tacit.robots.registry import load_robot

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("expected a reconstruction folder (from `tacit reconstruct --out`)",
                         str(folder))  # fmt: skip
    metrics_path = folder / "metrics.json"
    metrics = read_json(metrics_path) if metrics_path.is_file() else {}
    csv = folder / f"{method}.csv"
    if not csv.is_file():
        present = sorted(p.stem for p in folder.glob("*.csv"))
        raise InputError(
            f"no replay of method '{method}' here (no {method}.csv); methods present: "
            + (", ".join(present) or "none"),
            str(folder),
        )
    robot = load_robot(metrics.get("robot") or "panda", ee_frame=metrics.get("ee_frame"))
    placement = {}
    for key in ("base", "grasp"):
        if metrics.get(key) is not None:
            position, quat = check_pose7(metrics[key], f"{metrics_path}: {key}")
            placement[key] = pin.XYZQUATToSE3(np.r_[position, quat])
    robot = robot.placed(**placement)
    t, q, _ = read_joint_csv(csv, robot.joint_names)
    if len(t) < 2:
        raise InputError("a replay needs at least 2 samples", str(csv))
    payload = float(metrics.get("payload") or 0.0)
    return FolderReplay(robot, t, q, payload, method)


def peak_shares(exported: Exported, limits: Limits) -> dict[str, float]:
    """The largest ``|value| / limit`` over samples and joints, per limit (those known)."""
    out = {}
    for what, values, limit in (
        ("velocity", exported.qd, limits.velocity),
        ("acceleration", exported.qdd, limits.acceleration),
        ("jerk", exported.qddd, limits.jerk),
        ("effort", exported.effort, limits.effort),
    ):
        known = np.isfinite(limit)
        if known.any():
            out[what] = float(np.max(np.abs(values[:, known]) / limit[known]))
    return out
