"""``tacit detect``: the features file it writes, its plot, and bad inputs (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tacit.cli import main
from tacit.features.io import read_features
from tacit.perception.synthetic import simulate, write_ply


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    sim = simulate("wipe_table", seed=1, rate=60.0, noise="default")
    sim.demo.write(out / "demo.csv")
    write_ply(out / "scene.ply", sim.scene_points)
    (out / "surfaces.json").write_text(
        json.dumps({"format": "tacit.surfaces", "version": 1, "surfaces": sim.surfaces})
    )
    return out


def test_detect_writes_valid_features_with_surfaces(sim_dir, capsys):
    out = sim_dir / "features.json"
    argv = ["detect", str(sim_dir / "demo.csv"), "--scene", str(sim_dir / "surfaces.json")]
    assert main(argv + ["--out", str(out), "--plot", str(sim_dir / "plot.png")]) == 0
    printed = capsys.readouterr().out
    fs = read_features(out)  # schema-validated
    assert fs.demo == "demo.csv" and fs.surfaces[0]["id"] == "table"
    kinds = {f.kind for f in fs.features}
    assert {"surface_proximity", "constant_speed", "orientation_hold"} <= kinds
    assert all(f.approved is None and 0.0 <= f.score <= 1.0 for f in fs.features)
    assert fs.parameters["speed_below"]["threshold"] == 0.1
    assert fs.parameters["adapted"]["position_noise"] == pytest.approx(0.0015, rel=0.2)
    assert "surface_proximity-1" in printed
    png = (sim_dir / "plot.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


def test_flags_and_config_reach_the_detectors(sim_dir, tmp_path):
    config = tmp_path / "cfg.toml"
    config.write_text("[constant_speed]\nmin_duration = 30.0\n")
    out = tmp_path / "f.json"
    argv = ["detect", str(sim_dir / "demo.csv"), "--config", str(config), "--speed-below", "0.2"]
    assert main(argv + ["--out", str(out), "--tool-offset", "0,0,-0.015"]) == 0
    fs = read_features(out)
    assert not [f for f in fs.features if f.kind == "constant_speed"]  # none lasts 30 s
    below = [f for f in fs.features if f.kind == "speed_below"]
    assert below and all(f["threshold"] == 0.2 for f in below)
    assert fs.parameters["tool_offset"] == [0.0, 0.0, -0.015]
    assert fs.surfaces == ()


def test_point_cloud_scene(sim_dir, tmp_path):
    out = tmp_path / "f.json"
    assert (
        main(
            [
                "detect",
                str(sim_dir / "demo.csv"),
                "--scene",
                str(sim_dir / "scene.ply"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    fs = read_features(out)
    top = fs.surfaces[0]
    assert abs(np.dot(top["normal"], [0, 0, 1])) > 0.999
    assert any(f.kind == "surface_proximity" and f["surface"] == top["id"] for f in fs.features)


BAD = [
    (["missing.csv"], "missing.csv"),
    (["{demo}", "--scene", "{dir}/nope.ply"], "nope.ply"),
    (["{demo}", "--scene", "{dir}/text.ply"], "text.ply"),
    (["{demo}", "--scene", "{dir}/empty.ply"], "empty.ply"),
    (["{demo}", "--config", "{dir}/bad.toml"], "bad.toml"),
    (["{demo}", "--speed-below", "-1"], "--speed-below"),
    (["{demo}", "--rate", "0"], "--rate"),
    (["{demo}", "--tool-offset", "1,2"], "--tool-offset"),
    (["{dir}/short.csv"], "short.csv"),
    (["{dir}/text.ply"], "text.ply"),
]


@pytest.mark.parametrize(("args", "named"), BAD)
def test_bad_inputs_exit_2_with_one_line(sim_dir, tmp_path, capsys, args, named):
    (tmp_path / "text.ply").write_text("this is not a point cloud\n")
    (tmp_path / "empty.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n"
    )
    (tmp_path / "bad.toml").write_text("[speed_below]\nthreshold = 'fast'\n")
    (tmp_path / "short.csv").write_text("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n")
    argv = [a.format(demo=sim_dir / "demo.csv", dir=tmp_path) for a in args]
    out = tmp_path / "out.json"
    assert main(["detect", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err and "Traceback" not in err
    assert not out.exists()
