"""tacit reconstruct end to end: files, metrics, an edited waypoint, an infeasible spec."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from test_problem import hand_demo, hand_spec

from tacit.cli import main
from tacit.features.spec import save_spec
from tacit.reconstruction.io import read_joint_csv

METHOD_KEYS = {"constraints", "joint_limits", "velocity_limits", "jerk", "duration", "solve_time"}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("reconstruct")
    hand_demo().write(root / "demo.csv")
    save_spec(hand_spec(), root / "spec.json")
    moved = hand_spec(waypoint=[0.50, 0.05, 0.15])  # the user moved the goal 5 cm along y
    save_spec(moved, root / "moved.json")
    far = hand_spec(waypoint=[1.60, 0.00, 0.30])  # beyond the Panda's reach
    save_spec(far, root / "far.json")
    return root


@pytest.fixture(scope="module")
def demo_run(files):
    out = files / "out"
    code = main([
        "reconstruct", str(files / "spec.json"), "--demo", str(files / "demo.csv"),
        "--out", str(out),
    ])  # fmt: skip
    assert code == 0
    return out


def test_writes_every_file_with_the_contract_keys(demo_run):
    for name in ("optimized.csv", "cloned.csv", "metrics.json", "replay.html"):
        assert (demo_run / name).is_file(), name
    metrics = json.loads((demo_run / "metrics.json").read_text())
    assert metrics["robot"] == "panda" and metrics["ee_frame"] == "panda_hand_tcp"
    assert len(metrics["grasp"]) == 7 and len(metrics["base"]) == 7
    np.testing.assert_allclose(metrics["base"], [0, 0, 0, 0, 0, 0, 1], atol=1e-12)
    for method in ("optimized", "cloned"):
        assert METHOD_KEYS <= set(metrics[method]), method
        assert [c["id"] for c in metrics[method]["constraints"]] == ["wp", "table", "slow",
                                                                     "upright"]  # fmt: skip
    t, q, names = read_joint_csv(demo_run / "optimized.csv")
    assert names == [f"panda_joint{i}" for i in range(1, 8)]
    assert q.shape == (121, 7) and t[0] == 0.0 and t[-1] == pytest.approx(6.0, abs=1e-6)
    assert np.min(1.0 / np.diff(t)) >= 20.0 - 1e-6  # the replay's own rate, at least 20 Hz


def test_optimised_holds_everything_and_beats_the_clone(demo_run):
    metrics = json.loads((demo_run / "metrics.json").read_text())
    opt, cloned = metrics["optimized"], metrics["cloned"]
    assert opt["all_held"], opt
    assert opt["solve_time"] > 0.0
    assert opt["jerk"] < 0.1 * cloned["jerk"]  # the clone replays 2 mm noise
    by_id = {c["id"]: c for c in cloned["constraints"]}
    assert not by_id["slow"]["held"]  # noise at 30 Hz makes the raw speed exceed the limit


def test_edited_waypoint_is_followed_by_the_optimiser_not_by_cloning(files):
    out = files / "out_moved"
    code = main([
        "reconstruct", str(files / "moved.json"), "--demo", str(files / "demo.csv"),
        "--out", str(out), "--no-html",
    ])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    opt = {c["id"]: c for c in metrics["optimized"]["constraints"]}
    cloned = {c["id"]: c for c in metrics["cloned"]["constraints"]}
    assert opt["wp"]["waypoint_error"] <= 0.01 + 1e-6 and opt["wp"]["held"]
    assert cloned["wp"]["waypoint_error"] >= 0.04 and not cloned["wp"]["held"]
    assert metrics["optimized"]["all_held"]
    assert not (out / "replay.html").exists()


def test_without_a_demo_only_the_optimised_replay(files):
    out = files / "out_nodemo"
    code = main(["reconstruct", str(files / "spec.json"), "--out", str(out), "--knots", "130",
                 "--no-html"])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert "cloned" not in metrics and not (out / "cloned.csv").exists()
    assert metrics["optimized"]["all_held"], metrics["optimized"]
    assert metrics["optimized"]["samples"] == 130


def test_unreachable_waypoint_exits_2_naming_the_constraint(files):
    out = files / "out_far"
    proc = subprocess.run(
        [sys.executable, "-m", "tacit", "reconstruct", str(files / "far.json"), "--out", str(out),
         "--no-html"],
        capture_output=True, text=True, timeout=300, env={"TACIT_QUIET": "1", "PATH": ""},
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "constraint wp (waypoint) cannot be held" in lines[0]
    assert "far.json" in lines[0] and " by " in lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_replays_below_20_hz_are_refused(files, capsys):
    code = main(["reconstruct", str(files / "spec.json"), "--out", str(files / "x"),
                 "--rate", "5"])  # fmt: skip
    assert code == 2
    assert "--rate" in capsys.readouterr().err
    code = main(["reconstruct", str(files / "spec.json"), "--out", str(files / "x"),
                 "--knots", "61"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert "--knots" in err and "at least 121 knots" in err
    assert not (files / "x").exists()


def test_unknown_ee_frame_exits_2_naming_the_flag(files, capsys):
    out = files / "out_ee"
    code = main(["reconstruct", str(files / "spec.json"), "--out", str(out),
                 "--ee-frame", "no_such_frame"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--ee-frame" in err and "'no_such_frame'" in err
    assert "panda_hand_tcp" in err  # the message lists the known frames
    assert not out.exists()


def test_a_slow_tracker_is_cloned_at_20_hz_at_least(tmp_path):
    """docs/formats.md: cloned.csv is at least 20 Hz even when the demo was tracked at 12 Hz."""
    from tacit.features.compile import compile_features
    from tacit.features.truth import label, labels_document
    from tacit.perception.synthetic import simulate

    sim = simulate("checkout_scan", seed=0, rate=12.0, noise="low")
    labels = [f for f in label(sim.clean, sim.surfaces, sim.segments)
              if f["kind"] == "intermediary_point"]  # fmt: skip
    spec, _ = compile_features(labels_document(labels, sim.surfaces), sim.demo)
    save_spec(spec, tmp_path / "spec.json")
    sim.demo.write(tmp_path / "demo.csv")
    out = tmp_path / "out"
    cmd = ["reconstruct", str(tmp_path / "spec.json"), "--demo", str(tmp_path / "demo.csv"),
           "--no-html", "--no-plots", "--out", str(out)]  # fmt: skip
    assert main(cmd) == 0
    t, _, _ = read_joint_csv(out / "cloned.csv")
    assert np.median(np.diff(t)) <= 1 / 20 + 1e-9 and len(t) > 20 * sim.demo.duration * 0.95


def _arc_spec():
    """A half circle of 6 cm radius on the table in 3 s, at a constant speed within 0.1 %."""
    import math

    from tacit.features.spec import TaskSpec

    centre = np.array([0.5, 0.0, 0.02])

    def point(s):
        return (
            centre + 0.06 * np.array([math.cos(math.pi * s), math.sin(math.pi * s), 0])
        ).tolist()

    path = [[1.0 + 3.0 * k / 30, *point(k / 30)] for k in range(31)]
    up = [0.0, 0.0, 0.0, 1.0]
    return TaskSpec.from_dict({
        "format": "tacit.spec", "version": 1, "duration": 5.0,
        "start": {"position": point(0), "orientation": up},
        "goal": {"position": point(1), "orientation": up},
        "constraints": [
            {"id": "table", "kind": "surface_contact", "t_start": 1.0, "t_end": 4.0,
             "source": [], "plane": {"normal": [0, 0, 1], "point": [0.5, 0, 0]},
             "offset": 0.02, "path": path},
            {"id": "steady", "kind": "constant_speed", "t_start": 1.0, "t_end": 4.0,
             "source": [], "speed": round(math.pi * 0.06 / 3.0, 6), "tolerance": 0.001},
        ],
    })  # fmt: skip


def _slow_spec():
    """10 cm along +y in 10 s under a 0.02 m/s limit (v_rest): never 'moving' to the judge."""
    from tacit.features.spec import TaskSpec

    a, b, up = [0.45, -0.15, 0.25], [0.45, -0.05, 0.25], [0.0, 0.0, 0.0, 1.0]
    return TaskSpec.from_dict({
        "format": "tacit.spec", "version": 1, "duration": 12.0,
        "start": {"position": a, "orientation": up}, "goal": {"position": b, "orientation": up},
        "constraints": [
            {"id": "slow", "kind": "speed_limit", "t_start": 1.0, "t_end": 11.0, "source": [],
             "max_speed": 0.02},
            {"id": "along_y", "kind": "direction", "t_start": 1.0, "t_end": 11.0, "source": [],
             "direction": [0, 1, 0]},
        ],
    })  # fmt: skip


@pytest.mark.parametrize("make", [_arc_spec, _slow_spec], ids=["tight band on an arc", "slow"])
def test_what_the_optimiser_holds_the_checker_sees_held(tmp_path, make):
    """Issue 16: a constant speed tightened to a 0.1 % band on a curve (the optimiser held its
    forward differences, the checker measured central ones: MISSED), and a speed limit of 0.02
    m/s under a direction (the object never 'moves' to the checker, which failed the direction):
    the rows now aim inside what the checker measures, and both hold."""
    save_spec(make(), tmp_path / "spec.json")
    out = tmp_path / "out"
    code = main(["reconstruct", str(tmp_path / "spec.json"), "--out", str(out), "--no-html",
                 "--no-plots"])  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 0 and metrics["optimized"]["all_held"], metrics["optimized"]["constraints"]
    assert metrics["optimized"]["missed"] == []


def test_a_missed_constraint_exits_3_with_every_output_written(tmp_path, capsys):
    """A shake shorter than one period cannot be judged at its frequency: the replay is written,
    metrics.json says which constraint is missed, stderr names it in one line, exit code 3."""
    from tacit.features.spec import TaskSpec

    a, up = [0.45, -0.05, 0.25], [0.0, 0.0, 0.0, 1.0]
    spec = TaskSpec.from_dict({
        "format": "tacit.spec", "version": 1, "duration": 3.0,
        "start": {"position": a, "orientation": up}, "goal": {"position": a, "orientation": up},
        "constraints": [{"id": "shake", "kind": "shaking", "t_start": 1.0, "t_end": 1.3,
                         "source": [], "frequency": 2.0, "amplitude": 0.02, "axis": [0, 0, 1]}],
    })  # fmt: skip
    save_spec(spec, tmp_path / "spec.json")
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["reconstruct", str(tmp_path / "spec.json"), "--out", str(out)]) == 3
    for name in ("optimized.csv", "metrics.json", "replay.html", "speed.png", "errors.png"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["optimized"]["missed"] == ["shake"]
    assert not metrics["optimized"]["constraints"][0]["held"]
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "misses 1 approved constraint" in lines[0], captured.err
    assert "shake (shaking)" in lines[0] and "metrics.json" in lines[0]
    assert "MISSED" in captured.out  # the table says so too


def _urdf_without_meshes(tmp_path):
    """The Panda URDF pointing at a package that exists nowhere."""
    from tacit.robots.registry import REGISTRY, robots_dir

    xml = (robots_dir() / REGISTRY["panda"].urdf).read_text()
    urdf = tmp_path / "lost" / "panda.urdf"
    urdf.parent.mkdir()
    urdf.write_text(xml.replace("package://example-robot-data/", "package://lost_meshes/"))
    return urdf


def test_a_urdf_whose_meshes_are_missing_exits_2_before_the_solve(files, tmp_path, monkeypatch,
                                                                   capsys):  # fmt: skip
    import tacit.reconstruction.reconstruct as rec

    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    urdf = _urdf_without_meshes(tmp_path)

    def no_solve(*args, **kwargs):
        raise AssertionError("the solve ran before the meshes were checked")

    monkeypatch.setattr(rec, "reconstruct", no_solve)
    out = tmp_path / "out"
    code = main(["reconstruct", str(files / "spec.json"), "--demo", str(files / "demo.csv"),
                 "--robot", str(urdf), "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and str(urdf) in err and "package 'lost_meshes'" in err
    assert not out.exists()


def test_an_internal_failure_leaves_no_output_behind(files, tmp_path, monkeypatch, capsys):
    from tacit.reconstruction import plots

    def broken(*args, **kwargs):
        raise RuntimeError("forced failure")

    monkeypatch.setattr(plots, "plot_reconstruction", broken)
    out = tmp_path / "new" / "out"  # a folder that did not exist
    argv = ["reconstruct", str(files / "spec.json"), "--demo", str(files / "demo.csv"),
            "--no-html"]  # fmt: skip
    assert main([*argv, "--out", str(out)]) == 1
    assert "forced failure" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    # an earlier run's outputs are left as they were, and nothing is added
    old = tmp_path / "old"
    old.mkdir()
    (old / "optimized.csv").write_text("earlier run\n")
    assert main([*argv, "--out", str(old)]) == 1
    assert [p.name for p in old.iterdir()] == ["optimized.csv"]
    assert (old / "optimized.csv").read_text() == "earlier run\n"
