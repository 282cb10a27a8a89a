"""``tacit convert`` of long recordings: a 10-minute 120 Hz bag (72,000 PoseStamped, as a ROS 1
bag and as ROS 2 sqlite3 and mcap bags) and a 1 kHz 20-minute CSV (1,200,000 rows: a controller
log without times, and the demonstration CSV itself).

Target (issue 12): each conversion (read, validate, write the CSV) under 5 s. Prints a table;
run with `make bench` or `.venv/bin/python benchmarks/convert.py`. The bags are written first
with rosbags' writers (not timed).
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

TARGET = 5.0  # [s] per conversion


def motion(n: int, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    t = np.arange(n) / rate
    pos = np.column_stack(
        [0.5 + 0.1 * np.sin(0.3 * t), 0.2 * np.cos(0.2 * t), 0.2 + 0.05 * np.sin(t)]
    )
    pos += rng.normal(0, 0.0015, pos.shape)
    quat = Rotation.from_rotvec(np.outer(np.sin(0.1 * t), [0.3, 0.2, 1.0])).as_quat()
    return t, pos, quat


def write_bag(path: Path, storage: str, n: int = 72_000, rate: float = 120.0) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.ROS2_HUMBLE)
    g = ts.types
    msgtype = "geometry_msgs/msg/PoseStamped"
    if storage == "ros1":
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), ts.serialize_cdr
    t, pos, quat = motion(n, rate)
    stamps = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    header_fields = g["std_msgs/msg/Header"].__dataclass_fields__
    with writer:
        conn = writer.add_connection("/object/pose", msgtype, typestore=ts)
        for ns, p, q in zip(stamps.tolist(), pos.tolist(), quat.tolist(), strict=True):
            stamp = g["builtin_interfaces/msg/Time"](ns // 10**9, ns % 10**9)
            header = (
                g["std_msgs/msg/Header"](0, stamp, "world")
                if "seq" in header_fields
                else g["std_msgs/msg/Header"](stamp, "world")
            )
            pose = g["geometry_msgs/msg/Pose"](
                g["geometry_msgs/msg/Point"](*p), g["geometry_msgs/msg/Quaternion"](*q)
            )
            msg = g[msgtype](header, pose)
            writer.write(conn, ns, serialize(msg, msgtype))


def write_log(path: Path, n: int = 1_200_000, rate: float = 1000.0) -> None:
    """A controller log: other column names, no time column (read with --sample-rate)."""
    from tacit.core.trajectory import Trajectory

    t, pos, quat = motion(n, rate)
    Trajectory(t, pos, quat).write(path)
    text = path.read_text()
    header, _, body = text.partition("\n")
    lines = body.split("\n")
    # drop the t column, rename the others: pos_x,pos_y,pos_z,quat_x,quat_y,quat_z,quat_w
    names = "pos_x,pos_y,pos_z,quat_x,quat_y,quat_z,quat_w"
    path.write_text(names + "\n" + "\n".join(line.partition(",")[2] for line in lines))


def convert(args: list[str]) -> tuple[float, float]:
    """Wall-clock and CPU time [s] of one ``tacit convert`` (in this process, imports done)."""
    from tacit.cli import main

    out = io.StringIO()
    start, cpu = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(out):
        code = main(["convert", *args])
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    if code != 0:
        raise SystemExit(f"convert {' '.join(args)} failed with code {code}")
    return elapsed, cpu


def main() -> int:
    os.environ.setdefault("TACIT_QUIET", "1")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for storage, name in (("ros1", "run.bag"), ("sqlite3", "run_db3"), ("mcap", "run_mcap")):
            write_bag(tmp / name, storage)
            seconds = convert([str(tmp / name), "--out", str(tmp / f"{storage}.csv")])
            label = "ROS 1 bag" if storage == "ros1" else f"ROS 2 bag ({storage})"
            rows.append((f"{label}, 72,000 poses", seconds))
        write_log(tmp / "log.csv")
        seconds = convert([str(tmp / "log.csv"), "--rate", "1000", "--out", str(tmp / "a.csv")])
        rows.append(("1 kHz log, no times, 1.2M rows", seconds))
        seconds = convert([str(tmp / "a.csv"), "--out", str(tmp / "b.csv")])
        rows.append(("1 kHz demo CSV, 1.2M rows", seconds))
    print("convert benchmark: read + validate + write the demonstration CSV\n")
    print(f"| {'source':<34} | {'time [s]':>9} | {'CPU [s]':>8} | {'target':>7} |")
    print(f"|{'-' * 36}|{'-' * 11}|{'-' * 10}|{'-' * 9}|")
    for name, (seconds, cpu) in rows:
        status = "met" if seconds < TARGET else "NOT met"
        print(f"| {name:<34} | {seconds:9.2f} | {cpu:8.2f} | {status:>7} |")
    load = os.getloadavg()[0]
    print(
        f"\ntarget: each under {TARGET:g} s wall-clock (single-threaded; CPU time is this "
        f"process's own work, which other processes on the machine do not inflate; load "
        f"average {load:.1f} on {os.cpu_count()} cores)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
