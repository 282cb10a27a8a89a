"""The oracle: decisions by flag, an interactive session on a text stream, tolerance changes."""

from __future__ import annotations

import copy
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.core.fileio import read_json, write_json
from tacit.core.trajectory import Trajectory
from tacit.features.approve import (
    Session,
    apply_decisions,
    counts,
    detection_config,
    key_figures,
    plots_dir_for,
    tolerances,
)

ROOT = Path(__file__).resolve().parents[1]


def make_demo() -> Trajectory:
    """8 s at 50 Hz: rest 1 s, 0.08 m/s along x for 5 s, rest 2 s."""
    t = np.arange(0.0, 8.0 + 1e-9, 0.02)
    x = 0.4 + np.interp(t, [0.0, 1.0, 6.0, 8.0], [0.0, 0.0, 0.4, 0.4])
    position = np.stack([x, 0 * t, 0 * t + 0.1], axis=-1)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    return Trajectory(t, position, quat, source="demo.csv")


def make_doc() -> dict:
    def f(fid, kind, t0, t1, approved=None, **extra):
        return {"id": fid, "kind": kind, "t_start": t0, "t_end": t1, "approved": approved, **extra}

    return {
        "format": "tacit.features",
        "version": 1,
        "demo": "demo.csv",
        "parameters": {"speed_below": {"threshold": 0.1, "min_duration": 1.0}, "detector": "v2"},
        "features": [
            f("speed_below-1", "speed_below", 1.2, 5.8, threshold=0.1, max_speed=0.081, score=0.8),
            f("constant_speed-1", "constant_speed", 1.2, 5.8, speed=0.08),
            f("constant_direction-1", "constant_direction", 1.2, 5.8, direction=[1, 0, 0]),
            f("accelerating-1", "accelerating", 0.9, 1.3, acceleration=0.4),
            f("decelerating-1", "decelerating", 5.8, 6.1, acceleration=-0.4),
            f("intermediary_point-1", "intermediary_point", 2.0, 3.0, position=[0.5, 0, 0.1]),
            f("shaking-1", "shaking", 3.0, 4.0, approved=False, frequency=3.0, amplitude=0.01),
        ],
        "note": "kept as it is",
    }


def approvals(doc) -> dict:
    return {f["id"]: f["approved"] for f in doc["features"]}


# ----- flags -------------------------------------------------------------------------------
def test_accept_all():
    doc = make_doc()
    out = apply_decisions(doc, accept_all=True)
    assert set(approvals(out).values()) == {True}
    assert approvals(doc)["speed_below-1"] is None  # the input is not modified


def test_decisions_keep_every_other_field():
    doc = make_doc()
    out = apply_decisions(doc, accept=["speed_below-1"], reject=["accelerating-1"])
    for a, b in zip(doc["features"], out["features"], strict=True):
        assert {k: v for k, v in a.items() if k != "approved"} == {
            k: v for k, v in b.items() if k != "approved"
        }
    assert {k: v for k, v in doc.items() if k != "features"} == {
        k: v for k, v in out.items() if k != "features"
    }
    assert approvals(out)["speed_below-1"] is True and approvals(out)["accelerating-1"] is False
    assert counts(out) == (1, 2, 4)


def test_specific_decisions_win():
    out = apply_decisions(
        make_doc(),
        accept_all=True,
        reject_kinds=["accelerating", "decelerating"],
        accept=["decelerating-1"],
        reject=["shaking-1"],
    )
    a = approvals(out)
    assert a["accelerating-1"] is False and a["decelerating-1"] is True
    assert a["shaking-1"] is False and a["constant_speed-1"] is True
    out = apply_decisions(make_doc(), accept_kinds=["shaking"], reject_kinds=["speed_below"])
    a = approvals(out)
    assert a["shaking-1"] is True and a["speed_below-1"] is False and a["constant_speed-1"] is None


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"accept": ["speed_below-9"]}, "no feature with id 'speed_below-9'"),
        ({"reject": ["nope"]}, "no feature with id 'nope'"),
        (
            {"accept_kinds": ["speed_bellow"]},
            "unknown feature kind 'speed_bellow': expected one of",
        ),
        ({"reject_kinds": ["waypoint"]}, "unknown feature kind 'waypoint'"),
        ({"accept": ["shaking-1"], "reject": ["shaking-1"]}, "id 'shaking-1' is both accepted"),
        ({"accept_kinds": ["shaking"], "reject_kinds": ["shaking"]}, "kind 'shaking' is both"),
    ],
)
def test_bad_decisions_are_input_errors(kwargs, message):
    with pytest.raises(InputError, match=message):
        apply_decisions(make_doc(), where="f.json", **kwargs)


def test_an_invalid_file_is_refused_with_its_json_path():
    doc = make_doc()
    doc["features"][1]["approved"] = "maybe"
    with pytest.raises(InputError, match=r"f\.json: \$\.features\[1\]\.approved: expected boolean"):
        apply_decisions(doc, accept_all=True, where="f.json")


def test_key_figures():
    f = make_doc()["features"]
    assert key_figures(f[0]) == "max speed 0.081 m/s below threshold 0.1 m/s, score 0.80"
    assert key_figures(f[5]) == "position (0.500, 0.000, 0.100) m"
    assert key_figures(f[6]) == "3.00 Hz, amplitude 10.0 mm"
    hold = {"kind": "orientation_hold", "orientation": [0, 0, 0, 1], "tolerance": math.radians(5)}
    assert key_figures(hold) == "orientation (0.000, 0.000, 0.000, 1.000) within 5 deg"
    # tolerances keep their significant digits, however small (a re-detection at 0.03 deg)
    hold["tolerance"] = math.radians(0.03)
    assert key_figures(hold).endswith("within 0.03 deg")
    band = {"kind": "constant_speed", "speed": 0.05, "tolerance": 0.001}
    assert key_figures(band) == "speed 0.050 m/s, +-0.1 %"
    slow = {"kind": "speed_below", "max_speed": 0.0004, "threshold": 0.0005}
    assert "below threshold 0.0005 m/s" in key_figures(slow)


# ----- interactive ---------------------------------------------------------------------------
def run_session(answers: str, doc=None, **kwargs) -> tuple[dict, str]:
    out = io.StringIO()
    session = Session(doc or make_doc(), io.StringIO(answers), out, **kwargs)
    return session.run(), out.getvalue()


def test_session_answers(tmp_path):
    # y, N, a bad answer and a help request (asked again), a (all constant_direction),
    # r (all accelerating), n, yes
    answers = "y\nN\nmaybe\n?\na\nr\nn\nyes\n"
    doc, text = run_session(answers, demo=make_demo(), plots_dir=tmp_path / "plots")
    assert approvals(doc) == {
        "speed_below-1": True,
        "constant_speed-1": False,
        "constant_direction-1": True,
        "accelerating-1": False,
        "decelerating-1": False,
        "intermediary_point-1": True,
        "shaking-1": False,  # decided before: not asked
    }
    assert text.count("accept? [y/n/a/r/t/q/?]") == 8  # 6 features + 2 repeated questions
    assert "answers: y accept, n reject" in text
    assert "speed_below-1: speed_below 1.20-5.80 s (4.60 s)" in text
    assert "max speed 0.081 m/s below threshold 0.1 m/s" in text
    assert "approved 3, rejected 4, undecided 0" in text
    # one plot per asked feature, each a real PNG
    pngs = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert len(pngs) == 6 and "speed_below-1.png" in pngs
    assert f"plot: {tmp_path / 'plots' / 'speed_below-1.png'}" in text
    assert (tmp_path / "plots" / "speed_below-1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_accept_all_of_a_kind():
    doc = make_doc()
    doc["features"].append(dict(doc["features"][3], id="accelerating-2", t_start=6.5, t_end=7.0))
    doc2, text = run_session("n\nn\nn\na\nq\n", doc=doc)
    a = approvals(doc2)
    assert a["accelerating-1"] is True and a["accelerating-2"] is True
    assert "accepted 2 undecided accelerating feature(s)" in text
    assert a["decelerating-1"] is None and a["intermediary_point-1"] is None  # after q


def test_quit_and_end_of_input_leave_the_rest_undecided():
    doc, text = run_session("y\nq\n")
    assert list(approvals(doc).values()) == [True, None, None, None, None, None, False]
    doc, text = run_session("y\nn\n")  # input ends: as q
    assert list(approvals(doc).values()) == [True, False, None, None, None, None, False]
    assert "approved 1, rejected 2, undecided 4" in text


def test_no_demo_no_plots():
    _, text = run_session("q\n", plots_dir=None, demo=None)
    assert "plot:" not in text


class FakeRedetect:
    """Records the settings asked for; returns a narrower copy of the candidate."""

    def __init__(self, result: bool = True):
        self.calls = []
        self.result = result

    def __call__(self, demo, feature, changes, parameters, surfaces):
        self.calls.append((feature["id"], copy.deepcopy(changes), parameters))
        if not self.result:
            return []
        return [dict(feature, t_start=feature["t_start"] + 0.5, approved=None, score=0.5)]


def test_tolerance_change_replaces_the_candidate():
    fake = FakeRedetect()
    # constant_speed-1 is the 2nd candidate: n, then t with +-25 %, then y on the replacement
    doc, text = run_session("n\nt\n25\ny\nq\n", demo=make_demo(), redetect=fake)
    (call,) = fake.calls
    assert call[0] == "constant_speed-1"
    assert call[1] == {"constant_speed": {"tolerance": pytest.approx(0.25, abs=1e-12)}}
    assert call[2]["detector"] == "v2"  # the file's parameters reach the detector
    ids = [f["id"] for f in doc["features"]]
    assert ids[1] == "constant_speed-1.t1" and "constant_speed-1" not in ids
    new = doc["features"][1]
    assert new["approved"] is True and new["tolerance"] == pytest.approx(0.25)
    assert new["t_start"] == pytest.approx(1.7)
    assert "speed band +- [%] (now 15):" in text
    assert "re-detected: constant_speed-1.t1 (1.70-5.80 s) replace constant_speed-1" in text


def test_tolerance_change_in_degrees_and_percent():
    fake = FakeRedetect()
    doc = make_doc()
    doc["features"].insert(
        0,
        {
            "id": "cav-1",
            "kind": "constant_angular_velocity",
            "t_start": 1.0,
            "t_end": 3.0,
            "approved": None,
            "axis": [0, 0, 1],
            "rate": 0.5,
        },
    )
    doc["features"].insert(
        1,
        {
            "id": "oh-1",
            "kind": "orientation_hold",
            "t_start": 1.0,
            "t_end": 4.0,
            "approved": None,
            "orientation": [0, 0, 0, 1],
            "tolerance": math.radians(5),
        },
    )
    # cav: axis 20 deg, rate kept (empty line); oh: 8 deg, then q on the replacement
    doc, text = run_session("t\n20\n\ny\nt\nx\n8\nq\n", doc=doc, demo=make_demo(), redetect=fake)
    assert fake.calls[0][1] == {
        "constant_angular_velocity": {"axis_tolerance": pytest.approx(math.radians(20))}
    }
    assert fake.calls[1][1] == {"orientation_hold": {"tolerance": pytest.approx(math.radians(8))}}
    assert "axis tolerance [deg] (now 15):" in text and "rate band +- [%] (now 20):" in text
    assert "tolerance [deg] (now 5):" in text and "expected a positive number, got 'x'" in text
    cav = doc["features"][0]
    assert cav["id"] == "cav-1.t1" and cav["approved"] is True
    assert cav["axis_tolerance"] == pytest.approx(math.radians(20))
    assert "rate_tolerance" not in cav


def test_tolerance_change_that_finds_nothing_keeps_the_candidate():
    fake = FakeRedetect(result=False)
    doc, text = run_session("t\n0.05\ny\n", demo=make_demo(), redetect=fake)
    assert fake.calls[0][1] == {"speed_below": {"threshold": 0.05}}
    assert "no speed_below in 1.20-5.80 s with these settings; the candidate is unchanged" in text
    assert approvals(doc)["speed_below-1"] is True


def test_tolerance_change_where_there_is_none():
    fake = FakeRedetect()
    doc, text = run_session("n\nn\nn\nt\ny\nq\n", demo=make_demo(), redetect=fake)
    assert "accelerating has no tolerance to change" in text and not fake.calls
    assert approvals(doc)["accelerating-1"] is True
    _, text = run_session("t\nq\n", demo=None, redetect=fake)
    assert "no demonstration loaded: cannot re-detect" in text


def test_tolerances_table_matches_the_config():
    config = detection_config({}, {})
    for settings in tolerances().values():
        for s in settings:
            assert isinstance(getattr(getattr(config, s.section), s.key), float)
    config = detection_config(
        {"speed_below": {"threshold": 0.2}, "x": 1}, {"speed_below": {"threshold": 0.3}}
    )
    assert config.speed_below.threshold == 0.3


def test_tolerance_change_reruns_the_real_speed_detector():
    """The demo moves at 0.08 m/s: below 0.05 m/s nothing, below 0.12 m/s the slow part."""
    doc = make_doc()
    _, text = run_session("t\n0.05\nq\n", doc=copy.deepcopy(doc), demo=make_demo())
    assert "the candidate is unchanged" in text
    out, text = run_session("t\n0.12\ny\nq\n", doc=doc, demo=make_demo())
    new = out["features"][0]
    assert new["id"] == "speed_below-1.t1" and new["approved"] is True
    assert new["threshold"] == pytest.approx(0.12)
    assert new["max_speed"] == pytest.approx(0.08, abs=0.005)
    assert new["t_start"] == pytest.approx(1.0, abs=0.2) and new["t_end"] == pytest.approx(
        6.0, abs=0.2
    )


def test_redetection_sees_the_demo_as_detect_did(monkeypatch):
    """The recorded tool offset moves the reference point; the recorded rate is the grid's."""
    import tacit.features.detectors.signals as signals

    seen = {}
    real = signals.prepare

    def spy(demo, config=None, rate=None):
        seen["position"], seen["rate"] = demo.position.copy(), rate
        return real(demo, config, rate)

    monkeypatch.setattr(signals, "prepare", spy)
    doc = make_doc()
    doc["parameters"].update(tool_offset=[0.0, 0.0, 0.05], adapted={"rate": 25.0})
    run_session("t\n0.12\nq\n", doc=doc, demo=make_demo())
    assert seen["rate"] == 25.0
    np.testing.assert_allclose(
        seen["position"], make_demo().position + [0.0, 0.0, 0.05], atol=1e-12
    )
    doc["parameters"]["tool_offset"] = [0.0, 0.05]
    with pytest.raises(InputError, match=r"\$\.parameters\.tool_offset: expected 3 numbers"):
        run_session("q\n", doc=doc, demo=make_demo())


# ----- command line ----------------------------------------------------------------------------
@pytest.fixture
def files(tmp_path):
    make_demo().write(tmp_path / "demo.csv")
    write_json(tmp_path / "features.json", make_doc())
    return tmp_path


def test_cli_flags(files, capsys):
    src, out = str(files / "features.json"), str(files / "approved.json")
    assert (
        main(["approve", src, "--accept", "speed_below-1", "constant_speed-1", "--out", out]) == 0
    )
    a = approvals(read_json(out))
    assert (
        a["speed_below-1"] is True and a["constant_speed-1"] is True and a["accelerating-1"] is None
    )
    assert "2 approved, 1 rejected, 4 undecided" in capsys.readouterr().out
    assert main(["approve", src, "--all", "--reject-kind", "shaking", "--out", out]) == 0
    assert counts(read_json(out)) == (6, 1, 0)
    assert read_json(out)["note"] == "kept as it is"
    capsys.readouterr()
    assert main(["approve", src, "--reject", "shaking-9", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err == f"tacit approve: error: {src}: no feature with id 'shaking-9' in the file\n"
    assert main(["approve", src, "--out", out]) == 2
    assert "nothing to do" in capsys.readouterr().err


def test_cli_interactive_through_stdin(files):
    out = files / "approved.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "tacit",
            "approve",
            str(files / "features.json"),
            "--interactive",
            "--out",
            str(out),
        ],
        input="y\nn\nr\nq\n",
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    a = approvals(json.loads(out.read_text()))
    assert a["speed_below-1"] is True and a["constant_speed-1"] is False
    assert a["constant_direction-1"] is False and a["accelerating-1"] is None
    plots = plots_dir_for(out)
    assert plots == files / "approved_plots"
    assert sorted(p.name for p in plots.iterdir()) == [
        "accelerating-1.png",
        "constant_direction-1.png",
        "constant_speed-1.png",
        "speed_below-1.png",
    ]
    assert f"plot: {plots / 'speed_below-1.png'}" in proc.stdout
    assert "1 approved, 3 rejected, 3 undecided" in proc.stdout


def test_axis_hold_key_figures_and_its_cone_re_detected(tmp_path):
    """An axis hold shows its axis, direction, cone and worst angle; ``t`` changes the cone's
    half-angle and re-runs the real detector: carried upright, then tilted to pour, a hold with
    a 40 deg cone reaches further into the pour than the 15 deg one, and carries 40 deg."""
    from scipy.spatial.transform import Rotation

    from tacit.features.config import DetectionConfig
    from tacit.features.detect import detect, parameters
    from tacit.features.detectors.signals import prepare
    from tacit.perception.synthetic import MotionBuilder
    from tacit.perception.synthetic.noise import noise_model, observe

    m = MotionBuilder([0.40, -0.20, 0.10])
    m.dwell(1.0)
    m.line([0.55, 0.10, 0.25], speed=0.08)
    m.rotate([1, 0, 0], rate=0.7, duration=3.3, center=[0.55, 0.05, 0.25])
    m.dwell(1.0)
    demo = observe(m.build("test"), 60.0, noise_model("default"), np.random.default_rng(2))
    (hold,) = [f for f in detect(demo) if f.kind == "axis_hold" and f["upright"]]
    doc = {
        "format": "tacit.features",
        "version": 1,
        "parameters": parameters(DetectionConfig(), prepare(demo, DetectionConfig())),
        "features": [dict(hold.to_dict(), id="axis_hold-1", approved=None)],
    }
    figures = key_figures(doc["features"][0])
    assert figures.startswith("upright object axis (") and "within 15 deg of (" in figures
    assert f"worst {math.degrees(hold['max_angle']):.1f} deg" in figures
    out, text = run_session("t\n40\ny\n", doc=doc, demo=demo, plots_dir=tmp_path)
    assert (tmp_path / "axis_hold-1.png").stat().st_size > 1000  # speed and the axis angle
    assert "cone half-angle [deg] (now 15):" in text
    (new,) = out["features"]
    assert new["id"] == "axis_hold-1.t1" and new["approved"] is True
    assert new["tolerance"] == pytest.approx(math.radians(40))
    assert new["t_end"] > hold.t_end + 0.5
    tilt = Rotation.from_quat(demo.quat).apply(new["axis"]) @ np.asarray(new["direction"])
    inside = (demo.t >= new["t_start"]) & (demo.t <= new["t_end"])
    angles = np.degrees(np.arccos(np.clip(tilt[inside], -1, 1)))
    assert np.percentile(angles, 98) < 40 + 3  # the raw samples (with the tracker's glitches)
