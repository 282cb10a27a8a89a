"""Clock times (UNIX seconds) through the pipeline: a demo stamped with them is read from t = 0
with one note giving the clock time of that 0, the features file records it, compiled intervals
equal those of the same demo from 0, and clock-time labels are shifted by it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tacit.cli import main
from tacit.core.trajectory import Trajectory
from tacit.features.feature import _plain
from tacit.perception.readers import read_recording
from tacit.perception.synthetic import simulate

EPOCH = 1_715_692_366.123456  # [s] 2024-05-14 13:12:46.123456 UTC


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """The same demonstration from 0 and in UNIX seconds, detected, approved and compiled."""
    folder = tmp_path_factory.mktemp("clock")
    sim = simulate("carry_glass", seed=3, rate=60.0, noise="default")
    t = np.round(sim.demo.t - sim.demo.t[0], 6)  # a logger's microseconds
    Trajectory(t, sim.demo.position, sim.demo.quat).write(folder / "zero.csv")
    Trajectory(t + EPOCH, sim.demo.position, sim.demo.quat).write(folder / "clock.csv")
    docs = {}
    for name in ("zero", "clock"):
        features = folder / f"{name}.features.json"
        assert main(["detect", str(folder / f"{name}.csv"), "--out", str(features)]) == 0
        approved = folder / f"{name}.approved.json"
        assert main(["approve", str(features), "--all", "--out", str(approved)]) == 0
        spec = folder / f"{name}.spec.json"
        assert main(["compile", str(approved), "--out", str(spec)]) == 0
        docs[name] = (json.loads(features.read_text()), json.loads(spec.read_text()))
    return folder, docs, sim


def test_a_clock_time_demo_reads_from_zero_with_one_note(demos, capsys):
    folder, _, sim = demos
    rec = read_recording(folder / "clock.csv")
    assert rec.t_origin == pytest.approx(EPOCH, abs=1e-6)
    assert rec.trajectory.t[0] == 0.0
    np.testing.assert_allclose(rec.trajectory.t, sim.demo.t - sim.demo.t[0], atol=1e-6)
    notes = [n for n in rec.notes if "clock times" in n]
    assert len(notes) == 1 and "1715692366.123456" in notes[0] and "2024-05-14" in notes[0]
    assert read_recording(folder / "zero.csv").t_origin is None


def test_compiled_intervals_match_the_demo_from_zero(demos):
    _, docs, _ = demos
    (f_zero, s_zero), (f_clock, s_clock) = docs["zero"], docs["clock"]
    assert f_clock["parameters"]["reader"]["time_origin"] == pytest.approx(EPOCH, abs=1e-6)
    assert "reader" not in f_zero["parameters"]
    # the zero demo starts at its first sample; the clock demo's 0 is that same sample
    zero, clock = f_zero["features"], f_clock["features"]
    assert [f["id"] for f in clock] == [f["id"] for f in zero] and len(zero) > 3
    for a, b in zip(zero, clock, strict=True):
        assert b["t_start"] == pytest.approx(a["t_start"], abs=1e-6), a["id"]
        assert b["t_end"] == pytest.approx(a["t_end"], abs=1e-6), a["id"]
    assert s_clock["duration"] == pytest.approx(s_zero["duration"], abs=1e-6)
    constraints = zip(s_zero["constraints"], s_clock["constraints"], strict=True)
    for a, b in constraints:
        assert (b["t_start"], b["t_end"]) == pytest.approx((a["t_start"], a["t_end"]), abs=1e-6)


def test_clock_time_labels_are_shifted_by_the_recorded_origin(demos, capsys):
    folder, docs, sim = demos
    features, _ = docs["clock"]
    labels = {
        "format": "tacit.features",
        "version": 1,
        "features": [
            {**f, "approved": True, "t_start": f["t_start"] + EPOCH, "t_end": f["t_end"] + EPOCH}
            for f in features["features"]
        ],
    }
    (folder / "labels.json").write_text(json.dumps(labels))
    args = ["evaluate", str(folder / "clock.features.json"), "--truth", str(folder / "labels.json")]
    capsys.readouterr()
    assert main([*args, "--json"]) == 0
    total = json.loads(capsys.readouterr().out)["total"]
    assert total["fp"] == 0 and total["fn"] == 0 and total["tp"] == len(features["features"])


@pytest.mark.parametrize("value", [EPOCH, 1.7e9 + 1e-6, 12345.678901234, 0.3 + 1e-12, -EPOCH])
def test_written_numbers_keep_a_nanosecond_at_any_offset(value):
    assert abs(_plain(value) - value) <= max(1e-9, abs(value) * 1e-10)
