"""Joint efforts in the NLP (reconstruction.effort) and in the judge (reconstruction.metrics)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tacit.features.spec import SpecPose, TaskSpec
from tacit.reconstruction.effort import knot_differences, spline_offsets
from tacit.reconstruction.interpolation import KnotSpline
from tacit.reconstruction.metrics import Checker, comparison_table, metrics_document


def test_knot_differences_and_the_spline_offsets():
    rng = np.random.default_rng(3)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.02, 0.06, 30)])
    q = np.sin(np.outer(t, [1.0, 7.0, -0.5]))
    v, a = knot_differences(t, q)
    assert v.shape == a.shape == q.shape
    assert np.allclose(v[1:-1], np.gradient(q, t, axis=0)[1:-1], atol=1e-12)
    qd = np.diff(q, axis=0) / np.diff(t)[:, None]
    h = np.diff(t)
    assert np.allclose(a[5], 2 * (qd[5] - qd[4]) / (h[5] + h[4]))
    assert np.allclose(a[[0, -1]], 0.0)
    knots = np.array([0, 4, 17, 30])
    rows = spline_offsets(t, q, knots)
    exact = KnotSpline.through(t, q).at(t[knots])
    assert np.allclose(v[knots] + rows.velocity, exact.qd, atol=1e-12)
    assert np.allclose(a[knots] + rows.acceleration, exact.qdd, atol=1e-12)


def _still_spec(robot, duration: float = 2.0) -> TaskSpec:
    p = robot.object_placements(robot.q_home[None, :])[0]
    quat = pin.SE3ToXYZQUAT(pin.SE3(p[:3, :3], p[:3, 3]))[3:]
    pose = SpecPose(tuple(p[:3, 3]), tuple(quat))
    return TaskSpec(duration, pose, pose, ())


def test_a_still_arm_holds_its_weight_and_a_heavy_payload_is_a_violation(robot):
    t = np.linspace(0.0, 2.0, 41)
    q = np.tile(robot.q_home, (len(t), 1))
    spec = _still_spec(robot)
    light = Checker(robot, spec).evaluate(t, q)["effort"]
    model = robot.model
    data = model.createData()
    static = pin.rnea(model, data, robot.q_home, np.zeros(robot.nv), np.zeros(robot.nv))
    share = np.abs(static) / np.asarray(model.effortLimit)
    assert list(light["peak_share"]) == robot.joint_names
    assert np.allclose(list(light["peak_share"].values()), share, atol=1e-9)
    assert light["violations"] == 0 and light["max_share"] == pytest.approx(share.max())
    heavy = Checker(robot, spec, payload=40.0).evaluate(t, q)
    assert heavy["effort"]["violations"] == heavy["effort"]["samples"]  # every sample over
    assert heavy["effort"]["payload"] == 40.0
    assert not heavy["all_held"]  # held no constraint less, but over a limit


def test_metrics_document_records_the_payload_and_the_table_has_an_effort_row(robot):
    t = np.linspace(0.0, 2.0, 41)
    q = np.tile(robot.q_home, (len(t), 1))
    doc = metrics_document(robot, _still_spec(robot), {"optimized": (t, q, None)}, payload=1.5)
    assert doc["payload"] == 1.5
    assert doc["optimized"]["effort"]["payload"] == 1.5
    row = [line for line in comparison_table(doc).splitlines() if line.startswith("peak effort")]
    assert len(row) == 1 and f"{doc['optimized']['effort']['max_share']:.2f}" in row[0]


def test_an_effort_round_with_fresh_offsets_reuses_the_compiled_solver(robot, monkeypatch):
    """The rounds of one optimisation share a solver cache even when the caller gives none:
    rows at the same knots with other offsets change parameters only (no second build)."""
    from dataclasses import replace

    import tacit.reconstruction.reconstruct as rec
    from tacit.reconstruction.reconstruct import ReconstructionConfig

    cached = []
    real = rec.enforce_efforts

    def spy(problem, result, robot_, build, solve):
        out = real(problem, result, robot_, build, solve)
        rows = spline_offsets(problem.t, problem.joint_positions(result.x), np.arange(3))
        moved = replace(rows, velocity=rows.velocity + 0.01)
        cached.extend([build(rows).cached, build(moved).cached])
        return out

    monkeypatch.setattr(rec, "enforce_efforts", spy)
    rec.shared_cache().clear()  # not what an earlier test in this process built
    config = ReconstructionConfig(show_progress=False, replay_html=False, plots=False)
    rec.reconstruct(_still_spec(robot, duration=1.0), robot, config=config)
    assert cached == [False, True]


def test_offsets_move_half_way_where_a_knot_had_rows():
    """An update of the effort rows keeps the new knots' offsets and moves the old knots'
    ``share`` of the way (the damping that lets the offsets and the solution settle)."""
    from tacit.reconstruction.effort import EffortRows

    old = EffortRows(np.array([3, 4]), np.full((2, 2), 1.0), np.full((2, 2), 10.0))
    fresh = EffortRows(np.array([2, 3, 4]), np.full((3, 2), 3.0), np.full((3, 2), 30.0))
    moved = old.towards(fresh, 0.5)
    assert moved.knots.tolist() == [2, 3, 4]
    assert np.allclose(moved.velocity[:, 0], [3.0, 2.0, 2.0])
    assert np.allclose(moved.acceleration[:, 1], [30.0, 20.0, 20.0])
