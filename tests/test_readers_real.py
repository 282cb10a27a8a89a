"""Real demonstrations (kinesthetic pouring on a Sawyer: irregular ~19 Hz, poses in the robot's
base frame with the table below its origin) written as a lab would record them, in every source
format, and read back to the same poses."""

from __future__ import annotations

import numpy as np
import pytest
from readers_truth import assert_same_poses

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.perception.readers import ReadOptions, read_demo, read_recording

from data import require_data


def real_demos(count: int = 3) -> list:
    folder = require_data("real", "cairo_pouring")
    demos = sorted(folder.glob("*.csv"))[:count]
    if not demos:
        pytest.skip(f"no demonstration CSVs in {folder}")
    return demos


@pytest.fixture(params=range(3), ids=lambda k: f"demo{k}")
def demo(request):
    demos = real_demos()
    if request.param >= len(demos):
        pytest.skip("fewer real demonstrations")
    path = demos[request.param]
    traj = Trajectory.read(path)
    return path, traj.t, traj.position, traj.quat


def test_the_real_csv_reads_the_same_through_the_readers(demo):
    path, t, p, q = demo
    rec = read_recording(path)
    assert rec.reader == "delimited text" and rec.units == "m"
    assert_same_poses(rec.trajectory, t, p, q, atol=0, t_atol=0)


def test_in_millimetres_it_is_refused_then_read_with_units(demo, tmp_path):
    _, t, p, q = demo
    mm = tmp_path / "mm.csv"
    Trajectory(t, 1000 * p, q).write(mm)
    with pytest.raises(InputError, match="--units mm"):
        read_demo(mm)
    assert_same_poses(read_demo(mm, ReadOptions(units="mm")), t, p, q, atol=1e-9)


@pytest.mark.parametrize("storage", ["ros1", "sqlite3", "mcap"])
def test_as_a_bag(demo, tmp_path, storage):
    from test_readers_rosbag import write_bag

    _, t, p, q = demo
    name = "run.bag" if storage == "ros1" else "run"
    topics = {"/eef": "geometry_msgs/msg/PoseStamped", "/joint_pose": "geometry_msgs/msg/Pose"}
    path = write_bag(tmp_path / name, storage, topics, poses=(t, p, q))
    rec = read_recording(path, ReadOptions(topic="/eef"))
    assert_same_poses(rec.trajectory, t - t[0], p, q, atol=1e-12, t_atol=2e-9)


def test_as_robomimic_and_motive(demo, tmp_path):
    from test_readers_hdf5 import robomimic
    from test_readers_motive import motive

    _, t, p, q = demo
    uniform = np.arange(len(t)) / 20.0  # robomimic stores no times: its control rate
    path = robomimic(tmp_path / "real.hdf5", n_demos=2, poses=(t, p, q))
    traj = read_demo(path, ReadOptions(demo_key="demo_1"))
    assert_same_poses(traj, uniform, p + 1, q, atol=1e-12)
    take = motive(tmp_path / "take.csv", bodies=("cup", "glass"), poses=(t, p, q))
    traj = read_demo(take, ReadOptions(rigid_body="cup"))
    # Motive's 6 decimals: 1 us in time, 1 um in millimetres
    assert_same_poses(traj, np.round(t, 6), p, q, atol=6e-7, t_atol=1e-9)
