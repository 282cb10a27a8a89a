"""``tacit convert`` and the reader flags of the verbs that read a demonstration: the same
sources everywhere, recorded in the features file so that compile and approve re-read the demo
as detect read it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from readers_truth import assert_same_poses, truth

from tacit.cli import main
from tacit.core.trajectory import Trajectory

T, P, Q = truth(n=600, rate=50.0)


def write_csv(path, header, data):
    path.write_text(
        ",".join(header) + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in data) + "\n"
    )
    return path


def test_convert_writes_the_contract_csv(tmp_path, capsys):
    src = write_csv(
        tmp_path / "log.csv",
        ["timestamp_ms", "x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz"],
        np.column_stack([T * 1e3, P * 1e3, Q[:, [3, 0, 1, 2]]]),
    )
    out = tmp_path / "demo.csv"
    assert main(["convert", str(src), "--out", str(out)]) == 0
    assert "read 600 poses" in capsys.readouterr().out
    assert out.read_text().startswith("t,x,y,z,qx,qy,qz,qw\n")
    assert_same_poses(Trajectory.read(out), T, P, Q, atol=1e-9)
    npz = tmp_path / "demo.npz"
    assert main(["convert", str(out), "--out", str(npz)]) == 0
    assert_same_poses(Trajectory.read(npz), T, P, Q, atol=1e-9)


def test_convert_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    src = write_csv(
        tmp_path / "mm.csv",
        ["t", "x", "y", "z", "qx", "qy", "qz", "qw"],
        np.column_stack([T, P * 1e3, Q]),
    )
    out = tmp_path / "demo.csv"
    assert main(["convert", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--units mm" in err and not out.exists()
    assert main(["convert", str(src), "--units", "mm", "--rate", "50", "--out", str(out)]) == 0
    assert_same_poses(Trajectory.read(out), T, P, Q, atol=1e-9)
    with pytest.raises(SystemExit) as exit_:
        main(["convert", str(src), "--units", "inch", "--out", str(out)])
    assert exit_.value.code == 2
    assert main(["convert", str(src), "--out", str(tmp_path / "demo.txt")]) == 2
    assert main(["convert", str(tmp_path / "nope.bag"), "--out", str(out)]) == 2
    assert "file not found" in capsys.readouterr().err


def test_detect_records_the_reader_and_compile_reuses_it(tmp_path, capsys):
    metres = write_csv(
        tmp_path / "m.csv", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"], np.column_stack([T, P, Q])
    )
    mm = write_csv(
        tmp_path / "mm.csv",
        ["stamp", "px", "py", "pz", "qx", "qy", "qz", "qw"],
        np.column_stack([T, P * 1e3, Q]),
    )
    columns = "t=stamp,x=px,y=py,z=pz"
    specs = {}
    for name, src, flags in (
        ("m", metres, []),
        ("mm", mm, ["--units", "mm", "--columns", columns]),
    ):
        features = tmp_path / f"{name}.features.json"
        approved = tmp_path / f"{name}.approved.json"
        spec = tmp_path / f"{name}.spec.json"
        assert main(["detect", str(src), *flags, "--out", str(features)]) == 0
        reader = json.loads(features.read_text())["parameters"].get("reader")
        assert reader == ({"columns": columns, "units": "mm"} if flags else None)
        assert main(["approve", str(features), "--all", "--out", str(approved)]) == 0
        assert main(["compile", str(approved), "--out", str(spec)]) == 0
        specs[name] = json.loads(spec.read_text())
    capsys.readouterr()
    np.testing.assert_allclose(
        specs["mm"]["start"]["position"], specs["m"]["start"]["position"], atol=1e-9
    )
    assert len(specs["mm"]["constraints"]) == len(specs["m"]["constraints"])
    # reader flags belong to --demo; the file's own demo is read as detect read it
    approved = tmp_path / "mm.approved.json"
    assert main(["compile", str(approved), "--units", "mm", "--out", str(tmp_path / "x.json")]) == 2
    assert "apply to --demo" in capsys.readouterr().err
    demo = ["--demo", str(mm), "--units", "mm", "--columns", columns]
    assert main(["compile", str(approved), *demo, "--out", str(tmp_path / "y.json")]) == 0
    out = tmp_path / "r"
    assert (
        main(["reconstruct", str(tmp_path / "m.spec.json"), "--units", "mm", "--out", str(out)])
        == 2
    )
    assert "--demo" in capsys.readouterr().err and not out.exists()


def _truncated(path, fraction=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    return path


def test_every_broken_source_is_exit_2_one_line_nothing_written(tmp_path, capsys):
    from test_readers_hdf5 import robomimic
    from test_readers_motive import motive
    from test_readers_rosbag import write_bag

    npz = tmp_path / "a.npz"
    Trajectory(T, P, Q).write(npz)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81garbage")
    take = tmp_path / "cut_take.csv"
    lines = motive(tmp_path / "take.csv").read_text().split("\n")
    take.write_text("\n".join(lines[:5]))  # cut inside the header rows
    sources = {
        "binary.csv": binary,
        "cut.npz": _truncated(npz),
        "cut.hdf5": _truncated(robomimic(tmp_path / "cut.hdf5")),
        "cut.bag": _truncated(
            write_bag(tmp_path / "cut.bag", "ros1", {"/p": "geometry_msgs/msg/PoseStamped"})
        ),
        "cut_take.csv": take,
    }
    for name, path in sources.items():
        out = tmp_path / f"{name}.out.csv"
        assert main(["convert", str(path), "--out", str(out)]) == 2, name
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(path) in err and "Traceback" not in err, (name, err)
        assert not out.exists(), name


def test_contradicting_rate_flags_are_exit_2_and_help_lists_every_exit_code(tmp_path, capsys):
    src = write_csv(
        tmp_path / "m.csv", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"], np.column_stack([T, P, Q])
    )
    out = tmp_path / "demo.csv"
    with pytest.raises(SystemExit) as stop:
        main(["convert", str(src), "--rate", "30", "--sample-rate", "60", "--out", str(out)])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and not out.exists()
    assert "--sample-rate 60 contradicts --rate 30" in err
    same = ["--rate", "50", "--sample-rate", "50"]
    assert main(["convert", str(src), *same, "--out", str(out)]) == 0
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for code in ("0 success", "2 bad input", "1 internal failure", "3 ran", "4 ran"):
        assert code in text, code
