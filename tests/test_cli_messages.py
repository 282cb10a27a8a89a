"""What a user reads: summaries, tables and messages of the verbs, on inputs beyond the happy path
(issue 16, item 8): epoch timestamps, gaps, misspelt keys, a closed pipe, a task script demo."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.features.schemas import validate_features, validate_spec

ROOT = Path(__file__).resolve().parents[1]


def _run(*argv: str, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "TACIT_QUIET": "1"}
    return subprocess.run(
        [sys.executable, "-m", "tacit", *argv], capture_output=True, text=True, env=env, **kwargs
    )


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """A simulated turn_knob demo (seed 0) with its labels and detected features."""
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "turn_knob", "--out", str(out)]) == 0
    assert main(["detect", str(out / "demo.csv"), "--out", str(out / "features.json")]) == 0
    return out


# ----- simulate: the summary line --------------------------------------------------------------
def test_simulate_without_true_features_has_no_stray_colon(tmp_path, capsys):
    script = tmp_path / "still.json"
    script.write_text(
        json.dumps({"start": {"position": [0.4, 0, 0.1]}, "steps": [{"dwell": {"duration": 0.5}}]})
    )
    assert main(["simulate", str(script), "--out", str(tmp_path / "out")]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "labels.json" in ln)
    assert line.rstrip().endswith("labels.json 0 true features"), repr(line)


# ----- detect: epoch timestamps and gaps -----------------------------------------------------
def test_epoch_timestamps_keep_their_fractions_and_the_table_its_columns(sim, tmp_path, capsys):
    demo = Trajectory.read(sim / "demo.csv")
    keep = np.ones(len(demo), bool)
    keep[100:110] = keep[300] = False  # two gaps: 11 and 2 frames
    keep[400:480] = False  # a long one, 1.35 s
    epoch = 1.7e9  # [s] a tracker that writes Unix time
    moved = Trajectory(demo.t[keep] + epoch, demo.position[keep], demo.quat[keep])
    moved.write(tmp_path / "epoch.csv")
    back = Trajectory.read(tmp_path / "epoch.csv")  # 9 significant digits lost the fraction
    np.testing.assert_allclose(back.t - epoch, demo.t[keep], atol=1e-6)  # doubles at 1.7e9 s

    capsys.readouterr()
    out = tmp_path / "f.json"
    assert main(["detect", str(tmp_path / "epoch.csv"), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    # clock times are read from 0 (the first pose), with one note giving its clock time
    assert captured.err.count("clock times: t = 0 is the first pose, at 1700000000.") == 1
    assert "3 tracking gap(s), longest 1.35 s at t = 6.65 s" in lines[0], lines[0]
    assert "1 over 1 s: features split there" in lines[0]
    header, rows = lines[1], [ln for ln in lines[2:] if not ln.startswith("wrote")]
    assert rows
    # every row's columns end where the header's do
    for name in ("t_start", "t_end", "score"):
        end = header.index(name) + len(name)
        for row in rows:
            assert row[end - 1] != " " and row[end] == " ", (name, header, row)


def test_detect_says_when_there_are_no_gaps(sim, capsys):
    assert main(["detect", str(sim / "demo.csv"), "--out", str(sim / "again.json")]) == 0
    assert "no tracking gaps" in capsys.readouterr().out.splitlines()[0]


# ----- misspelt keys ---------------------------------------------------------------------------
def test_a_misspelt_spec_key_is_an_unknown_key_with_a_suggestion():
    doc = {
        "format": "tacit.spec",
        "version": 1,
        "duration": 4.0,
        "start": {"position": [0.4, 0, 0.1], "orientation": [0, 0, 0, 1]},
        "goal": {"position": [0.5, 0, 0.1], "orientation": [0, 0, 0, 1]},
        "constraints": [
            {"id": "slow", "kind": "speed_limit", "t_start": 0, "t_end": 1, "source": [],
             "max_speed": 0.1},
            {"id": "wp", "kind": "waypoint", "t_start": 1, "t_end": 2, "source": [],
             "positon": [0.45, 0, 0.2], "tolerance": 0.01},
        ],
    }  # fmt: skip
    with pytest.raises(InputError) as info:
        validate_spec(doc, "spec.json")
    message = str(info.value)
    assert message.startswith("spec.json: $.constraints[1].positon: unknown field")
    assert "did you mean 'position'?" in message and "missing" not in message
    # a misspelt optional key, and one at the top level
    good = copy.deepcopy(doc)
    good["constraints"][1]["position"] = good["constraints"][1].pop("positon")
    validate_spec(good, "spec.json")
    typo = copy.deepcopy(good)
    typo["constraints"][1]["tolerence"] = typo["constraints"][1].pop("tolerance")
    with pytest.raises(InputError, match=r"\$\.constraints\[1\]\.tolerence: .*'tolerance'\?"):
        validate_spec(typo, "spec.json")
    typo = copy.deepcopy(good)
    typo["duraton"] = typo.pop("duration")
    with pytest.raises(InputError, match=r"spec\.json: \$\.duraton: .*did you mean 'duration'\?"):
        validate_spec(typo, "spec.json")
    # a key that resembles nothing is still an unknown key, without a guess
    typo = copy.deepcopy(good)
    typo["constraints"][0]["colour"] = "red"
    with pytest.raises(InputError) as info:
        validate_spec(typo, "spec.json")
    assert "$.constraints[0].colour: unknown field" in str(info.value)
    assert "did you mean" not in str(info.value)


def test_a_misspelt_features_key_is_named_as_such(sim):
    doc = json.loads((sim / "features.json").read_text())
    i = next(k for k, f in enumerate(doc["features"]) if f["kind"] == "intermediary_point")
    doc["features"][i]["positon"] = doc["features"][i].pop("position")
    with pytest.raises(InputError) as info:
        validate_features(doc, "features.json")
    message = str(info.value)
    assert message.startswith(f"features.json: $.features[{i}].positon: unknown field")
    assert "did you mean 'position'?" in message
    # the file allows extra figures, and a missing field without a look-alike stays missing
    del doc["features"][i]["positon"]
    doc["features"][i]["max_wobble"] = 0.1
    with pytest.raises(InputError, match=rf"\$\.features\[{i}\]\.position: missing required"):
        validate_features(doc, "features.json")


# ----- a closed pipe ---------------------------------------------------------------------------
def test_output_into_a_closed_pipe_is_no_error(sim):
    """``tacit evaluate --json | head``: the reader goes away; no traceback, no "internal
    error", the shell's code for a broken pipe."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte
    env = dict(os.environ)
    argv = ["evaluate", "--json", "--truth", str(sim / "labels.json"), str(sim / "features.json")]
    done = subprocess.run(
        [sys.executable, "-m", "tacit", *argv], stdout=write, stderr=subprocess.PIPE, env=env,
        text=True, timeout=120,
    )  # fmt: skip
    os.close(write)
    assert done.returncode == 141, done.stderr
    assert done.stderr == "", done.stderr


# ----- demo: task scripts and what the oracle approves ----------------------------------------
def test_demo_takes_a_task_script(tmp_path):
    script = tmp_path / "task.yaml"
    script.write_text(
        "start: {position: [0.40, -0.20, 0.10], orientation: [0, 0, 0, 1]}\n"
        "steps:\n"
        "  - dwell: {duration: 1.0}\n"
        "  - reach: {position: [0.45, -0.10, 0.25], duration: 1.5}\n"
        "  - dwell: {duration: 1.5}\n"
        "  - line: {to: [0.60, 0.15, 0.25], speed: 0.06, ramp: 0.4}\n"
        "  - dwell: {duration: 1.0}\n"
    )
    out = tmp_path / "demo"
    done = _run("demo", "--task", str(script), "--kinds", "intermediary_point", "--out", str(out),
                timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "reconstruction" / "metrics.json").read_text())
    assert [c["kind"] for c in metrics["optimized"]["constraints"]] == ["waypoint"]
    bad = _run("demo", "--task", str(script), "--kinds", "accelerating", "--out", str(out / "x"))
    assert bad.returncode == 2 and "--kinds" in bad.stderr and not (out / "x").exists()


@pytest.mark.parametrize("task", ["checkout_scan", "shake_bottle"])
def test_demo_shows_what_the_optimiser_keeps_and_the_clone_does_not(task, tmp_path):
    out = tmp_path / task
    done = _run("demo", "--task", task, "--out", str(out), timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "reconstruction" / "metrics.json").read_text())
    optimized = {c["id"]: c["held"] for c in metrics["optimized"]["constraints"]}
    cloned = {c["id"]: c["held"] for c in metrics["cloned"]["constraints"]}
    assert all(optimized.values()), optimized
    assert not all(cloned.values()), f"the clone holds everything the demo approved: {cloned}"


# ----- the console script's exit ---------------------------------------------------------------
def test_the_console_script_ends_at_once_and_says_everything(sim, tmp_path):
    """``python -m tacit`` ends with ``os._exit`` after the verb (no teardown of its objects):
    its output is all there, its exit code the verb's; under cProfile it ends as usual, so that
    the profile is written."""
    done = _run("compile", str(sim / "features.json"), "--out", str(tmp_path / "s.json"))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() and (tmp_path / "s.json").exists()
    bad = _run("compile", str(tmp_path / "missing.json"), "--out", str(tmp_path / "t.json"))
    assert bad.returncode == 2
    assert bad.stderr.strip().startswith("tacit compile: error:") and "missing.json" in bad.stderr
    profile = tmp_path / "run.prof"
    env = {**os.environ, "TACIT_QUIET": "1"}
    profiled = subprocess.run(
        [sys.executable, "-m", "cProfile", "-o", str(profile), "-m", "tacit", "compile",
         str(tmp_path / "missing.json"), "--out", str(tmp_path / "t.json")],
        capture_output=True, text=True, env=env,
    )  # fmt: skip
    # (cProfile itself swallows the exit code: its runner catches SystemExit)
    assert "tacit compile: error:" in profiled.stderr and profile.stat().st_size > 0
