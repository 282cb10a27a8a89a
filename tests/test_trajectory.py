"""Trajectory CSV/npz I/O, every bad input (docs/formats.md), and preprocessing."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory

HEADER = "t,x,y,z,qx,qy,qz,qw\n"


def write(tmp_path, text, name="demo.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def smooth(n=600, rate=60.0, seed=0):
    """A slow circle with a steady turn: known speed 0.1 m/s and rate 0.5 rad/s about z."""
    t = np.arange(n) / rate
    w = 0.1 / 0.2  # speed / radius
    pos = np.column_stack([0.5 + 0.2 * np.cos(w * t), 0.2 * np.sin(w * t), 0.2 + 0 * t])
    quat = Rotation.from_rotvec(np.outer(0.5 * t, [0, 0, 1])).as_quat()
    return Trajectory(t, pos, quat, source="smooth")


def test_csv_round_trip_and_npz(tmp_path):
    traj = smooth()
    traj.write(tmp_path / "a.csv")
    back = Trajectory.read(tmp_path / "a.csv")
    np.testing.assert_allclose(back.t, traj.t, atol=1e-9)
    np.testing.assert_allclose(back.position, traj.position, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(back.quat * traj.quat, axis=1)), 1.0, atol=1e-9)
    traj.write(tmp_path / "a.npz")
    npz = Trajectory.read(tmp_path / "a.npz")
    np.testing.assert_array_equal(npz.position, traj.position)


def test_gaps_extra_columns_order_and_normalisation(tmp_path):
    text = (
        "frame,qw,t,x,y,z,qx,qy,qz,note\n"
        "0,1,0.0,0.1,0.2,0.3,0,0,0,a\n"
        "1,,0.1,,,,,,,lost\n"
        "2,nan,0.2,0.1,0.2,0.3,0,0,0,nan\n"
        "3,2,0.3,0.1,0.2,0.3,0,0,0,b\n"
    )
    traj = Trajectory.read(write(tmp_path, text))
    np.testing.assert_allclose(traj.t, [0.0, 0.3])
    np.testing.assert_allclose(traj.quat, [[0, 0, 0, 1], [0, 0, 0, 1]])


BAD = [
    (HEADER + "0,0,0,0,0,0,0,1\n0.1,abc,0,0,0,0,0,1\n", ":3", ["'x'", "number", "'abc'"]),
    (
        HEADER + "0,0,0,0,0,0,0,1\n0.2,0,0,0,0,0,0,1\n0.1,0,0,0,0,0,0,1\n",
        ":4",
        ["'t'", "increasing"],
    ),
    (HEADER + "0,0,0,0,0,0,0,1\n0,0,0,0,0,0,0,1\n", ":3", ["'t'", "increasing"]),
    ("t,x,y,z,qx,qy,qw\n0,0,0,0,0,0,1\n", ":1", ["missing", "qz"]),
    (HEADER + "0,0,0,0,0,0,0,0.3\n0.1,0,0,0,0,0,0,1\n", ":2", ["norm", "[0.5, 2]"]),
    (HEADER + "0,0,0,0,0,0,0,1\n0.1,0,0,0,0,0,0,2.5\n", ":3", ["norm"]),
    (HEADER + "0,0,0,0,0,0,0,1\n0.1,,,,,,,\n", "", ["fewer than 2 valid frames"]),
    (HEADER, "", ["fewer than 2 valid frames"]),
    ("", ":1", ["empty", "header"]),
    (HEADER + ",0,0,0,0,0,0,1\n0.1,0,0,0,0,0,0,1\n", ":2", ["'t'"]),
]


@pytest.mark.parametrize("text, where, words", BAD)
def test_bad_input_names_file_line_and_column(tmp_path, text, where, words):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        Trajectory.read(path)
    message = str(err.value)
    assert message.startswith(f"{path}{where}"), message
    for word in words:
        assert word in message, message
    assert "\n" not in message


@pytest.mark.parametrize("text, where, words", BAD)
def test_bad_input_through_the_command_line_is_exit_2(tmp_path, capsys, text, where, words):
    """Each bad demo file: exit code 2, one line naming file and line, no output file."""
    from tacit.cli import main

    path = write(tmp_path, text)
    out = tmp_path / "features.json"
    assert main(["detect", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}{where}" in err and "Traceback" not in err
    assert not out.exists()


def test_utf8_bom_header(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + (HEADER + "0,1,2,3,0,0,0,1\n1,1,2,3,0,0,0,1\n").encode())
    np.testing.assert_allclose(Trajectory.read(path).position, [[1, 2, 3], [1, 2, 3]])


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        Trajectory.read(tmp_path / "nope.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="UTF-8"):
        Trajectory.read(tmp_path / "bin.csv")


def test_hemisphere_continuity_on_load(tmp_path):
    traj = smooth(100)
    signs = np.where(np.random.default_rng(1).random(100) < 0.5, -1.0, 1.0)[:, None]
    Trajectory(traj.t, traj.position, traj.quat * signs).write(tmp_path / "s.csv")
    back = Trajectory.read(tmp_path / "s.csv")
    assert np.all(np.sum(back.quat[1:] * back.quat[:-1], axis=1) > 0)


def test_resample_interpolates_short_gaps_and_marks_long_ones():
    traj = smooth(600)  # 10 s at 60 Hz
    keep = np.ones(600, bool)
    keep[100:105] = False  # 83 ms gap: interpolated
    keep[300:360] = False  # 1 s gap: marked invalid
    uniform = traj.select(keep).resample(50.0, max_gap=0.25)
    assert np.allclose(np.diff(uniform.t), 0.02)
    inside = (uniform.t > 300 / 60 + 0.02) & (uniform.t < 359 / 60 - 0.02)
    assert not uniform.valid[inside].any()
    assert uniform.valid[~((uniform.t >= 299 / 60) & (uniform.t <= 360 / 60))].all()
    truth, _ = traj.sample(uniform.t)
    # linear interpolation of a 0.2 m-radius circle over an 83 ms gap errs by < 0.1 mm
    short = (uniform.t > 100 / 60) & (uniform.t < 104 / 60)
    assert np.abs(uniform.position[short] - truth[short]).max() < 1e-4


def test_glitch_rejection_removes_jumps_and_flips_only():
    rng = np.random.default_rng(2)
    traj = smooth(600)
    pos = traj.position + rng.normal(0, 0.002, traj.position.shape)
    quat = traj.quat.copy()
    jumps = rng.choice(np.arange(5, 595), 8, replace=False)
    flips = rng.choice(np.setdiff1d(np.arange(5, 595), jumps), 8, replace=False)
    pos[jumps] += [0.05, 0.0, 0.0]
    quat[flips] = (Rotation.from_rotvec([0.6, 0, 0]) * Rotation.from_quat(quat[flips])).as_quat()
    cleaned = Trajectory(traj.t, pos, quat).reject_glitches()
    kept = set(np.round(cleaned.t * 60).astype(int))
    assert not kept & set(jumps) and not kept & set(flips)
    assert len(cleaned) >= 600 - 16 - 6  # at most a few good samples lost


def test_kinematics_of_known_motion():
    traj = smooth(900)
    rng = np.random.default_rng(3)
    noisy = Trajectory(
        traj.t, traj.position + rng.normal(0, 0.0005, traj.position.shape), traj.quat
    )
    kin = noisy.kinematics(window=0.3)
    inner = slice(30, -30)
    assert np.abs(kin.speed[inner] - 0.1).max() < 0.01
    np.testing.assert_allclose(
        kin.angular_velocity[inner], np.tile([0, 0, 0.5], (840, 1)), atol=1e-6
    )
    # centripetal acceleration v^2 / r = 0.05 m/s^2: exact without noise, unbiased with it
    exact = np.linalg.norm(traj.kinematics(0.3).acceleration[inner], axis=1)
    assert np.abs(exact - 0.05).max() < 1e-3
    noisy_acc = np.linalg.norm(kin.acceleration[inner], axis=1)
    assert abs(np.median(noisy_acc) - 0.05) < 0.02


def test_noise_estimate():
    traj = smooth(3000, rate=120.0)
    rng = np.random.default_rng(4)
    for sigma in (0.0005, 0.002, 0.004):
        noisy = Trajectory(
            traj.t, traj.position + rng.normal(0, sigma, traj.position.shape), traj.quat
        )
        assert noisy.noise()[0] == pytest.approx(sigma, rel=0.1)


def test_tool_offset_moves_reference_point_in_object_frame():
    traj = smooth(100)
    moved = traj.with_tool_offset([0.0, 0.0, 0.1])
    np.testing.assert_allclose(
        moved.position - traj.position, np.tile([0, 0, 0.1], (100, 1)), atol=1e-12
    )
    turned = Trajectory(
        traj.t, traj.position, Rotation.from_rotvec([[math.pi / 2, 0, 0]] * 100).as_quat()
    )
    np.testing.assert_allclose(
        turned.with_tool_offset([0, 0, 0.1]).position - traj.position,
        np.tile([0, -0.1, 0], (100, 1)),
        atol=1e-12,
    )


def test_bad_npz_is_an_input_error(tmp_path):
    q = np.tile([0.0, 0.0, 0.0, 1.0], (5, 1))
    cases = {
        "short.npz": (dict(t=np.arange(5.0), position=np.zeros((4, 3)), quat=q), "differ"),
        "t.npz": (dict(t=np.array([0, 1, 1, 2, 3.0]), position=np.zeros((5, 3)), quat=q), "'t'"),
        "norm.npz": (dict(t=np.arange(5.0), position=np.zeros((5, 3)), quat=0.1 * q), "norm"),
        "keys.npz": (dict(t=np.arange(5.0), quat=q), "missing array"),
    }
    for name, (arrays, word) in cases.items():
        np.savez(tmp_path / name, **arrays)
        with pytest.raises(InputError, match=word) as err:
            Trajectory.read(tmp_path / name)
        assert str(err.value).startswith(str(tmp_path / name)), err.value
    np.savez(tmp_path / "ok.npz", t=np.arange(5.0), position=np.zeros((5, 3)), quat=2.0 * q)
    np.testing.assert_allclose(Trajectory.read(tmp_path / "ok.npz").quat, q)
