"""Readings a user would question get one line each (a span, a rate, rows read as gaps, a
surface facing away from z), and ``--up`` turns a recording's up axis to z on every verb."""

from __future__ import annotations

import json

import numpy as np
import pytest
from readers_truth import assert_same_poses, truth
from scipy.spatial.transform import Rotation
from test_readers_motive import motive

from tacit.cli import main
from tacit.core.trajectory import Trajectory
from tacit.perception.readers import ReadOptions, read_recording
from tacit.perception.readers.base import up_rotation
from tacit.perception.synthetic import simulate

T, P, Q = truth(n=300, rate=50.0)
HEADER = "t,x,y,z,qx,qy,qz,qw"


def write(path, t, p, q, header=HEADER):
    rows = np.column_stack([t, p, q])
    path.write_text(header + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows))
    return path


def notes_with(recording, text):
    return [n for n in recording.notes if text in n]


def test_a_plausible_demo_has_no_note(tmp_path):
    assert read_recording(write(tmp_path / "d.csv", T, P, Q)).notes == ()


def test_metres_read_as_millimetres_get_a_span_note(tmp_path):
    path = write(tmp_path / "d.csv", T, P, Q)
    rec = read_recording(path, ReadOptions(units="mm"))
    (note,) = notes_with(rec, "positions span only")
    span = np.max(np.ptp(P, axis=0))  # [m] read as mm: a thousandth of it
    assert f"{span:.3g} mm" in note and "--units mm" in note


@pytest.mark.parametrize(("unit", "scale", "rate"), [("ms", 1.0, 5e4), ("s", 1e3, 0.05)])
def test_a_time_unit_read_wrong_gets_a_rate_note(tmp_path, unit, scale, rate):
    path = write(tmp_path / "d.csv", T * scale, P, Q, "time,x,y,z,qx,qy,qz,qw")
    rec = read_recording(path, ReadOptions(time_unit=unit))
    (note,) = notes_with(rec, "sampled at")
    assert f"{rate:.4g} Hz" in note and "--time-unit" in note


def test_nan_inf_and_a_row_cut_short_are_one_note_with_the_first_line(tmp_path):
    path = write(tmp_path / "d.csv", T, P, Q)
    lines = path.read_text().split("\n")
    lines[5] = lines[5].replace(lines[5].split(",")[2], "nan", 1)  # line 6 of the file
    lines[9] = lines[9].replace(lines[9].split(",")[1], "inf", 1)
    lines[20] = ",".join(lines[20].split(",")[:1]) + ",,,,,,,"  # an occluded frame
    lines[-1] = ",".join(lines[-1].split(",")[:4])  # cut mid-row
    path.write_text("\n".join(lines))
    for options in (None, ReadOptions(units="m")):  # the contract CSV and the text reader
        rec = read_recording(path, options)
        (note,) = notes_with(rec, "read as gaps")
        assert note.startswith("4 of 300 poses") and note.endswith(f"{path}:6"), note
        assert "inf" in note and len(rec.trajectory) == 296


@pytest.mark.parametrize("axis", ["y", "-y", "x", "-x", "-z", "z"])
def test_up_turns_the_recordings_up_axis_to_z(tmp_path, axis):
    rot = up_rotation(axis)
    assert np.allclose(
        rot.apply(np.eye(3)["xyz".index(axis[-1])] * (-1 if "-" in axis else 1)),
        [0, 0, 1],
        atol=1e-12,
    )
    recorded = rot.inv()
    path = write(
        tmp_path / "d.csv", T, recorded.apply(P), (recorded * Rotation.from_quat(Q)).as_quat()
    )
    rec = read_recording(path, ReadOptions(up=axis))
    assert_same_poses(rec.trajectory, T, P, Q, atol=1e-9)


def test_a_motive_export_names_its_default_y_up(tmp_path):
    path = tmp_path / "take.csv"
    motive(path)
    (note,) = notes_with(read_recording(path), "y-up")
    assert "--up y" in note
    assert notes_with(read_recording(path, ReadOptions(up="y")), "y-up") == []


def test_detect_notes_surfaces_facing_another_axis_and_records_up(tmp_path, capsys):
    sim = simulate("wipe_table", seed=1, rate=60.0, noise="default")
    y_up = up_rotation("y").inv()  # the same demo as a y-up tracker records it
    quat = (y_up * sim.demo.rotation).as_quat()
    Trajectory(sim.demo.t, y_up.apply(sim.demo.position), quat).write(tmp_path / "d.csv")
    out = tmp_path / "f.json"
    args = ["detect", str(tmp_path / "d.csv"), "--infer-surfaces", "--out", str(out)]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert err.count("face y, none faces z") == 1 and "--up y" in err
    assert main([*args, "--up", "y"]) == 0
    assert "none faces z" not in capsys.readouterr().err
    doc = json.loads(out.read_text())
    assert doc["parameters"]["reader"] == {"up": "y"}
    assert any(abs(s["normal"][2]) > 0.99 for s in doc["surfaces"])


def test_grasp_ee_on_a_tracked_object_warns_once(tmp_path, capsys):
    from tacit.commands.reconstruct import ee_grasp_warning

    sim = simulate("carry_glass", seed=0, rate=30.0, noise="none")  # the glass' z is up
    warning = ee_grasp_warning("unused", sim.demo)
    assert warning and "upward for 100% of the demonstration" in warning
    assert "default top grasp" in warning and "kinesthetic" in warning
    flipped = Rotation.from_rotvec([np.pi, 0, 0])  # an end effector pointing down
    tcp = Trajectory(sim.demo.t, sim.demo.position, (sim.demo.rotation * flipped).as_quat())
    assert ee_grasp_warning("unused", tcp) is None
    spec = {
        "format": "tacit.spec",
        "version": 1,
        "duration": 4.0,
        "start": {"position": [0.4, 0, 0.1], "orientation": [0, 0, 0, 1]},
        "goal": {"position": [0.5, 0, 0.1], "orientation": [0, 0, 0, 1]},
        "constraints": [],
    }
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    # the warning comes before any work: a missing scene then stops the command (exit 2)
    argv = ["reconstruct", str(tmp_path / "spec.json"), "--grasp", "ee"]
    argv += ["--scene", str(tmp_path / "none.ply"), "--out", str(tmp_path / "r")]
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("tacit reconstruct: warning: --grasp ee points the gripper's")
    assert "of the spec's poses" in err[0] and len(err) == 2
