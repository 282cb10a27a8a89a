"""The oracle walks phases first: ``o`` opens a phase's details, each plot shows what the kind's
definition measures, and ``--web`` serves the same decisions behind a token."""

from __future__ import annotations

import io
import json
import math
import re
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.core.fileio import write_json
from tacit.core.trajectory import Trajectory
from tacit.features.approve import Session, plot_signals
from tacit.features.measure import measure

ROOT = Path(__file__).resolve().parents[1]


def make_demo() -> Trajectory:
    """8 s at 50 Hz: rest 1 s, along x for 5 s at 0.08 m/s, 5 cm above z = 0, rest 2 s; the
    object tilts about x by 0 -> 10 deg over the motion."""
    t = np.arange(0.0, 8.0 + 1e-9, 0.02)
    x = 0.4 + np.interp(t, [0.0, 1.0, 6.0, 8.0], [0.0, 0.0, 0.4, 0.4])
    position = np.stack([x, 0 * t, 0 * t + 0.05], axis=-1)
    tilt = np.radians(np.interp(t, [0.0, 1.0, 6.0, 8.0], [0.0, 0.0, 10.0, 10.0]))
    quat = Rotation.from_rotvec(np.stack([tilt, 0 * t, 0 * t], axis=-1)).as_quat()
    return Trajectory(t, position, quat, source="demo.csv")


def make_doc() -> dict:
    def f(fid, kind, t0, t1, parent=None, **extra):
        return {"id": fid, "kind": kind, "t_start": t0, "t_end": t1, "approved": None,
                "parent": parent, **extra}  # fmt: skip

    table = {"id": "table", "normal": [0, 0, 1], "point": [0.5, 0, 0],
             "axes": [[1, 0, 0], [0, 1, 0]], "extent": [[-0.5, 0.5], [-0.5, 0.5]]}  # fmt: skip
    return {
        "format": "tacit.features",
        "version": 1,
        "demo": "demo.csv",
        "parameters": {},
        "surfaces": [table],
        "features": [
            f(
                "axis_hold-1",
                "axis_hold",
                0.0,
                8.0,
                axis=[0, 0, 1],
                direction=[0, 0, 1],
                tolerance=math.radians(15),
            ),  # fmt: skip
            f("movement-1", "movement", 1.0, 6.0),
            f("accelerating-1", "accelerating", 0.9, 1.3, "movement-1", acceleration=0.4),
            f(
                "surface_proximity-1", "surface_proximity", 1.0, 6.0, surface="table", distance=0.05
            ),  # fmt: skip
            f("constant_speed-1", "constant_speed", 1.2, 5.8, "movement-1", speed=0.08),
            f("decelerating-1", "decelerating", 5.8, 6.1, "movement-1", acceleration=-0.4),
        ],
    }


def run_session(answers: str, doc=None, **kwargs) -> tuple[dict, str]:
    out = io.StringIO()
    session = Session(doc or make_doc(), io.StringIO(answers), out, **kwargs)
    return session.run(), out.getvalue()


def approvals(doc) -> dict:
    return {f["id"]: f["approved"] for f in doc["features"]}


def test_the_walk_asks_about_phases_and_o_opens_details():
    # axis_hold-1: y; movement-1: o -> accelerating-1 y, constant_speed-1 n, b back; the
    # movement is asked again: y; surface_proximity-1: n
    doc, text = run_session("y\no\ny\nn\nb\ny\nn\n")
    assert approvals(doc) == {
        "axis_hold-1": True,
        "movement-1": True,
        "accelerating-1": True,
        "surface_proximity-1": False,
        "constant_speed-1": False,
        "decelerating-1": None,  # b left it undecided
    }
    assert "3 detail(s), 3 undecided: accelerating, constant_speed, decelerating" in text
    assert "accelerating-1: accelerating 0.90-1.30 s (0.40 s), detail of movement-1" in text
    assert "accept? [y/n/a/r/t/o/q/?]" in text and "accept? [y/n/a/r/t/b/q/?]" in text
    assert "back to the phases at movement-1" in text


def test_approving_a_phase_leaves_its_details_undecided_and_q_quits_from_details():
    doc, _ = run_session("n\ny\n")
    a = approvals(doc)
    assert a["movement-1"] is True
    assert a["accelerating-1"] is None and a["constant_speed-1"] is None
    doc, _ = run_session("n\no\ny\nq\n")
    a = approvals(doc)
    assert a["accelerating-1"] is True and a["movement-1"] is None and a["decelerating-1"] is None


def test_a_decided_phase_with_undecided_details_is_still_visited():
    doc = make_doc()
    doc["features"][1]["approved"] = True  # movement-1 accepted by flag
    out, text = run_session("n\no\ny\ny\ny\nn\n", doc=doc)
    assert "movement-1: movement 1.00-6.00 s (5.00 s), phase (approved)" in text
    a = approvals(out)
    assert a["movement-1"] is True  # not asked again once its details are opened
    assert [a["accelerating-1"], a["constant_speed-1"], a["decelerating-1"]] == [True] * 3
    assert a["surface_proximity-1"] is False


@pytest.fixture(scope="module")
def signals():
    return plot_signals(make_demo(), {})


def test_each_plot_measures_what_the_definition_thresholds(signals):
    doc = make_doc()
    by_id = {f["id"]: f for f in doc["features"]}
    contact = measure(by_id["surface_proximity-1"], signals, doc["surfaces"])
    assert contact.unit == "mm" and contact.lines["d_max"] == pytest.approx(30.0)
    np.testing.assert_allclose(contact.y, 50.0, atol=0.5)  # 5 cm above the table
    hold = measure(by_id["axis_hold-1"], signals)
    assert hold.unit == "deg" and hold.lines["tolerance"] == pytest.approx(15.0)
    assert hold.y.max() == pytest.approx(10.0, abs=0.3)  # the tilt reaches 10 deg
    speed = measure(by_id["constant_speed-1"], signals)
    assert speed.unit == "m/s" and speed.band == pytest.approx((0.068, 0.092))
    inside = (speed.t > 2.0) & (speed.t < 5.0)
    np.testing.assert_allclose(speed.y[inside], 0.08, atol=0.002)
    ramp = measure(by_id["accelerating-1"], signals)
    assert ramp.ramp[1][1] - ramp.ramp[0][1] == pytest.approx(0.4 * 0.4)
    held = {**by_id["axis_hold-1"], "kind": "orientation_hold", "orientation": [0, 0, 0, 1]}
    angle = measure(held, signals)
    assert angle.y[angle.t < 0.9].max() < 0.2 and angle.y.max() == pytest.approx(10.0, abs=0.3)
    assert json.dumps(contact.to_dict(max_points=50))  # what the page is sent: plain JSON


def test_interactive_plots_are_pngs_of_the_measure(tmp_path):
    doc, text = run_session("y\nq\n", demo=make_demo(), plots_dir=tmp_path)
    png = tmp_path / "axis_hold-1.png"
    assert f"plot: {png}" in text and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture()
def served(tmp_path):
    """``tacit approve --web`` on a features file with its demo; (base URL, token, out, proc)."""
    make_demo().write(tmp_path / "demo.csv")
    write_json(tmp_path / "features.json", make_doc())
    out = tmp_path / "approved.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tacit", "approve", str(tmp_path / "features.json"), "--web",
         "--port", "0", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip
    line = proc.stdout.readline()
    match = re.search(r"(http://127\.0\.0\.1:\d+)/\?token=(\S+)", line)
    assert match, line + proc.stderr.read() if proc.poll() is not None else line
    yield match.group(1), match.group(2), out, proc
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=30)


def _get(url: str, token: str | None = None):
    req = urllib.request.Request(url, headers={"X-Tacit-Token": token} if token else {})
    with urllib.request.urlopen(req, timeout=30) as r:
        return r.status, r.read()


def _post(url: str, token: str, body: dict):
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                 headers={"X-Tacit-Token": token})  # fmt: skip
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def test_web_serves_nothing_without_the_token_and_saves_what_the_flags_write(served, tmp_path):
    base, token, out, proc = served
    for url in (f"{base}/", f"{base}/api/state", f"{base}/api/state?token=x{token}"):
        with pytest.raises(urllib.error.HTTPError) as err:
            _get(url)
        assert err.value.code == 403
    with pytest.raises(urllib.error.HTTPError):
        _post(f"{base}/api/save", "wrong", {"decisions": {"movement-1": True}})
    assert not out.exists()
    status, page = _get(f"{base}/?token={token}")
    assert status == 200 and b"tacit oracle" in page and token.encode() in page
    state = json.loads(_get(f"{base}/api/state", token)[1])
    assert [f["id"] for f in state["features"] if f["parent"] is None] == [
        "axis_hold-1", "movement-1", "surface_proximity-1"]  # fmt: skip
    assert len(state["path"]["t"]) == len(state["path"]["xyz"]) > 100
    series = json.loads(_get(f"{base}/api/measure?id=surface_proximity-1", token)[1])
    assert series["unit"] == "mm"
    two = {"axis_hold-1": True, "movement-1": True}
    saved = _post(f"{base}/api/save", token, {"decisions": two})
    assert (saved["approved"], saved["undecided"]) == (2, 4)
    _post(f"{base}/api/quit", token, {})
    assert proc.wait(timeout=30) == 0
    assert "wrote" in proc.stdout.read()
    flags = tmp_path / "flags.json"
    cmd = [sys.executable, "-m", "tacit", "approve", str(tmp_path / "features.json"),
           "--accept", "axis_hold-1", "movement-1", "--out", str(flags)]  # fmt: skip
    assert subprocess.run(cmd, cwd=ROOT, capture_output=True, timeout=120).returncode == 0
    assert out.read_bytes() == flags.read_bytes()


def test_web_tolerance_re_detects_on_the_interval(served):
    base, token, _, _ = served
    state = json.loads(_get(f"{base}/api/state", token)[1])
    hold = next(f for f in state["features"] if f["id"] == "axis_hold-1")
    assert hold["tolerances"][0]["key"] == "axis_hold.tolerance"
    assert hold["tolerances"][0]["value"] == pytest.approx(15.0)
    with pytest.raises(urllib.error.HTTPError) as err:
        _post(f"{base}/api/redetect", token, {"id": "axis_hold-1", "values": {}})
    assert err.value.code == 400
    done = _post(f"{base}/api/redetect", token,
                 {"id": "axis_hold-1", "values": {"axis_hold.tolerance": 12.0}})  # fmt: skip
    after = json.loads(_get(f"{base}/api/state", token)[1])
    ids = [f["id"] for f in after["features"]]
    # the 10 deg tilt stays inside a 12 deg cone: the hold is found again, with its new cone
    assert done["replaced"] == ["axis_hold-1.t1"]
    assert "axis_hold-1" not in ids and "axis_hold-1.t1" in ids
    new = next(f for f in after["features"] if f["id"] == "axis_hold-1.t1")
    assert new["tolerances"][0]["value"] == pytest.approx(12.0) and new["parent"] is None
    with pytest.raises(urllib.error.HTTPError) as err:  # not a positive number
        _post(f"{base}/api/redetect", token,
              {"id": "axis_hold-1.t1", "values": {"axis_hold.tolerance": -1.0}})  # fmt: skip
    assert err.value.code == 400 and "positive" in json.loads(err.value.read())["error"]
