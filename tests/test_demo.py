"""tacit demo end to end: every stage through the real verbs, the files each one leaves."""

import os
import subprocess
import sys

import pytest

from tacit.core.fileio import read_json
from tacit.features.io import read_features
from tacit.features.spec import load_spec
from tacit.reconstruction.io import read_joint_csv


def test_demo_runs_the_whole_pipeline(tmp_path):
    out = tmp_path / "demo"
    cmd = [
        sys.executable,
        "-m",
        "tacit",
        "demo",
        "--task",
        "pour",
        "--seed",
        "1",
        "--out",
        str(out),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    for name in (
        "demo.csv",
        "scene.ply",
        "labels.json",
        "features.json",
        "approved.json",
        "spec.json",
        "features.png",
    ):
        assert (out / name).is_file(), name
    approved = read_features(out / "approved.json")
    kinds = {f.kind for f in approved.features if f.approved}
    # the oracle approves only what matters for pouring, and nothing stays undecided
    assert kinds == {"intermediary_point", "constant_angular_velocity"}
    assert all(f.approved is not None for f in approved.features)
    spec = load_spec(out / "spec.json")
    assert {c.kind for c in spec.constraints} == {"waypoint", "angular_velocity"}
    rec = out / "reconstruction"
    for name in ("optimized.csv", "cloned.csv", "metrics.json", "replay.html", "speed.png"):
        assert (rec / name).is_file(), name
    metrics = read_json(rec / "metrics.json")
    assert metrics["robot"] == "panda" and metrics["ee_frame"] == "panda_hand_tcp"
    held = [c["held"] for c in metrics["optimized"]["constraints"]]
    assert held and all(held), metrics["optimized"]["constraints"]
    t, q, names = read_joint_csv(rec / "optimized.csv")
    assert len(names) == 7 and q.shape == (len(t), 7) and (len(t) - 1) / t[-1] >= 20.0
    assert "held" in done.stdout and "optimized" in done.stdout


@pytest.mark.parametrize(
    "flags, words", [(["--task", "juggle"], "unknown task"), (["--robot", "r2d2"], "unknown robot")]
)
def test_demo_rejects_bad_flags_before_any_work(tmp_path, flags, words):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "tacit", "demo", *flags, "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and words in done.stderr
    assert done.stderr.count("\n") == 1 and not out.exists()


def test_demo_refuses_a_urdf_whose_meshes_are_missing_before_any_work(tmp_path):
    from tacit.robots.registry import REGISTRY, robots_dir

    xml = (robots_dir() / REGISTRY["panda"].urdf).read_text()
    urdf = tmp_path / "panda.urdf"
    urdf.write_text(xml.replace("package://example-robot-data/", "package://lost_meshes/"))
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "tacit", "demo", "--robot", str(urdf), "--out", str(out)]
    env = {k: v for k, v in os.environ.items() if k != "ROS_PACKAGE_PATH"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and str(urdf) in done.stderr
    assert "package 'lost_meshes' not found" in done.stderr and not out.exists()
