"""The baselines beside the optimiser (reconstruction.baselines): DMP, keyframes, cloning.

Each is judged as the optimised replay is, by the independent checker's forward kinematics.
Their speed (a baseline adds under 1 s to a 20 s reconstruction) is measured by
benchmarks/reconstruction.py, not here.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_problem import UP, hand_demo, hand_spec

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.features.spec import TaskSpec, save_spec
from tacit.reconstruction.baselines import BASELINES, BaselineInputs, parse_baselines
from tacit.reconstruction.baselines.keyframes import interpolate, keyframes, minimum_jerk
from tacit.reconstruction.metrics import Checker
from tacit.reconstruction.problem import OptimizerOptions, knot_times
from tacit.reconstruction.reconstruct import (
    ReconstructionConfig,
    demo_in_spec_time,
    replay_baselines,
    smoothed_reference,
)


def edited(spec: TaskSpec, goal=None, goal_rotation=None, waypoint=None) -> TaskSpec:
    """``spec`` with its goal moved by ``goal`` (3,) [m] and turned by ``goal_rotation``
    (rotation vector, world frame), or its waypoint ``wp`` at ``waypoint``."""
    doc = spec.to_dict()
    if goal is not None:
        doc["goal"]["position"] = list(np.add(doc["goal"]["position"], goal))
    if goal_rotation is not None:
        turned = Rotation.from_rotvec(goal_rotation) * Rotation.from_quat(
            doc["goal"]["orientation"]
        )
        doc["goal"]["orientation"] = list(turned.as_quat())
    if waypoint is not None:
        next(c for c in doc["constraints"] if c["id"] == "wp")["position"] = list(waypoint)
    return TaskSpec.from_dict(doc)


def run(robot, spec, names, demo=True):
    """The named baselines' joint trajectories on ``spec`` at its knots, with the hand demo."""
    raw = demo_in_spec_time(hand_demo()) if demo else None
    reference = smoothed_reference(raw) if demo else None
    t = knot_times(spec, OptimizerOptions())
    return replay_baselines(names, spec, robot, t, raw, reference, ReconstructionConfig())


# ----- dmp --------------------------------------------------------------------------------------
def test_a_dmp_configured_to_a_moved_goal_ends_there(robot):
    spec = hand_spec()
    moved = edited(spec, goal=[0.0, -0.05, 0.0], goal_rotation=[0.0, 0.0, 0.4])
    original = run(robot, spec, ("dmp",))["dmp"]
    dmp = run(robot, moved, ("dmp",))["dmp"]
    goal = Checker(robot, moved).evaluate(dmp.t, dmp.q)["goal"]
    assert goal["position_error"] < 0.01, goal  # by the checker's own forward kinematics
    assert goal["orientation_error"] < math.radians(3.0), goal  # the quaternion edge is right
    # it did move: its end is the moved goal, 5 cm and 0.4 rad from the demonstrated one
    ends = [robot.object_placements(r.q[-1:])[0] for r in (original, dmp)]
    assert np.linalg.norm(ends[1][:3, 3] - ends[0][:3, 3]) == pytest.approx(0.05, abs=0.01)
    turned = Rotation.from_matrix(ends[0][:3, :3]).inv() * Rotation.from_matrix(ends[1][:3, :3])
    assert turned.magnitude() == pytest.approx(0.4, abs=math.radians(3.0))
    start = Checker(robot, moved).evaluate(dmp.t, dmp.q)["start"]
    assert start["position_error"] < 0.01, start  # from the spec's start
    # sampled at the optimiser's knots, in the spec's time, at 20 Hz
    np.testing.assert_allclose(dmp.t, knot_times(moved, OptimizerOptions()), atol=1e-9)


def test_the_dmp_imitates_the_demonstration(robot):
    spec = hand_spec()
    dmp = run(robot, spec, ("dmp",))["dmp"]
    xyz = robot.object_placements(dmp.q)[:, :3, 3]
    reference = smoothed_reference(demo_in_spec_time(hand_demo()))
    expected, _ = reference.sample(dmp.t)
    error = np.linalg.norm(xyz - expected, axis=1)
    assert error.max() < 0.01, error.max()  # the smoothed demonstration within 1 cm
    figures = Checker(robot, spec).evaluate(dmp.t, dmp.q)
    assert figures["velocity_limits"]["violations"] == 0  # smooth, unlike the clone


def test_the_dmp_needs_a_demonstration(robot):
    with pytest.raises(InputError, match="dmp needs a demonstration") as err:
        run(robot, hand_spec(), ("dmp",), demo=False)
    assert err.value.where == "--baselines"


# ----- keyframes --------------------------------------------------------------------------------
def test_minimum_jerk_rests_at_both_ends():
    u = np.linspace(0.0, 1.0, 2001)
    s = minimum_jerk(u)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, abs=1e-15)
    # its velocity 30 u^2 (1 - u)^2 and acceleration 60 u (1 - u) (1 - 2 u): zero at both ends
    v = np.gradient(s, u, edge_order=2)
    np.testing.assert_allclose(v, 30 * u**2 * (1 - u) ** 2, atol=1e-5)
    a = np.gradient(v, u, edge_order=2)
    np.testing.assert_allclose(a, 60 * u * (1 - u) * (1 - 2 * u), atol=0.03)
    assert v.max() == pytest.approx(1.875, abs=1e-4)  # 15/8 at mid-segment
    assert minimum_jerk(np.array([-0.5, 1.5])).tolist() == [0.0, 1.0]  # held outside


def three_waypoints() -> TaskSpec:
    """The hand spec with two more waypoints, one with an orientation turned 0.3 rad about z."""
    turned = list(Rotation.from_rotvec([0, 0, 0.3]).as_quat())
    extra = (
        {"id": "wp0", "kind": "waypoint", "t_start": 0.9, "t_end": 1.2, "source": [],
         "position": [0.48, -0.08, 0.22], "tolerance": 0.01, "orientation": turned},
        {"id": "wp2", "kind": "waypoint", "t_start": 3.4, "t_end": 3.6, "source": [],
         "position": [0.50, 0.01, 0.05], "tolerance": 0.005},
    )  # fmt: skip
    return hand_spec(extra=extra)


def test_keyframes_pass_through_every_waypoint(robot):
    spec = three_waypoints()
    for demo in (True, False):  # with a demo a waypoint takes its orientation from it
        result = run(robot, spec, ("keyframes",), demo=demo)["keyframes"]
        figures = Checker(robot, spec).evaluate(result.t, result.q)
        waypoints = [c for c in figures["constraints"] if c["kind"] == "waypoint"]
        assert len(waypoints) == 3
        for c in waypoints:
            assert c["held"] and c["waypoint_error"] < 1e-3, c  # held over the whole dwell
        assert figures["start"]["position_error"] < 1e-3
        assert figures["goal"]["position_error"] < 1e-3


def test_keyframes_are_the_spec_s_poses_at_the_demonstrated_times():
    spec = three_waypoints()
    times, positions, quats = keyframes(spec)
    np.testing.assert_allclose(times, [0.0, 0.9, 1.2, 2.0, 3.0, 3.4, 3.6, 6.0], atol=1e-12)
    np.testing.assert_allclose(positions[1], positions[2], atol=0)  # held for its dwell
    np.testing.assert_allclose(positions[-1], spec.goal.position, atol=1e-12)
    # wp0's own orientation; wp (none given) interpolated between wp0's and the goal's
    turned = Rotation.from_rotvec([0, 0, 0.3])
    assert (Rotation.from_quat(quats[1]) * turned.inv()).magnitude() < 1e-9
    wp_angle = Rotation.from_quat(quats[3]).magnitude()
    assert 0.0 < wp_angle < 0.3
    t = np.linspace(0.0, 6.0, 601)
    position, quat = interpolate(times, positions, quats, t)
    inside = (t >= 2.0) & (t <= 3.0)
    np.testing.assert_allclose(
        position[inside], np.tile(positions[3], (inside.sum(), 1)), atol=1e-12
    )
    speed = np.linalg.norm(np.gradient(position, t, axis=0), axis=1)
    for tk in times:  # at rest at every keyframe
        assert speed[np.argmin(np.abs(t - tk))] < 0.02, tk
    assert np.allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)


def test_keyframes_follow_a_moved_waypoint(robot):
    moved = edited(hand_spec(), waypoint=[0.50, 0.05, 0.15])
    result = run(robot, moved, ("keyframes",), demo=False)["keyframes"]
    wp = next(c for c in Checker(robot, moved).evaluate(result.t, result.q)["constraints"]
              if c["id"] == "wp")  # fmt: skip
    assert wp["held"] and wp["waypoint_error"] < 1e-3, wp


# ----- --baselines ------------------------------------------------------------------------------
def test_parse_baselines_orders_and_expands():
    assert parse_baselines("keyframes,cloned") == ("cloned", "keyframes")
    assert parse_baselines("all") == tuple(BASELINES) == ("cloned", "dmp", "keyframes")
    assert parse_baselines(" dmp ") == ("dmp",)
    assert parse_baselines("none") == ()


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("baselines")
    save_spec(hand_spec(), root / "spec.json")
    hand_demo().write(root / "demo.csv")
    return root


@pytest.mark.parametrize(
    ("value", "demo", "message"),
    [
        ("foo", True, "unknown baseline 'foo': expected a comma-separated list of cloned, dmp, "
                      "keyframes, or all or none"),
        ("cloned,,dmp", True, "empty baseline name in 'cloned,,dmp'"),
        ("all,dmp", True, "'all' stands alone, got 'all,dmp'"),
        ("", True, "empty baseline name in ''"),
        ("dmp", False, "dmp needs a demonstration (--demo)"),
        ("cloned,dmp", False, "cloned, dmp need a demonstration (--demo)"),
    ],
)  # fmt: skip
def test_bad_baselines_exit_2_with_one_line(spec_file, capsys, value, demo, message):
    out = spec_file / "never"
    argv = ["reconstruct", str(spec_file / "spec.json"), "--baselines", value, "--out", str(out)]
    if demo:
        argv += ["--demo", str(spec_file / "demo.csv")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("tacit reconstruct: error: --baselines: ") and message in err, err
    assert not out.exists()  # nothing written, nothing solved


def test_demo_refuses_a_bad_list_before_any_work(tmp_path, capsys):
    assert main(["demo", "--baselines", "dmp,splines", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--baselines: unknown baseline 'splines'" in err, err
    assert not (tmp_path / "d").exists()


def test_help_names_every_baseline(capsys):
    with pytest.raises(SystemExit):
        main(["reconstruct", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in BASELINES:
        assert name in text


# ----- end to end -------------------------------------------------------------------------------
def test_every_method_is_written_judged_and_tabled(spec_file, capsys):
    out = spec_file / "all"
    argv = ["reconstruct", str(spec_file / "spec.json"), "--demo", str(spec_file / "demo.csv"),
            "--baselines", "all", "--no-html", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    header = printed.splitlines()[0].split()
    assert header[-4:] == ["optimized", "cloned", "dmp", "keyframes"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["methods"] == ["optimized", "cloned", "dmp", "keyframes"]
    for method in metrics["methods"]:
        assert (out / f"{method}.csv").is_file(), method
        entry = metrics[method]
        assert [c["id"] for c in entry["constraints"]] == ["wp", "table", "slow", "upright"]
        assert entry["solve_time"] > 0.0 and entry["rate"] >= 20.0 - 1e-6, method
    assert (out / "errors.png").is_file() and (out / "speed.png").is_file()
    # keyframes hold the waypoint exactly; the optimiser holds everything
    kf = {c["id"]: c for c in metrics["keyframes"]["constraints"]}
    assert kf["wp"]["held"] and metrics["optimized"]["all_held"]


def test_inputs_times_are_spec_times():
    spec = hand_spec()
    t = knot_times(spec, OptimizerOptions())
    path = BASELINES["keyframes"]().object_path(BaselineInputs(spec, t))
    np.testing.assert_allclose(path.t, t, atol=0)
    np.testing.assert_allclose(path.position[0], spec.start.position, atol=1e-12)
    np.testing.assert_allclose(path.quat[-1], UP, atol=1e-12)


def test_the_viewer_draws_every_method_as_its_own_arm_with_a_toggle(robot):
    from tacit.reconstruction.viewer import ViewerConfig, build_replay_scene
    from tacit.reconstruction.viewer.page import static_html

    spec = hand_spec()
    runs = run(robot, spec, ("cloned", "dmp", "keyframes"))
    replays = {"optimized": (runs["dmp"].t, runs["dmp"].q)}  # a stand-in for the solid arm
    replays.update({name: (r.t, r.q) for name, r in runs.items()})
    scene = build_replay_scene(robot, replays, spec=spec)
    recorder = scene.recorder
    assert recorder.arms == ["optimized", "cloned", "dmp", "keyframes"]
    drawn = set(recorder.paths())
    labels = [label for label, _ in recorder.legend]
    hidden = "(translucent, hidden: tick to show)"
    for name in ("cloned", "dmp", "keyframes"):
        label = f"{name} {hidden}"
        assert label in labels
        arm, path = recorder.toggles[label]
        assert arm == f"/meshcat/{name}" and path == f"/meshcat/task/{name}_path"
        assert any(p.startswith(f"/meshcat/{name}/visuals/") for p in drawn), name
        assert path in drawn
    colours = {label: rgb for label, rgb in recorder.legend}
    assert len({colours[f"{n} {hidden}"] for n in ("cloned", "dmp", "keyframes")}) == 3
    # the optimised arm is shown; the others start hidden, their boxes unticked, one click away
    page = static_html(recorder)
    assert page.count('<input type="checkbox" checked data-paths=') == 1
    assert page.count('<input type="checkbox" data-paths=') == 3
    hide = {
        c["path"]
        for c in recorder.commands
        if c["type"] == "set_property" and c["property"] == "visible" and c["value"] is False
    }
    for name in ("cloned", "dmp", "keyframes"):
        assert set(recorder.toggles[f"{name} {hidden}"]) <= hide, name
    assert "/meshcat/optimized" not in hide and "/meshcat/task/optimized_path" not in hide
    # no surfaces: the support the base stands on is drawn, its top at the base's height
    assert "/meshcat/task/support" in drawn
    shown = build_replay_scene(robot, replays, spec=spec, config=ViewerConfig(show_ghosts=True))
    assert static_html(shown.recorder).count('<input type="checkbox" checked data-paths=') == 4
