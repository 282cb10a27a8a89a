"""HDF5: robomimic files (written here in robomimic's layout) found on their own, other files
by dataset names or paths; units attributes; broken files."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from readers_truth import assert_same_poses, truth
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.perception.readers import ReadOptions, read_demo, read_recording

T, P, Q = truth(rate=20.0)  # robosuite's default control frequency


def robomimic(path, n_demos=1, control_freq=20, poses=None):
    """A file in robomimic's layout: data/demo_N/{actions, states, obs/robot0_eef_pos,
    obs/robot0_eef_quat (xyzw, as robosuite stores it)}, env_args, masks. ``poses``: (t, p, q)
    instead of the module's truth (p and q are stored: robomimic has no times)."""
    _, p, q = poses if poses is not None else (T, P, Q)
    n = len(p)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        env = {"env_name": "Lift", "type": 1, "env_kwargs": {"robots": ["Panda"]}}
        if control_freq is not None:
            env["env_kwargs"]["control_freq"] = control_freq
        data.attrs["env_args"] = json.dumps(env)
        data.attrs["total"] = n_demos * n
        for k in range(n_demos):
            demo = data.create_group(f"demo_{k}")
            demo.attrs["num_samples"] = n
            demo.create_dataset("actions", data=np.zeros((n, 7)))
            demo.create_dataset("states", data=np.zeros((n, 32)))
            obs = demo.create_group("obs")
            obs.create_dataset("robot0_eef_pos", data=p + k)  # each demo elsewhere
            obs.create_dataset("robot0_eef_quat", data=q)
            obs.create_dataset("object", data=np.zeros((n, 10)))
        f.create_group("mask").create_dataset(
            "train", data=np.array([f"demo_{k}".encode() for k in range(n_demos)])
        )
    return path


def test_robomimic_single_demo_on_its_own(tmp_path):
    rec = read_recording(robomimic(tmp_path / "low_dim.hdf5"))
    assert_same_poses(rec.trajectory, T, P, Q, atol=1e-12)
    assert any("20 Hz" in n and "control_freq" in n for n in rec.notes)
    assert rec.units == "m"


def test_robomimic_several_demos_need_the_key(tmp_path):
    path = robomimic(tmp_path / "image.hdf5", n_demos=12)
    with pytest.raises(InputError) as err:
        read_demo(path)
    assert "12 demos in data/ (demo_0 ... demo_11)" in str(err.value)
    assert "--demo-key demo_0" in str(err.value) and "\n" not in str(err.value)
    for key in ("demo_10", "10", "data/demo_10"):
        assert_same_poses(read_demo(path, ReadOptions(demo_key=key)), T, P + 10, Q, atol=1e-12)
    with pytest.raises(InputError, match="no group 'demo_99'") as err:
        read_demo(path, ReadOptions(demo_key="demo_99"))
    assert err.value.where == "--demo-key"


def test_robomimic_without_a_rate_and_the_quat_order_flag(tmp_path):
    path = robomimic(tmp_path / "x.hdf5", control_freq=None)
    with pytest.raises(InputError, match="--sample-rate"):
        read_demo(path)
    assert_same_poses(read_demo(path, ReadOptions(rate=20.0)), T, P, Q, atol=1e-12)
    wrong = read_demo(path, ReadOptions(rate=20.0, quat_order="wxyz"))
    assert np.max(np.abs(np.abs(np.sum(wrong.quat * Q, axis=1)) - 1)) > 0.1


def test_plain_files_by_dataset_names_and_units_attribute(tmp_path):
    path = tmp_path / "log.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("time", data=T)
        pos = f.create_dataset("position", data=1000 * P)
        pos.attrs["units"] = "millimeters"
        f.create_dataset("quaternion", data=Q)
    rec = read_recording(path)
    assert_same_poses(rec.trajectory, T, P, Q, atol=1e-12)
    assert rec.units == "mm"
    poses = tmp_path / "poses.h5"
    with h5py.File(poses, "w") as f:
        f.create_dataset("t", data=np.round(T * 1e9).astype(np.int64)).attrs["units"] = "ns"
        f.create_dataset("pose", data=np.column_stack([P, Q]))
    assert_same_poses(read_demo(poses), T, P, Q, atol=1e-12)
    matrices = tmp_path / "rot.h5"
    with h5py.File(matrices, "w") as f:
        f.create_dataset("t", data=T)
        f.create_dataset("pos", data=P)
        f.create_dataset("rotation", data=Rotation.from_quat(Q).as_matrix())
    assert_same_poses(read_demo(matrices), T, P, Q, atol=1e-12)


def test_dataset_paths_and_component_slices(tmp_path):
    path = tmp_path / "robot.h5"
    with h5py.File(path, "w") as f:
        log = f.create_group("log")
        log.create_dataset("stamp_ms", data=T * 1e3)
        log.create_dataset("state", data=np.column_stack([P, Q[:, [3, 0, 1, 2]], np.ones(len(T))]))
    with pytest.raises(InputError, match="--columns t=PATH") as err:
        read_demo(path)
    assert "log/state (200, 8)" in str(err.value)
    columns = (("t", "log/stamp_ms"), ("position", "log/state[0:3]"), ("quat", "/log/state[3:7]"))
    options = ReadOptions(columns=columns, quat_order="wxyz", time_unit="ms")
    assert_same_poses(read_demo(path, options), T, P, Q, atol=1e-12)
    with pytest.raises(InputError, match="no dataset log/nope"):
        read_demo(path, ReadOptions(columns=(("position", "log/nope"), ("quat", "log/state"))))
    with pytest.raises(InputError, match="expected 4 values per sample, got 8"):
        read_demo(
            path, ReadOptions(columns=(("position", "log/state[0:3]"), ("quat", "log/state")))
        )


def test_lengths_must_agree(tmp_path):
    path = tmp_path / "short.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("t", data=T)
        f.create_dataset("position", data=P[:-1])
        f.create_dataset("quat", data=Q)
    with pytest.raises(InputError, match="differ in length"):
        read_demo(path)


def test_truncated_and_garbage_files(tmp_path):
    path = robomimic(tmp_path / "t.hdf5")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(InputError, match="not a readable HDF5 file") as err:
        read_demo(path)
    assert "\n" not in str(err.value) and str(err.value).startswith(str(path))
    garbage = tmp_path / "g.h5"
    garbage.write_bytes(b"not hdf5" * 50)
    with pytest.raises(InputError, match="not a readable HDF5 file"):
        read_demo(garbage)


def test_convert_robomimic_from_the_command_line(tmp_path, capsys):
    from tacit.cli import main
    from tacit.core.trajectory import Trajectory

    path = robomimic(tmp_path / "low_dim.hdf5", n_demos=3)
    out = tmp_path / "demo.csv"
    assert main(["convert", str(path), "--out", str(out)]) == 2
    assert "--demo-key" in capsys.readouterr().err and not out.exists()
    assert main(["convert", str(path), "--demo-key", "demo_1", "--out", str(out)]) == 0
    assert_same_poses(Trajectory.read(out), T, P + 1, Q, atol=1e-8)
