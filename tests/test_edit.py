"""tacit edit: the task moved rigidly, one constraint moved, the task retimed; the demo alike."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_spec import make_spec

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory, read_csv, write_csv
from tacit.features.constraints import KINDS
from tacit.features.edit import MOVE_BLEND, Edit, edit_demo, edit_spec
from tacit.features.moves import RigidMove
from tacit.features.spec import (
    ConstantSpeed,
    SpecPose,
    SpeedLimit,
    TaskSpec,
    Waypoint,
    load_spec,
    save_spec,
)

TURN = RigidMove.from_pose7([0.1, -0.2, 0.05, 0.0, 0.0, math.sin(0.35), math.cos(0.35)])


def _close(a, b, tol=1e-12):
    return np.allclose(np.asarray(a, float), np.asarray(b, float), atol=tol)


def test_every_kind_says_how_it_moves_and_retimes():
    spec = make_spec()
    assert {c.kind for c in spec.constraints} == set(KINDS)
    for c in spec.constraints:
        c.moved(TURN)  # no kind left to the base class's NotImplementedError
        c.retimed(2.0)


def test_a_rigid_move_moves_every_world_quantity():
    spec = make_spec()
    moved = {c.id: c.moved(TURN) for c in spec.constraints}
    rot, shift = TURN.rotation, TURN.translation
    w = moved["waypoint_1"]
    assert _close(w.position, rot @ np.array(spec.by_id("waypoint_1").position) + shift)
    turned = Rotation.from_matrix(rot) * Rotation.from_quat(spec.by_id("waypoint_1").orientation)
    assert Rotation.from_quat(w.orientation).approx_equal(turned, atol=1e-12)
    s, s0 = moved["surface_contact_1"], spec.by_id("surface_contact_1")
    assert _close(s.plane.normal, rot @ np.array(s0.plane.normal))
    assert _close(s.plane.point, rot @ np.array(s0.plane.point) + shift)
    path, path0 = np.array(s.path), np.array(s0.path)
    assert _close(path[:, 0], path0[:, 0])
    assert _close(path[:, 1:], path0[:, 1:] @ rot.T + shift)
    assert s.plane.extent == s0.plane.extent and s.offset == s0.offset
    assert _close(moved["d_1"].direction, rot @ np.array([1.0, 0, 0]))
    h, h0 = moved["h_1"], spec.by_id("h_1")
    assert h.axis == h0.axis and _close(h.direction, rot @ np.array(h0.direction))
    assert _close(moved["a_1"].axis, [0, 0, 1]) and moved["a_1"].rate == -0.5
    assert _close(moved["k_1"].axis, rot @ np.array([0.0, 1.0, 0.0]))
    assert moved["speed_limit_1"] == spec.by_id("speed_limit_1")
    # moved there and back is the original
    back = RigidMove(rot.T, -rot.T @ shift)
    for c in spec.constraints:
        again = c.moved(TURN).moved(back).to_dict()
        for key, value in c.to_dict().items():
            if isinstance(value, float | list) and key != "source":
                flat = np.hstack([np.ravel(v) for v in np.atleast_1d(value)]) if value else []
                other = again[key]
                flat2 = np.hstack([np.ravel(v) for v in np.atleast_1d(other)]) if other else []
                assert _close(np.abs(flat2), np.abs(flat), 1e-9), (c.id, key)


def test_a_time_scale_scales_times_and_divides_rates():
    spec = make_spec()
    out = {c.id: c.retimed(1.5) for c in spec.constraints}
    for c in spec.constraints:
        assert out[c.id].t_start == pytest.approx(1.5 * c.t_start)
        assert out[c.id].t_end == pytest.approx(1.5 * c.t_end)
    assert out["cs_1"].speed == pytest.approx(0.05 / 1.5) and out["cs_1"].tolerance == 0.15
    assert out["speed_limit_1"].max_speed == 0.1  # a limit, not a rate
    assert out["a_1"].rate == pytest.approx(-0.5 / 1.5)
    assert out["k_1"].frequency == pytest.approx(2.0) and out["k_1"].amplitude == 0.01
    assert _close(np.array(out["surface_contact_1"].path)[:, 0], [6.0, 6.75, 7.5])
    assert out["waypoint_1"].position == spec.by_id("waypoint_1").position


def _carry(speed: float = 0.064) -> TaskSpec:
    q = (0.0, 0.0, 0.0, 1.0)
    return TaskSpec(
        duration=10.0,
        start=SpecPose((0.4, -0.2, 0.1), q),
        goal=SpecPose((0.5, 0.2, 0.1), q),
        constraints=(
            Waypoint(
                id="waypoint_1", t_start=1.0, t_end=2.0, position=(0.4, 0.0, 0.25), tolerance=0.01
            ),  # fmt: skip
            SpeedLimit(id="speed_limit_1", t_start=3.0, t_end=8.0, max_speed=0.1),
            ConstantSpeed(id="constant_speed_1", t_start=3.2, t_end=7.8, speed=speed),
        ),
    )


def test_a_time_scale_that_makes_a_constant_speed_exceed_its_limit_is_refused():
    spec = _carry(0.095)
    assert edit_spec(spec, Edit(time_scale=1.5)).duration == pytest.approx(15.0)
    with pytest.raises(InputError, match="speed_limit_1.*constant_speed_1.*conflict") as err:
        edit_spec(spec, Edit(time_scale=0.9))
    assert "0.105556 m/s" in str(err.value)


def test_a_transform_that_tilts_is_refused_without_tilt():
    tilt = RigidMove.from_pose7([0, 0, 0, math.sin(0.1), 0, 0, math.cos(0.1)])
    with pytest.raises(InputError, match="tilts the vertical by 11.5 deg"):
        edit_spec(_carry(), Edit(transform=tilt))
    tilted = edit_spec(_carry(), Edit(transform=tilt, tilt=True))
    assert not _close(tilted.start.orientation, (0, 0, 0, 1))


def test_move_one_constraint_and_unknown_ids():
    spec = make_spec()
    moved = edit_spec(_carry(), Edit(moves=(("waypoint_1", (0.0, 0.05, 0.02)),)))
    assert _close(moved.by_id("waypoint_1").position, (0.4, 0.05, 0.27))
    assert moved.start == _carry().start
    contact = spec.by_id("surface_contact_1").moved(RigidMove.shift((0.1, 0.0, 0.03)))
    assert _close(contact.plane.point, (0.6, 0.0, 0.03))  # the plane and its path move together
    assert _close(np.array(contact.path)[:, 1:], np.array(spec.by_id("surface_contact_1").path)
                  [:, 1:] + [0.1, 0.0, 0.03])  # fmt: skip
    with pytest.raises(InputError, match="no constraint 'nope'.*waypoint_1"):
        edit_spec(_carry(), Edit(moves=(("nope", (0.0, 0.0, 0.1)),)))


def _demo() -> Trajectory:
    t = 100.0 + np.linspace(0.0, 10.0, 501)
    position = np.column_stack([0.4 + 0.01 * (t - 100), -0.2 + 0.04 * (t - 100), 0.1 + 0 * t])
    quat = Rotation.from_rotvec(np.outer(0.05 * (t - 100), [0, 0, 1])).as_quat()
    return Trajectory(t, position, quat)


def test_the_demo_is_moved_and_retimed_alike():
    demo, spec = _demo(), _carry()
    edit = Edit(transform=TURN, time_scale=1.5)
    out = edit_demo(demo, spec, edit)
    assert out.t[0] == 100.0 and out.t[-1] == pytest.approx(115.0)
    assert _close(out.position, demo.position @ TURN.rotation.T + TURN.translation)
    assert np.all(np.sum(out.quat[1:] * out.quat[:-1], axis=1) > 0)  # no sign flips
    # a move: the full offset inside the interval, nothing a blend away, no jump anywhere
    d = np.array([0.0, 0.0, 0.05])
    shifted = edit_demo(demo, spec, Edit(moves=(("waypoint_1", tuple(d)),)))
    offset = shifted.position - demo.position
    rel = demo.t - 100.0
    assert _close(offset[(rel >= 1.0) & (rel <= 2.0)], d)
    assert _close(offset[(rel < 1.0 - MOVE_BLEND) | (rel > 2.0 + MOVE_BLEND)], 0.0)
    assert np.abs(np.diff(offset[:, 2])).max() < 0.05 * 0.02 / MOVE_BLEND * 2


def test_cli_edits_spec_and_demo_and_writes_nothing_on_conflict(tmp_path, capsys):
    spec_path, demo_path = tmp_path / "spec.json", tmp_path / "demo.csv"
    save_spec(_carry(0.095), spec_path)
    write_csv(_demo(), demo_path)
    out, demo_out = tmp_path / "moved.json", tmp_path / "moved.csv"
    argv = ["edit", str(spec_path), "--out", str(out), "--transform",
            "0.1,0,0,0,0,0.2588190451,0.9659258263", "--time-scale", "1.5",
            "--demo", str(demo_path), "--demo-out", str(demo_out)]  # fmt: skip
    assert main(argv) == 0
    edited = load_spec(out)
    assert edited.duration == pytest.approx(15.0)
    assert edited.by_id("constant_speed_1").speed == pytest.approx(0.095 / 1.5)
    assert len(read_csv(demo_out)) == 501
    bad = tmp_path / "fast.json"
    assert main(["edit", str(spec_path), "--out", str(bad), "--time-scale", "0.9"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "speed_limit_1" in err and "constant_speed_1" in err
    assert not bad.exists()
