"""The Python API (tacit.api) and the namespace: the tutorial page runs as written, from a
folder whose own modules are named like tacit's stages, and ``import tacit`` loads no stage."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def tutorial_code() -> str:
    text = (ROOT / "docs" / "tutorial.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 5, "the tutorial lost its code"
    return "\n".join(blocks)


def clashing_folder(folder: Path) -> Path:
    """A user's folder with modules named like tacit's stages (what broke a bare ``features``)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("features", "core", "robots", "perception", "reconstruction"):
        (folder / f"{name}.py").write_text(f"NAME = {name!r}  # the user's own module\n")
    return folder


@pytest.mark.slow
def test_the_tutorial_runs_from_a_folder_with_clashing_modules(tmp_path):
    folder = clashing_folder(tmp_path / "notebook")
    script = folder / "tutorial.py"
    script.write_text(tutorial_code() + "\nimport features\nassert features.NAME == 'features'\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run(
        [sys.executable, str(script)], cwd=folder, env={**env, "TACIT_QUIET": "1"},
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "constraints held" in done.stdout
    out = folder / "out"
    for name in ("optimized.csv", "cloned.csv", "metrics.json", "replay.html"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert all(c["held"] for c in metrics["optimized"]["constraints"])
    assert {c["kind"] for c in metrics["optimized"]["constraints"]} == {
        "waypoint", "speed_limit", "constant_speed", "axis_hold",
    }  # fmt: skip


def test_import_tacit_loads_no_stage(tmp_path):
    folder = clashing_folder(tmp_path)
    code = (
        "import sys, tacit\n"
        "stages = [m for m in sys.modules if m.startswith('tacit.')]\n"
        "heavy = [m for m in ('numpy', 'scipy', 'casadi', 'pinocchio') if m in sys.modules]\n"
        "print(stages, heavy)\n"
        "assert not stages and not heavy, (stages, heavy)\n"
        "assert callable(tacit.reconstruct)\n"
        "assert tacit.InputError.__module__ == 'tacit.core.errors'\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=folder, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_nothing_but_tacit_is_installed_at_top_level():
    from importlib.metadata import distribution

    dist = distribution("tacit-lfd")
    top = (dist.read_text("top_level.txt") or "").split()
    assert top in ([], ["tacit"]), top
    import tacit.core.errors as errors
    import tacit.features

    assert Path(errors.__file__).resolve() == ROOT / "core" / "errors.py"
    assert Path(tacit.features.__file__).resolve() == ROOT / "features" / "__init__.py"
    assert str(ROOT) not in [str(Path(p).resolve()) for p in sys.path if p], sys.path


def test_one_input_error_class_whatever_the_name(tmp_path):
    """A stage's InputError is tacit.InputError: the command line catches it (exit 2)."""
    import tacit
    from tacit.cli import main

    assert tacit.InputError is __import__("tacit.core.errors").core.errors.InputError
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\nzero,0,0,0,0,0,0,1\n")
    with pytest.raises(tacit.InputError, match=r"bad\.csv:3: column .t."):
        tacit.read_demo(bad)
    assert main(["detect", str(bad), "--out", str(tmp_path / "f.json")]) == 2


def test_approve_follows_the_command_line_rules(tmp_path):
    import tacit
    from tacit.features.approve import apply_decisions
    from tacit.perception.synthetic import simulate

    sim = simulate("carry_glass", seed=1)
    features = tacit.detect(sim.demo)
    assert len(features) > 0 and all(f.approved is None for f in features)
    first = features.features[0]
    approved = features.approve(kinds=["intermediary_point"], reject=[first.id])
    doc = apply_decisions(
        features.to_dict(), accept_kinds=["intermediary_point"], reject=[first.id]
    )
    assert approved.to_dict() == doc
    assert approved[first.id].approved is False
    assert all(f.kind == "intermediary_point" for f in approved.approved)
    with pytest.raises(tacit.InputError, match="unknown feature kind"):
        features.approve(kinds=["intermediary"])
    with pytest.raises(tacit.InputError, match="no feature with id"):
        features.approve(ids=["nothing-1"])
    path = tmp_path / "approved.json"
    approved.save(path)
    assert json.loads(path.read_text()) == doc


def test_detect_matches_the_command(tmp_path):
    """tacit.detect finds what tacit detect writes (the same features, to the file's digits)."""
    import tacit
    from tacit.cli import main
    from tacit.perception.synthetic import simulate, write_ply

    sim = simulate("wipe_table", seed=0)
    sim.demo.write(tmp_path / "demo.csv")
    write_ply(tmp_path / "scene.ply", sim.scene_points)
    argv = ["detect", str(tmp_path / "demo.csv"), "--scene", str(tmp_path / "scene.ply")]
    assert main([*argv, "--out", str(tmp_path / "features.json")]) == 0
    written = json.loads((tmp_path / "features.json").read_text())
    mine = tacit.detect(tmp_path / "demo.csv", scene=tmp_path / "scene.ply").to_dict()
    assert [f["id"] for f in mine["features"]] == [f["id"] for f in written["features"]]
    for a, b in zip(mine["features"], written["features"], strict=True):
        assert a["t_start"] == pytest.approx(b["t_start"], abs=1e-9)
        assert a["t_end"] == pytest.approx(b["t_end"], abs=1e-9)
    assert len(mine["surfaces"]) == len(written["surfaces"]) >= 1


def test_reconstruct_takes_poses_as_numbers_and_refuses_words():
    import tacit
    from tacit.api import _placement

    pose = _placement([0.1, 0.2, 0.0, 0, 0, 0, 1], "auto", "base")
    assert np.allclose(pose.translation, [0.1, 0.2, 0.0])
    assert _placement("auto", "auto", "base") == "auto" and _placement(None, "auto", "b") is None
    with pytest.raises(tacit.InputError, match="base"):
        _placement("somewhere", "auto", "base")
    with pytest.raises(tacit.InputError, match="7 numbers"):
        _placement([0, 0, 0], "ee", "grasp")


def test_detect_from_a_clock_time_file_records_its_origin(tmp_path):
    """A demo stamped with UNIX seconds reads from 0, and the features keep the clock time of
    that 0, as tacit detect's file does (evaluate shifts clock-time labels by it)."""
    import tacit
    from tacit.perception.synthetic import simulate

    simulate("carry_glass", seed=2).demo.write(tmp_path / "raw.csv")
    rows = (tmp_path / "raw.csv").read_text().splitlines()
    t0 = 1715692366.25
    zero, clock = [rows[0]], [rows[0]]
    for row in rows[1:]:  # both to the microsecond, as a logger writes them
        t, rest = row.split(",", 1)
        zero.append(f"{float(t):.6f},{rest}")
        clock.append(f"{float(t) + t0:.6f},{rest}")
    (tmp_path / "zero.csv").write_text("\n".join(zero) + "\n")
    shifted = tmp_path / "clock.csv"
    shifted.write_text("\n".join(clock) + "\n")
    notes: list[str] = []
    features = tacit.detect(shifted, notes=notes)
    assert features.parameters["reader"]["time_origin"] == pytest.approx(t0, abs=1e-6)
    assert features.demo == str(shifted.resolve())
    assert any("clock" in n for n in notes), notes
    same = tacit.detect(tmp_path / "zero.csv")
    assert [f.id for f in features] == [f.id for f in same]
    for a, b in zip(features, same, strict=True):
        assert a.t_start == pytest.approx(b.t_start, abs=1e-5)
