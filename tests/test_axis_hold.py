"""axis_hold ("keep it upright"): one object axis in a 15 deg cone, rotation about it free."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.features.config import DetectionConfig
from tacit.features.detect import detect
from tacit.features.evaluate import evaluate
from tacit.features.io import Feature
from tacit.features.truth import label
from tacit.perception.synthetic import MotionBuilder, simulate
from tacit.perception.synthetic.noise import noise_model, observe


def _demo(builder: MotionBuilder, seed: int = 0, rate: float = 60.0, noise: str = "default"):
    clean = builder.build("test")
    return clean, observe(clean, rate, noise_model(noise), np.random.default_rng(seed))


def _angle(a, b) -> float:
    return math.degrees(math.acos(np.clip(np.dot(a, b), -1.0, 1.0)))


def test_a_cup_carried_while_the_hand_turns_about_it():
    """Carried along an arc about a vertical axis, the cup turns 140 deg about its own axis:
    no orientation hold, one upright axis hold over the turn, the cup's z axis, pointing up."""
    m = MotionBuilder([0.45, -0.2, 0.15], Rotation.from_rotvec([0.0, 0.0, 0.3]).as_quat())
    m.dwell(1.0)
    m.rotate([0, 0, 1], rate=0.6, duration=4.0, center=[0.55, -0.05, 0.15])
    m.dwell(1.0)
    clean, demo = _demo(m)
    found = detect(demo)
    (hold,) = [f for f in found if f.kind == "axis_hold"]
    assert hold["upright"] and hold.duration > 5.0
    assert _angle(hold["axis"], [0, 0, 1]) < 2.0 and _angle(hold["direction"], [0, 0, 1]) < 2.0
    assert hold["tolerance"] == pytest.approx(math.radians(15.0))
    assert not [f for f in found if f.kind == "orientation_hold" and f.duration > 2.5]
    truth = [Feature.from_dict(f) for f in label(clean)]
    score = evaluate(truth, found)["axis_hold"]
    assert (score.tp, score.fp, score.fn) == (1, 0, 0)


def test_a_slanted_pen_turned_about_itself_holds_its_own_axis():
    """The pen at 50 deg from vertical turns 120 deg about its own axis while moving: the axis
    that points up sweeps a cone, so the hold is the least-varying axis, the pen's (object z)."""
    tilt = Rotation.from_rotvec([math.radians(50.0), 0.0, 0.0])
    pen_axis = tilt.apply([0.0, 0.0, 1.0])
    start = np.array([0.5, 0.0, 0.2])
    m = MotionBuilder(start, tilt.as_quat())
    m.dwell(0.8)
    side = np.cross(pen_axis, [1.0, 0.0, 0.0])
    m.rotate(pen_axis, rate=0.5, duration=4.5, center=start + 0.12 * side)
    m.dwell(0.8)
    _, demo = _demo(m, seed=1)
    holds = [f for f in detect(demo) if f.kind == "axis_hold" and not f["upright"]]
    (hold,) = [f for f in holds if f.duration > 4.0]
    assert _angle(hold["axis"], [0, 0, 1]) < 3.0 or _angle(hold["axis"], [0, 0, -1]) < 3.0
    assert abs(np.dot(hold["direction"], pen_axis)) > math.cos(math.radians(3.0))


def test_the_hold_ends_where_the_cup_tilts_to_pour():
    """Carried upright, then tilted by 120 deg about a horizontal axis while moving on: the
    upright hold ends before the cup is 30 deg off, and no hold spans the pour."""
    m = MotionBuilder([0.40, -0.20, 0.10])
    m.dwell(1.0)
    m.line([0.55, 0.10, 0.25], speed=0.08)
    m.rotate([1, 0, 0], rate=0.7, duration=3.3, center=[0.55, 0.05, 0.25])
    m.dwell(1.0)
    clean, demo = _demo(m, seed=2)
    tilt = np.degrees(
        np.arccos(np.clip(Rotation.from_quat(clean.quat).apply([0, 0, 1])[:, 2], -1, 1))
    )
    t_pour = clean.t[np.argmax(tilt > 30.0)]
    holds = [f for f in detect(demo) if f.kind in ("axis_hold", "orientation_hold")]
    assert holds and all(f.t_end <= t_pour + 1.0 or f.t_start >= t_pour - 1.0 for f in holds)
    upright = max((f for f in holds if f.kind == "axis_hold"), key=lambda f: f.duration)
    assert upright["upright"] and upright.t_end <= t_pour + 0.5


def test_no_up_preference_takes_the_axis_that_varies_least():
    config = DetectionConfig.from_dict({"axis_hold": {"up": [0, 0, 0]}})
    sim = simulate("carry_glass", seed=0, rate=60.0)
    holds = [f for f in detect(sim.demo, config=config) if f.kind == "axis_hold"]
    assert holds and not any(f["upright"] for f in holds)
    # the glass tilts about its y axis before it is filled: y varies least over the whole demo
    longest = max(holds, key=lambda f: f.duration)
    assert longest.duration > 0.9 * sim.demo.duration and abs(longest["axis"][1]) > 0.99


def test_up_is_a_vector_setting():
    with pytest.raises(Exception, match=r"axis_hold\.up.*list of 3 numbers"):
        DetectionConfig.from_dict({"axis_hold": {"up": [0, 1]}})
    assert DetectionConfig.from_dict({"axis_hold": {"up": [0, -1, 0]}}).axis_hold.up == (0, -1, 0)
    assert DetectionConfig().to_dict()["axis_hold"]["up"] == (0.0, 0.0, 1.0)


def test_an_approved_axis_hold_is_compiled_and_held_by_reconstruct(tmp_path):
    """The cup of the first test, carried while the hand turns about it: the approved upright
    axis hold compiles to the constraint of the same name (not left out), and the optimised
    replay holds it as the independent check measures it, aimed inside the tolerance."""
    from tacit.cli import main
    from tacit.core.fileio import read_json
    from tacit.features.spec import load_spec

    m = MotionBuilder([0.45, -0.2, 0.2], Rotation.from_rotvec([0.0, 0.0, 0.3]).as_quat())
    m.dwell(1.0)
    m.rotate([0, 0, 1], rate=0.6, duration=4.0, center=[0.55, -0.05, 0.2])
    m.dwell(1.0)
    _, demo = _demo(m)
    demo.write(tmp_path / "demo.csv")
    assert main(["detect", str(tmp_path / "demo.csv"), "--out", str(tmp_path / "f.json")]) == 0
    doc = read_json(tmp_path / "f.json")
    (hold,) = [f["id"] for f in doc["features"] if f["kind"] == "axis_hold"]
    assert main(["approve", str(tmp_path / "f.json"), "--accept", hold,
                 "--out", str(tmp_path / "a.json")]) == 0  # fmt: skip
    assert main(["compile", str(tmp_path / "a.json"), "--out", str(tmp_path / "spec.json")]) == 0
    spec = load_spec(tmp_path / "spec.json")
    (c,) = spec.constraints
    assert c.kind == "axis_hold" and c.source == (hold,)
    assert _angle(c.direction, [0, 0, 1]) < 2.0 and _angle(c.axis, [0, 0, 1]) < 2.0
    out = tmp_path / "rec"
    code = main(["reconstruct", str(tmp_path / "spec.json"), "--demo", str(tmp_path / "demo.csv"),
                 "--out", str(out), "--no-html", "--no-plots"])  # fmt: skip
    metrics = read_json(out / "metrics.json")
    (held,) = metrics["optimized"]["constraints"]
    assert code == 0 and held["held"] and held["max_angle"] <= 0.75 * c.tolerance, held
    assert held["kind"] == "axis_hold" and held["tilt_error"] == 0.0
