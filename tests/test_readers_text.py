"""Delimited text readers: column spellings, --columns, --sample-rate, time units, quaternion
order, rotation matrices, headerless TUM/KITTI files, units and the 10 m span check."""

from __future__ import annotations

import numpy as np
import pytest
from readers_truth import assert_same_poses, truth
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.perception.readers import ReadOptions, read_demo, read_recording

T, P, Q = truth()


def table(path, header, rows, delimiter=",", fmt="{:.12g}"):
    lines = [delimiter.join(header)] if header else []
    lines += [
        delimiter.join(fmt.format(v) if not isinstance(v, str) else v for v in r) for r in rows
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def rows(*columns):
    return list(zip(*columns, strict=True))


def test_common_spellings_found_on_their_own(tmp_path):
    cases = {
        "a.csv": (",", ["time", "pos_x", "pos_y", "pos_z", "quat_x", "quat_y", "quat_z", "quat_w"]),
        "b.csv": (
            ";",
            ["Timestamp", "Position.X", "Position.Y", "Position.Z"]
            + [f"orientation.{c}" for c in "xyzw"],
        ),
        "c.tsv": ("\t", ["stamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"]),
        "d.txt": (" ", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]),
    }
    for name, (delimiter, header) in cases.items():
        path = table(tmp_path / name, header, rows(T, *P.T, *Q.T), delimiter)
        assert_same_poses(read_demo(path), T, P, Q, atol=1e-11)


def test_column_order_named_w_first_and_extra_text_columns(tmp_path):
    header = ["frame", "qw", "t", "note", "x", "y", "z", "qx", "qy", "qz"]
    data = rows(range(len(T)), Q[:, 3], T, ["a"] * len(T), *P.T, *Q[:, :3].T)
    assert_same_poses(read_demo(table(tmp_path / "w.csv", header, data)), T, P, Q, atol=1e-11)


def test_rostopic_echo_csv(tmp_path):
    """``rostopic echo -p``: integer nanosecond stamps, a text frame_id column; the header
    stamp (not the receive time %time) is the time, starting at 0."""
    stamp = 1_700_000_000_000_000_000 + np.round(T * 1e9).astype(np.int64)
    header = ["%time", "field.header.seq", "field.header.stamp", "field.header.frame_id"]
    header += [f"field.pose.position.{a}" for a in "xyz"]
    header += [f"field.pose.orientation.{c}" for c in "xyzw"]
    data = [
        (str(s + 5_000_000), str(k), str(s), "world", *(f"{v:.12g}" for v in (*p, *q)))
        for k, (s, p, q) in enumerate(zip(stamp, P, Q, strict=True))
    ]
    path = table(tmp_path / "echo.csv", header, data)
    rec = read_recording(path)
    assert_same_poses(rec.trajectory, T - T[0], P, Q, atol=1e-11, t_atol=1e-6)
    assert rec.t_origin == pytest.approx(1.7e9, abs=1e-3)


def test_tum_headerless_with_comment_and_kitti_with_rate(tmp_path):
    tum = tmp_path / "traj.txt"
    text = "# timestamp tx ty tz qx qy qz qw\n" + "\n".join(
        " ".join(f"{v:.12g}" for v in (t, *p, *q)) for t, p, q in zip(T, P, Q, strict=True)
    )
    tum.write_text(text + "\n")
    assert_same_poses(read_demo(tum), T, P, Q, atol=1e-11)
    matrices = Rotation.from_quat(Q).as_matrix()
    kitti = np.concatenate([matrices, P[:, :, None]], axis=2).reshape(-1, 12)
    path = tmp_path / "poses.txt"
    np.savetxt(path, kitti, fmt="%.12e")
    with pytest.raises(InputError, match="--sample-rate"):
        read_demo(path)
    assert_same_poses(read_demo(path, ReadOptions(rate=50.0)), T, P, Q, atol=1e-10)


def test_rotation_matrix_in_nine_columns(tmp_path):
    m = Rotation.from_quat(Q).as_matrix().reshape(-1, 9)
    header = ["t", "x", "y", "z"] + [f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]
    path = table(tmp_path / "m.csv", header, rows(T, *P.T, *m.T))
    assert_same_poses(read_demo(path), T, P, Q, atol=1e-10)
    zero = ["t", "x", "y", "z"] + [f"R_{i}{j}" for i in (0, 1, 2) for j in (0, 1, 2)]
    path = table(tmp_path / "m0.csv", zero, rows(T, *P.T, *m.T))
    assert_same_poses(read_demo(path), T, P, Q, atol=1e-10)
    bad = m.copy()
    bad[7] *= 2.0  # not a rotation
    path = table(tmp_path / "bad.csv", header, rows(T, *P.T, *bad.T))
    with pytest.raises(InputError, match="rotation matrix") as err:
        read_demo(path)
    assert str(err.value).startswith(f"{path}:9:")


def test_positional_quaternion_names_need_the_order(tmp_path):
    header = ["t", "x", "y", "z", "q0", "q1", "q2", "q3"]
    wxyz = Q[:, [3, 0, 1, 2]]
    path = table(tmp_path / "q.csv", header, rows(T, *P.T, *wxyz.T))
    with pytest.raises(InputError, match="--quat-order") as err:
        read_demo(path)
    assert str(err.value).startswith(f"{path}:1:")
    assert_same_poses(read_demo(path, ReadOptions(quat_order="wxyz")), T, P, Q, atol=1e-11)
    named = table(
        tmp_path / "n.csv", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"], rows(T, *P.T, *Q.T)
    )
    with pytest.raises(InputError, match="named") as err:
        read_demo(named, ReadOptions(quat_order="wxyz"))
    assert err.value.where == "--quat-order"


def test_headerless_quat_order_and_columns_by_number(tmp_path):
    path = tmp_path / "h.txt"
    np.savetxt(path, np.column_stack([T, P, Q[:, [3, 0, 1, 2]]]), fmt="%.12g")
    assert_same_poses(read_demo(path, ReadOptions(quat_order="wxyz")), T, P, Q, atol=1e-11)
    other = tmp_path / "o.csv"
    np.savetxt(other, np.column_stack([P, T, np.zeros_like(T), Q]), fmt="%.12g", delimiter=",")
    with pytest.raises(InputError, match="--columns"):
        read_demo(other)
    columns = (("t", "4"), ("x", "1"), ("y", "2"), ("z", "3"))
    columns += tuple((f"q{c}", str(6 + k)) for k, c in enumerate("xyzw"))
    assert_same_poses(read_demo(other, ReadOptions(columns=columns)), T, P, Q, atol=1e-11)


def test_columns_flag_maps_other_names(tmp_path):
    header = ["clock", "a", "b", "c", "d", "e", "f", "g"]
    path = table(tmp_path / "x.csv", header, rows(T, *P.T, *Q.T))
    with pytest.raises(InputError, match="missing column") as err:
        read_demo(path)
    assert str(err.value).startswith(f"{path}:1:") and "--columns" in str(err.value)
    columns = tuple(zip(["t", "x", "y", "z", "qx", "qy", "qz", "qw"], header, strict=True))
    assert_same_poses(read_demo(path, ReadOptions(columns=columns)), T, P, Q, atol=1e-11)
    with pytest.raises(InputError, match="no such column") as err:
        read_demo(path, ReadOptions(columns=(("t", "nope"),)))
    assert err.value.where == "--columns"


def test_no_time_column_and_sample_rate(tmp_path):
    header = ["x", "y", "z", "qx", "qy", "qz", "qw"]
    path = table(tmp_path / "log.csv", header, rows(*P.T, *Q.T))
    with pytest.raises(InputError, match="--sample-rate HZ"):
        read_demo(path)
    assert_same_poses(read_demo(path, ReadOptions(rate=50.0)), T, P, Q, atol=1e-11)
    # a rate also replaces times that are there, with a note
    timed = table(tmp_path / "timed.csv", ["t", *header], rows(T * 3.0, *P.T, *Q.T))
    rec = read_recording(timed, ReadOptions(rate=50.0))
    assert_same_poses(rec.trajectory, T, P, Q, atol=1e-11)
    assert any("replaces" in n for n in rec.notes)


@pytest.mark.parametrize(
    "name, unit, scale",
    [
        ("t", "ms", 1e3),
        ("t", "us", 1e6),
        ("t", "ns", 1e9),
        ("time_ms", None, 1e3),
        ("t_ns", None, 1e9),
    ],
)
def test_time_units(tmp_path, name, unit, scale):
    header = [name, "x", "y", "z", "qx", "qy", "qz", "qw"]
    path = table(tmp_path / "u.csv", header, rows(np.round(T * scale), *P.T, *Q.T), fmt="{:.15g}")
    assert_same_poses(read_demo(path, ReadOptions(time_unit=unit)), T, P, Q, atol=1e-11)


@pytest.mark.parametrize("scale", [1.0, 1e3, 1e6, 1e9])
def test_epoch_times_in_any_unit_start_at_zero(tmp_path, scale):
    epoch = (1_700_000_000.0 + T) * scale
    path = table(
        tmp_path / "e.csv",
        ["t", "x", "y", "z", "qx", "qy", "qz", "qw"],
        rows(epoch, *P.T, *Q.T),
        fmt="{:.19g}",
    )
    rec = read_recording(path, ReadOptions(time_unit="epoch"))
    assert_same_poses(rec.trajectory, T, P, Q, atol=1e-11, t_atol=2e-6)
    assert rec.t_origin == pytest.approx(1_700_000_000.0, abs=1e-5)


def test_units_flag_names_and_the_span_check(tmp_path):
    header = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]
    mm = table(tmp_path / "mm.csv", header, rows(T, *(1000 * P).T, *Q.T))
    with pytest.raises(InputError, match="--units mm") as err:
        read_demo(mm)
    assert str(err.value).startswith(str(mm)) and "\n" not in str(err.value)
    assert_same_poses(read_demo(mm, ReadOptions(units="mm")), T, P, Q, atol=1e-11)
    cm = table(tmp_path / "cm.csv", header, rows(T, *(100 * P).T, *Q.T))
    assert_same_poses(read_demo(cm, ReadOptions(units="cm")), T, P, Q, atol=1e-11)
    named = ["t", "x_mm", "y_mm", "z_mm", "qx", "qy", "qz", "qw"]
    path = table(tmp_path / "named.csv", named, rows(T, *(1000 * P).T, *Q.T))
    assert_same_poses(read_demo(path), T, P, Q, atol=1e-11)
    # metres stated on the command line: no span check (a 20 m odometry run)
    far = table(tmp_path / "far.csv", header, rows(T, *(100 * P).T, *Q.T))
    assert read_demo(far, ReadOptions(units="m")).position.max() > 10


def test_bad_cells_name_the_users_column_and_line(tmp_path):
    header = ["stamp", "px", "py", "pz", "ox", "oy", "oz", "ow"]
    columns = tuple(zip(["t", "x", "y", "z", "qx", "qy", "qz", "qw"], header, strict=True))
    data = [list(r) for r in rows(T, *P.T, *Q.T)]
    data[4][2] = "abc"
    path = table(tmp_path / "bad.csv", header, data)
    with pytest.raises(InputError) as err:
        read_demo(path, ReadOptions(columns=columns))
    assert str(err.value) == f"{path}:6: column 'py': expected a number, got 'abc'"
    data = [list(r) for r in rows(T, *P.T, *Q.T)]
    data[9][0] = data[8][0]
    path = table(tmp_path / "t.csv", header, data)
    with pytest.raises(InputError, match="column 'stamp': expected strictly increasing") as err:
        read_demo(path, ReadOptions(columns=columns))
    assert str(err.value).startswith(f"{path}:11:")


def test_gaps_in_an_aliased_file_are_dropped(tmp_path):
    header = ["time", "pos_x", "pos_y", "pos_z", "quat_x", "quat_y", "quat_z", "quat_w"]
    data = [list(r) for r in rows(T, *P.T, *Q.T)]
    for k in (3, 4, 50):
        data[k][1:] = [""] * 7
    data[60][5] = "nan"
    traj = read_demo(table(tmp_path / "g.csv", header, data))
    keep = np.setdiff1d(np.arange(len(T)), [3, 4, 50, 60])
    assert_same_poses(traj, T[keep], P[keep], Q[keep], atol=1e-11)


def test_flags_of_other_sources_are_refused(tmp_path):
    path = table(
        tmp_path / "a.csv", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"], rows(T, *P.T, *Q.T)
    )
    for options, flag in (
        (ReadOptions(topic="/pose"), "--topic"),
        (ReadOptions(demo_key="demo_0"), "--demo-key"),
        (ReadOptions(rigid_body="cup"), "--rigid-body"),
    ):
        with pytest.raises(InputError, match="does not apply") as err:
            read_demo(path, options)
        assert err.value.where == flag


def test_options_round_trip_through_parameters():
    options = ReadOptions(columns=(("t", "stamp"), ("x", "px")), rate=100.0, units="mm")
    assert ReadOptions.from_parameters(options.to_parameters(), "$") == options
    assert ReadOptions().to_parameters() == {}
    with pytest.raises(InputError, match="unknown reader option"):
        ReadOptions.from_parameters({"speed": 1}, "f.json: $.parameters.reader")
    with pytest.raises(InputError, match="one of m, cm, mm") as err:
        ReadOptions.from_parameters({"units": "inch"}, "f.json: $.parameters.reader")
    assert err.value.where == "f.json: $.parameters.reader"


def test_a_commented_header_names_the_columns(tmp_path):
    """``#`` lines are comments, but one just above the data naming every column is the header:
    a TUM-style file in another order is not read in TUM's order."""
    path = tmp_path / "other.txt"
    data = np.column_stack([T, Q[:, [3, 0, 1, 2]], P])
    body = "\n".join(" ".join(f"{v:.12g}" for v in row) for row in data)
    path.write_text("# recorded by a lab\n# time qw qx qy qz x y z\n" + body + "\n")
    assert_same_poses(read_demo(path), T, P, Q, atol=1e-11)
