"""OptiTrack Motive CSV exports, written here in Motive's layout (metadata row, header rows,
rigid bodies with markers and quality columns, millimetres, occluded frames)."""

from __future__ import annotations

import numpy as np
import pytest
from readers_truth import assert_same_poses, truth

from tacit.core.errors import InputError
from tacit.perception.readers import ReadOptions, read_demo, read_recording

T, P, Q = truth(rate=120.0)
SCALE = {"Millimeters": 1000.0, "Centimeters": 100.0, "Meters": 1.0}


def motive(
    path,
    bodies=("cup",),
    units="Millimeters",
    rotation="Quaternion",
    labelled=True,
    time=True,
    occluded=(),
    poses=None,
):
    """A Motive 1.23 export: per rigid body Rotation X Y Z W, Position X Y Z, Mean Marker
    Error, then one Rigid Body Marker and one Marker; ``labelled``: the newer header whose first
    cells say Type/Name/ID (and a Parent row), else the older one with empty first cells.
    ``poses``: (t, p, q) [s, m] instead of the module's truth."""
    t, p, q = poses if poses is not None else (T, P, Q)
    meta = (
        f"Format Version,1.23,Take Name,Take 2024-05-01 10.00.00 AM,Take Notes,,"
        f"Capture Frame Rate,120.000000,Export Frame Rate,120.000000,"
        f"Capture Start Time,2024-05-01 10.00.00.000 AM,Capture Start Frame,0,"
        f"Total Frames in Take,{len(t)},Total Exported Frames,{len(t)},"
        f"Rotation Type,{rotation},Length Units,{units},Coordinate Space,Global"
    )
    types, names, ids, fields, axes = [], [], [], [], []
    for k, body in enumerate(bodies):
        columns = [("Rigid Body", body, "Rotation", a) for a in "XYZW"]
        columns += [("Rigid Body", body, "Position", a) for a in "XYZ"]
        columns += [("Rigid Body", body, "Mean Marker Error", "")]
        columns += [("Rigid Body Marker", f"{body}:Marker1", "Position", a) for a in "XYZ"]
        columns += [("Marker", f"{body}:Marker1", "Position", a) for a in "XYZ"]
        for kind, name, field, axis in columns:
            types.append(kind)
            names.append(name)
            ids.append(str(k + 1))
            fields.append(field)
            axes.append(axis)
    first = ("Type", "Name", "ID", "Parent") if labelled else ("", "", "", "")
    head = ["Frame", "Time (Seconds)"] if time else ["Frame"]
    pad = [""] * (len(head) - 1)
    lines = [meta, ""]
    lines.append(",".join(["", first[0], *pad[1:], *types] if labelled else ["", *pad, *types]))
    lines.append(",".join(["", first[1], *pad[1:], *names] if labelled else ["", *pad, *names]))
    lines.append(",".join(["", first[2], *pad[1:], *ids] if labelled else ["", *pad, *ids]))
    if labelled:
        lines.append(",".join(["", "Parent", *pad[1:], *[""] * len(types)]))
    lines.append(",".join(["", *pad, *fields]))
    lines.append(",".join([*head, *axes]))
    scale = SCALE[units] if units in SCALE else 1000.0
    for k in range(len(t)):
        cells = [str(k)] + ([f"{t[k]:.6f}"] if time else [])
        for b in range(len(bodies)):
            if k in occluded:
                cells += [""] * 14
                continue
            position = scale * (p[k] + b)
            cells += [f"{v:.9f}" for v in q[k]] + [f"{v:.6f}" for v in position] + ["0.000123"]
            cells += [f"{v:.6f}" for v in position] * 2
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("labelled", [True, False])
@pytest.mark.parametrize("units", ["Millimeters", "Centimeters", "Meters"])
def test_round_trip_in_its_length_units(tmp_path, labelled, units):
    path = motive(tmp_path / "take.csv", units=units, labelled=labelled, occluded=(7, 8))
    rec = read_recording(path)
    keep = np.setdiff1d(np.arange(len(T)), [7, 8])
    # Motive writes 6 decimals of its unit and 1e-9 in the quaternion
    assert_same_poses(rec.trajectory, np.round(T[keep], 6), P[keep], Q[keep], atol=6e-7)
    assert rec.reader == "Motive CSV export" and "rigid body cup" in rec.description


def test_several_rigid_bodies_need_the_name(tmp_path):
    path = motive(tmp_path / "two.csv", bodies=("cup", "tray"))
    with pytest.raises(InputError) as err:
        read_demo(path)
    assert "2 rigid bodies: cup, tray; choose one with --rigid-body" in str(err.value)
    traj = read_demo(path, ReadOptions(rigid_body="tray"))
    assert_same_poses(traj, np.round(T, 6), P + 1, Q, atol=6e-7)
    with pytest.raises(InputError, match="no rigid body 'mug'") as err:
        read_demo(path, ReadOptions(rigid_body="mug"))
    assert err.value.where == "--rigid-body"


def test_euler_rotations_and_unknown_units_are_refused(tmp_path):
    with pytest.raises(InputError, match="Rotation Type XYZ .* Quaternion") as err:
        read_demo(motive(tmp_path / "e.csv", rotation="XYZ"))
    assert str(err.value).startswith(f"{tmp_path / 'e.csv'}:1:")
    with pytest.raises(InputError, match="Length Units 'Inches'"):
        read_demo(motive(tmp_path / "i.csv", units="Inches"))


def test_frame_rate_without_a_time_column_and_units_override(tmp_path):
    rec = read_recording(motive(tmp_path / "nt.csv", time=False, labelled=False))
    assert_same_poses(rec.trajectory, T, P, Q, atol=6e-7)
    assert any("Export Frame Rate" in n for n in rec.notes)
    rec = read_recording(motive(tmp_path / "o.csv"), ReadOptions(units="cm"))
    np.testing.assert_allclose(rec.trajectory.position, 10 * P, atol=1e-5)
    assert any("overrides" in n and "Millimeters" in n for n in rec.notes)


def test_bad_cells_and_truncated_exports(tmp_path):
    path = motive(tmp_path / "bad.csv")
    lines = path.read_text().split("\n")
    cells = lines[20].split(",")
    cells[6] = "oops"  # cup Position X of frame 11 (file line 21)
    lines[20] = ",".join(cells)
    path.write_text("\n".join(lines))
    with pytest.raises(InputError) as err:
        read_demo(path)
    assert str(err.value) == f"{path}:21: column 'cup Position X': expected a number, got 'oops'"
    cut = tmp_path / "cut.csv"
    cut.write_text("\n".join(motive(tmp_path / "full.csv").read_text().split("\n")[:4]))
    with pytest.raises(InputError, match="no 'Frame,Time") as err:
        read_demo(cut)
    assert "\n" not in str(err.value)
    empty = tmp_path / "empty.csv"
    empty.write_text("\n".join(motive(tmp_path / "f2.csv").read_text().split("\n")[:8]))
    with pytest.raises(InputError, match="no data rows"):
        read_demo(empty)


def test_convert_and_detect_read_a_take(tmp_path, capsys):
    import json

    from tacit.cli import main
    from tacit.core.trajectory import Trajectory

    path = motive(tmp_path / "take.csv", bodies=("cup", "tray"))
    out = tmp_path / "demo.csv"
    assert main(["convert", str(path), "--rigid-body", "cup", "--out", str(out)]) == 0
    assert "positions in mm (written in m)" in capsys.readouterr().out
    assert_same_poses(Trajectory.read(out), np.round(T, 6), P, Q, atol=6e-7)
    features = tmp_path / "features.json"
    assert main(["detect", str(path), "--rigid-body", "cup", "--out", str(features)]) == 0
    doc = json.loads(features.read_text())
    assert doc["parameters"]["reader"] == {"rigid_body": "cup"}
