"""Approved features + a known demonstration -> the expected task spec."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.core.fileio import write_json
from tacit.core.trajectory import Trajectory
from tacit.features.compile import CompileConfig, compile_features, compile_file, shaking_axis
from tacit.features.spec import load_spec, save_spec

T0 = 100.0  # demo clock at its first sample [s]: spec times start at 0
RATE = 50.0  # [Hz]
SURFACE = {
    "id": "surface-0",
    "normal": [0.0, 0.0, 1.0],
    "point": [0.5, 0.0, 0.0],
    "axes": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    "extent": [[-0.3, 0.3], [-0.3, 0.3]],
    "points": 5000,
}


def make_demo() -> Trajectory:
    """10 s: rest, move, dwell at B, slide on the table along +x, shake along y, rest.

    Keyframes (spec time): 0-1 s rest at A; 1-3 s to B; 3-4.5 s dwell at B; 4.5-7 s slide
    0.2 m at 0.08 m/s, 1 cm above the table; 7-8.5 s shake along y at 3 Hz, 1 cm amplitude;
    8.5-10 s rest at C. The object turns about z by 0.5 rad while moving to B.
    """
    t = np.arange(0.0, 10.0 + 1e-9, 1.0 / RATE)
    a, b, c = [0.4, -0.1, 0.05], [0.5, 0.0, 0.01], [0.7, 0.0, 0.01]
    keys_t = [0.0, 1.0, 3.0, 4.5, 7.0, 10.0]
    keys = np.array([a, a, b, b, c, c])
    position = np.stack([np.interp(t, keys_t, keys[:, k]) for k in range(3)], axis=-1)
    shake = (t >= 7.0) & (t <= 8.5)
    position[shake, 1] += 0.01 * np.sin(2 * math.pi * 3.0 * (t[shake] - 7.0))
    yaw = np.interp(t, [0.0, 1.0, 3.0, 10.0], [0.3, 0.3, 0.8, 0.8])
    quat = Rotation.from_euler("z", yaw[:, None]).as_quat()
    return Trajectory(t + T0, position, quat, source="demo.csv")


def feat(fid, kind, t_start, t_end, approved=True, **extra):
    """A feature; times given in spec time and stored in demo time."""
    return {
        "id": fid,
        "kind": kind,
        "t_start": T0 + t_start,
        "t_end": T0 + t_end,
        "approved": approved,
        **extra,
    }


def doc_of(*features, surfaces=(SURFACE,), parameters=None) -> dict:
    doc = {
        "format": "tacit.features",
        "version": 1,
        "demo": "demo.csv",
        "surfaces": list(surfaces),
        "features": list(features),
    }
    if parameters is not None:
        doc["parameters"] = parameters
    return doc


TILT = Rotation.from_euler("z", 0.8).as_quat().tolist()


def full_doc() -> dict:
    return doc_of(
        feat("intermediary_point-1", "intermediary_point", 3.0, 4.5, position=[0.5, 0.0, 0.01]),
        feat(
            "surface_proximity-1", "surface_proximity", 4.5, 7.0, surface="surface-0", distance=0.01
        ),
        feat("speed_below-1", "speed_below", 4.6, 6.9, threshold=0.1, max_speed=0.081),
        feat("constant_speed-1", "constant_speed", 4.6, 6.9, speed=0.08),
        feat(
            "orientation_hold-1", "orientation_hold", 3.0, 10.0, orientation=TILT, tolerance=0.087
        ),
        feat(
            "axis_hold-1",
            "axis_hold",
            3.0,
            10.0,
            axis=[0, 0, 1],
            direction=[0, 0, 2],
            tolerance=0.26,
        ),  # fmt: skip
        feat("constant_direction-1", "constant_direction", 4.6, 6.9, direction=[2.0, 0.0, 0.0]),
        feat("shaking-1", "shaking", 7.0, 8.5, frequency=3.0, amplitude=0.01),
        feat(
            "constant_angular_velocity-1",
            "constant_angular_velocity",
            1.2,
            2.8,
            axis=[0, 0, 1],
            rate=0.25,
        ),
        feat("accelerating-1", "accelerating", 1.0, 1.5, acceleration=0.2),
        feat(
            "speed_below-2", "speed_below", 1.0, 3.0, approved=None, threshold=0.1, max_speed=0.09
        ),
        feat("constant_speed-2", "constant_speed", 1.0, 3.0, approved=False, speed=0.3),
    )


def test_each_kind_maps_to_its_constraint():
    spec, notes = compile_features(full_doc(), make_demo(), where="f.json")
    kinds = [c.kind for c in spec.constraints]
    assert kinds == [
        "angular_velocity",
        "waypoint",
        "orientation_hold",
        "axis_hold",
        "surface_contact",
        "speed_limit",
        "constant_speed",
        "direction",
        "shaking",
    ]
    assert notes == ["accelerating has no constraint kind; left out 1: accelerating-1"]
    assert spec.duration == pytest.approx(10.0, abs=1e-9)
    np.testing.assert_allclose(spec.start.position, [0.4, -0.1, 0.05], atol=1e-9)
    np.testing.assert_allclose(spec.goal.position, [0.7, 0.0, 0.01], atol=1e-9)
    np.testing.assert_allclose(spec.goal.orientation, TILT, atol=1e-8)

    wp = spec.by_id("waypoint_1")
    assert (wp.t_start, wp.t_end) == (3.0, 4.5)  # demo clock shifted to 0
    assert wp.position == (0.5, 0.0, 0.01) and wp.tolerance == 0.01
    # the approved orientation hold covers the dwell: the waypoint carries its orientation
    np.testing.assert_allclose(wp.orientation, TILT, atol=1e-8)
    assert wp.orientation_tolerance == 0.087
    assert wp.source == ("intermediary_point-1", "orientation_hold-1")

    assert spec.by_id("speed_limit_1").max_speed == 0.1  # the threshold, not the max seen
    cs = spec.by_id("constant_speed_1")
    assert cs.speed == 0.08 and cs.tolerance == 0.15  # default tolerance of features.config
    d = spec.by_id("direction_1")
    assert d.direction == (1.0, 0.0, 0.0)
    assert d.tolerance == pytest.approx(math.radians(10), abs=1e-6)
    av = spec.by_id("angular_velocity_1")
    assert av.axis == (0.0, 0.0, 1.0) and av.rate == 0.25
    assert (
        av.axis_tolerance == pytest.approx(math.radians(15), abs=1e-6) and av.rate_tolerance == 0.2
    )
    oh = spec.by_id("orientation_hold_1")
    assert (oh.t_start, oh.t_end, oh.tolerance) == (3.0, 10.0, 0.087)
    ah = spec.by_id("axis_hold_1")  # approved axis holds are held, not left out
    assert (ah.t_start, ah.t_end, ah.tolerance) == (3.0, 10.0, 0.26)
    assert ah.axis == (0.0, 0.0, 1.0) and ah.direction == (0.0, 0.0, 1.0)
    # unjudged and rejected features are not in the spec
    sources = {s for c in spec.constraints for s in c.source}
    assert "speed_below-2" not in sources and "constant_speed-2" not in sources


def test_surface_contact_plane_offset_and_path():
    spec, _ = compile_features(full_doc(), make_demo())
    sc = spec.by_id("surface_contact_1")
    assert sc.surface == "surface-0" and sc.offset == 0.01
    assert sc.plane.normal == (0.0, 0.0, 1.0) and sc.plane.point == (0.5, 0.0, 0.0)
    assert sc.plane.extent == ((-0.3, 0.3), (-0.3, 0.3))
    path = np.asarray(sc.path)
    assert len(path) == 26  # 2.5 s at 10 Hz, both ends included
    np.testing.assert_allclose(path[:, 0], np.linspace(4.5, 7.0, 26), atol=1e-9)
    # the demo slides from x = 0.5 to 0.7 at 1 cm above the table
    np.testing.assert_allclose(path[:, 1], 0.5 + 0.08 * (path[:, 0] - 4.5), atol=1e-6)
    np.testing.assert_allclose(path[:, 2:], [[0.0, 0.01]] * 26, atol=1e-6)


def test_surface_path_samples_every_tenth_of_a_second_and_the_end():
    doc = doc_of(feat("sp", "surface_proximity", 4.5, 6.95, surface="surface-0", distance=0.01))
    (sc,) = compile_features(doc, make_demo(), CompileConfig(path_rate=10.0))[0].constraints
    t = np.asarray(sc.path)[:, 0]
    np.testing.assert_allclose(t, [*np.arange(4.5, 6.91, 0.1), 6.95], atol=1e-9)
    (sc,) = compile_features(doc, make_demo(), CompileConfig(path_rate=0.1))[0].constraints
    assert [s[0] for s in sc.path] == [4.5, 6.95]


def test_surface_path_is_projected_onto_a_tilted_plane():
    normal = np.array([0.0, math.sin(0.2), math.cos(0.2)])
    surface = {**SURFACE, "normal": normal.tolist(), "point": [0.5, 0.0, -0.02]}
    doc = doc_of(
        feat("sp", "surface_proximity", 4.5, 7.0, surface="surface-0", distance=0.015),
        surfaces=[surface],
    )
    (sc,) = compile_features(doc, make_demo())[0].constraints
    height = (np.asarray(sc.path)[:, 1:] - [0.5, 0.0, -0.02]) @ normal
    np.testing.assert_allclose(height, 0.015, atol=2e-6)


def test_shaking_axis_comes_from_the_demo():
    spec, _ = compile_features(full_doc(), make_demo())
    axis = np.asarray(spec.by_id("shaking_1").axis)
    assert math.degrees(math.acos(min(1.0, abs(axis[1])))) < 1.0
    assert spec.by_id("shaking_1").frequency == 3.0
    # an axis carried by the feature wins
    doc = doc_of(feat("s", "shaking", 7.0, 8.5, frequency=3.0, amplitude=0.01, axis=[0, 0, 2]))
    assert compile_features(doc, make_demo())[0].constraints[0].axis == (0.0, 0.0, 1.0)
    # on a motion along x plus a slow drift along z, the axis is x
    t = np.linspace(0, 2, 201)
    pos = np.stack([0.01 * np.sin(2 * math.pi * 4 * t), 0 * t, 0.05 * t], axis=-1)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    axis = shaking_axis(Trajectory(t, pos, quat), 0.0, 2.0)
    np.testing.assert_allclose(axis, [1.0, 0.0, 0.0], atol=1e-3)


def test_tolerances_come_from_the_file_parameters_or_the_feature():
    doc = doc_of(
        feat("cs", "constant_speed", 4.6, 6.9, speed=0.08),
        feat("cd", "constant_direction", 4.6, 6.9, direction=[1, 0, 0], tolerance=0.3),
        parameters={"constant_speed": {"tolerance": 0.05, "min_duration": 1.5}},
    )
    spec, _ = compile_features(doc, make_demo())
    assert spec.by_id("constant_speed_1").tolerance == 0.05
    assert spec.by_id("direction_1").tolerance == 0.3


def test_waypoint_without_covering_hold_has_no_orientation():
    doc = doc_of(
        feat("ip", "intermediary_point", 3.0, 4.5, position=[0.5, 0.0, 0.01]),
        feat("oh", "orientation_hold", 4.0, 10.0, orientation=TILT, tolerance=0.087),  # 1/3 of it
    )
    wp = compile_features(doc, make_demo())[0].by_id("waypoint_1")
    assert wp.orientation is None and wp.source == ("ip",)


def test_overlaps_of_one_kind_are_merged():
    doc = doc_of(
        feat("ip1", "intermediary_point", 3.0, 4.0, position=[0.50, 0.00, 0.01]),
        feat("ip2", "intermediary_point", 3.5, 4.5, position=[0.52, 0.00, 0.01]),
        feat("sb1", "speed_below", 4.5, 6.0, threshold=0.1, max_speed=0.09),
        feat("sb2", "speed_below", 5.0, 7.0, threshold=0.12, max_speed=0.09),
        feat("sb3", "speed_below", 7.0, 8.0, threshold=0.2, max_speed=0.1),  # touches, no overlap
        feat("cs1", "constant_speed", 4.5, 6.0, speed=0.08),
        feat("cs2", "constant_speed", 5.0, 7.0, speed=0.085),
        feat("sp1", "surface_proximity", 4.5, 6.0, surface="surface-0", distance=0.01),
        feat("sp2", "surface_proximity", 5.5, 7.0, surface="surface-0", distance=0.012),
    )
    spec, _ = compile_features(doc, make_demo())
    (wp,) = spec.of_kind("waypoint")
    assert (wp.t_start, wp.t_end, wp.source) == (3.0, 4.5, ("ip1", "ip2"))
    np.testing.assert_allclose(wp.position, [0.51, 0.0, 0.01], atol=1e-9)
    limits = spec.of_kind("speed_limit")
    assert [(c.t_start, c.t_end, c.max_speed) for c in limits] == [
        (4.5, 7.0, 0.12),
        (7.0, 8.0, 0.2),
    ]
    (cs,) = spec.of_kind("constant_speed")
    # weighted by interval length: (1.5 * 0.08 + 2.0 * 0.085) / 3.5
    assert cs.speed == pytest.approx((1.5 * 0.08 + 2.0 * 0.085) / 3.5, abs=1e-6)
    (sc,) = spec.of_kind("surface_contact")
    assert (sc.t_start, sc.t_end) == (4.5, 7.0) and len(sc.path) == 26
    assert sc.offset == pytest.approx(0.011, abs=1e-6)  # equal lengths: plain mean


def test_overlapping_axis_holds_merge_into_one_the_demo_still_satisfies():
    """Merged axis holds: the length-weighted mean axis and direction, and a tolerance that
    still contains every merged hold's cone (its tolerance plus how far its axis and direction
    moved), so that the demonstration keeps what was approved."""
    d2 = [0.0, math.sin(0.1), math.cos(0.1)]
    doc = doc_of(
        feat("ah1", "axis_hold", 1.0, 5.0, axis=[0, 0, 1], direction=[0, 0, 1], tolerance=0.2),
        feat("ah2", "axis_hold", 4.0, 6.0, axis=[0, 0, 1], direction=d2, tolerance=0.25),
        feat("ah3", "axis_hold", 7.0, 9.0, axis=[0, 0, 1], direction=[0, 0, 1], tolerance=0.2),
    )
    first, second = compile_features(doc, make_demo())[0].of_kind("axis_hold")
    assert (first.t_start, first.t_end, first.source) == (1.0, 6.0, ("ah1", "ah2"))
    tilt = math.atan2(first.direction[1], first.direction[2])
    assert tilt == pytest.approx(0.1 / 3, abs=2e-3)  # 4 s of 0 and 2 s of 0.1 rad
    assert first.axis == (0.0, 0.0, 1.0)
    assert first.tolerance == pytest.approx(0.25 + 0.1 - tilt, abs=2e-6)
    assert first.tolerance >= 0.25 + 0.1 - tilt  # rounded up, never down
    assert (second.t_start, second.t_end, second.tolerance) == (7.0, 9.0, 0.2)


@pytest.mark.parametrize(
    "a,b,fragment",
    [
        (
            feat("ip1", "intermediary_point", 3.0, 4.0, position=[0.5, 0.0, 0.01]),
            feat("ip2", "intermediary_point", 3.5, 4.5, position=[0.5, 0.3, 0.01]),
            "two places 0.300 m apart",
        ),
        (
            feat("sb1", "speed_below", 4.5, 7.0, threshold=0.05, max_speed=0.04),
            feat("cs1", "constant_speed", 5.0, 6.0, speed=0.08),
            "speed limit of 0.05 m/s is below the constant speed 0.08 m/s",
        ),
        (
            feat("cs1", "constant_speed", 4.5, 6.0, speed=0.05),
            feat("cs2", "constant_speed", 5.0, 7.0, speed=0.1),
            "differ by 50 %",
        ),
        (
            feat("cd1", "constant_direction", 4.5, 6.0, direction=[1, 0, 0]),
            feat("cd2", "constant_direction", 5.0, 7.0, direction=[0, 1, 0]),
            "directions differ by 90.0 deg",
        ),
        (
            feat("oh1", "orientation_hold", 1.0, 6.0, orientation=[0, 0, 0, 1], tolerance=0.05),
            feat("oh2", "orientation_hold", 5.0, 9.0, orientation=TILT, tolerance=0.05),
            "held orientations differ by 45.8 deg",
        ),
        (
            feat("ah1", "axis_hold", 1.0, 6.0, axis=[0, 0, 1], direction=[0, 0, 1], tolerance=0.26),
            feat(
                "ah2", "axis_hold", 5.0, 9.0, axis=[0, 0, 1], direction=[0, 0.5, 1], tolerance=0.26
            ),  # fmt: skip
            "held directions differ by 26.6 deg, more than the tolerance",
        ),
        (
            feat("ah1", "axis_hold", 1.0, 6.0, axis=[0, 0, 1], direction=[0, 0, 1], tolerance=0.26),
            feat("ah2", "axis_hold", 5.0, 9.0, axis=[1, 0, 0], direction=[0, 0, 1], tolerance=0.26),
            "held object axes differ by 90.0 deg",
        ),
        (
            feat("oh1", "orientation_hold", 1.0, 6.0, orientation=[0, 0, 0, 1], tolerance=0.05),
            feat("ah1", "axis_hold", 5.0, 9.0, axis=[1, 0, 0], direction=[0, 0, 1], tolerance=0.26),
            "the held orientation puts the held axis 90.0 deg from its direction",
        ),
    ],
)
def test_contradictions_name_both_features(a, b, fragment):
    with pytest.raises(InputError) as info:
        compile_features(doc_of(a, b), make_demo(), where="approved.json")
    message = str(info.value)
    assert a["id"] in message and b["id"] in message and fragment in message, message
    assert message.startswith("approved.json: $.features[0], $.features[1]: contradicting")


def test_a_contradiction_among_unapproved_features_is_ignored():
    doc = doc_of(
        feat("ip1", "intermediary_point", 3.0, 4.0, position=[0.5, 0.0, 0.01]),
        feat("ip2", "intermediary_point", 3.5, 4.5, approved=False, position=[0.5, 0.3, 0.01]),
    )
    assert len(compile_features(doc, make_demo())[0].constraints) == 1


def test_bad_references_are_input_errors():
    doc = doc_of(feat("sp", "surface_proximity", 4.5, 7.0, surface="wall", distance=0.01))
    with pytest.raises(InputError, match=r"f\.json: \$\.features\[0\]\.surface: surface 'wall'"):
        compile_features(doc, make_demo(), where="f.json")
    doc = doc_of(
        feat("sp", "surface_proximity", 4.5, 7.0, surface="surface-0", distance=0.01), surfaces=[]
    )
    with pytest.raises(InputError, match="detect was run without --scene"):
        compile_features(doc, make_demo())
    doc = doc_of(feat("ip", "intermediary_point", 20.0, 21.0, position=[0.5, 0.0, 0.01]))
    with pytest.raises(
        InputError, match=r"\$\.features\[0\]: interval \[120, 121\] s lies outside"
    ):
        compile_features(doc, make_demo())


def test_an_empty_interval_is_an_input_error():
    doc = doc_of(feat("sp", "surface_proximity", 5.0, 5.0, surface="surface-0", distance=0.01))
    with pytest.raises(InputError, match=r"f: \$\.features\[0\]: expected an interval of positive"):
        compile_features(doc, make_demo(), where="f")


def test_intervals_are_clipped_to_the_demo():
    doc = doc_of(feat("oh", "orientation_hold", -1.0, 12.0, orientation=TILT, tolerance=0.1))
    (oh,) = compile_features(doc, make_demo())[0].constraints
    assert (oh.t_start, oh.t_end) == (0.0, 10.0)


@pytest.fixture
def files(tmp_path):
    make_demo().write(tmp_path / "demo.csv")
    write_json(tmp_path / "approved.json", full_doc())
    return tmp_path


def test_compile_file_resolves_the_demo_beside_the_features(files, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path.parent)  # the demo is found relative to the file, not the cwd
    spec, _ = compile_file(files / "approved.json")
    assert len(spec.constraints) == 9
    # --demo overrides; a missing demo names the file
    (files / "other").mkdir()
    make_demo().write(files / "other" / "d.csv")
    doc = full_doc()
    doc["demo"] = "missing.csv"
    write_json(files / "approved.json", doc)
    assert compile_file(files / "approved.json", files / "other" / "d.csv")[0] == spec
    with pytest.raises(InputError, match="missing.csv"):
        compile_file(files / "approved.json")
    del doc["demo"]
    write_json(files / "approved.json", doc)
    with pytest.raises(InputError, match=r"\$\.demo: the features file names no demonstration"):
        compile_file(files / "approved.json")


def test_compiled_spec_round_trips(files):
    spec, _ = compile_file(files / "approved.json")
    for name in ("spec.json", "spec.yaml"):
        save_spec(spec, files / name)
        again = load_spec(files / name)
        assert again == spec
        save_spec(again, files / f"2{name}")
        assert (files / name).read_bytes() == (files / f"2{name}").read_bytes()


def test_cli_compile(files, capsys):
    assert main(["compile", str(files / "approved.json"), "--out", str(files / "spec.yaml")]) == 0
    out, err = capsys.readouterr()
    assert (
        "1 waypoint" in out
        and "note: accelerating has no constraint kind; left out 1: accelerating-1" in err
    )
    assert load_spec(files / "spec.yaml").by_id("waypoint_1").tolerance == 0.01
    argv = ["compile", str(files / "approved.json"), "--out", str(files / "s.json")]
    assert main([*argv, "--waypoint-tolerance", "0.02"]) == 0
    assert json.loads((files / "s.json").read_text())["constraints"][1]["tolerance"] == 0.02
    capsys.readouterr()
    # bad input: exit 2, one line naming the JSON path, nothing written
    doc = full_doc()
    doc["features"][2]["threshold"] = "slow"
    write_json(files / "bad.json", doc)
    assert main(["compile", str(files / "bad.json"), "--out", str(files / "bad_spec.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and '$.features[2].threshold: expected number, got "slow"' in err
    assert not (files / "bad_spec.json").exists()
    assert main([*argv, "--path-rate", "0"]) == 2


def test_default_config_matches_the_docs():
    c = CompileConfig()
    assert (c.waypoint_tolerance, c.merge_distance, c.path_rate) == (0.01, 0.05, 10.0)


def test_tool_offset_recorded_by_detect_moves_the_compiled_points(tmp_path):
    """detect --tool-offset records the offset; compile applies it to the demo it re-reads."""
    sim = tmp_path / "sim"
    run = [sys.executable, "-m", "tacit"]
    subprocess.run(
        run + ["simulate", "checkout_scan", "--out", str(sim)], check=True, capture_output=True
    )
    specs = {}
    for name, extra in (("plain", []), ("offset", ["--tool-offset", "0,0,0.1"])):
        feats, spec = tmp_path / f"{name}.json", tmp_path / f"{name}-spec.json"
        subprocess.run(
            run + ["detect", str(sim / "demo.csv"), "--out", str(feats), *extra],
            check=True,
            capture_output=True,
        )
        doc = json.loads(feats.read_text())
        for f in doc["features"]:
            f["approved"] = f["kind"] == "intermediary_point"
        feats.write_text(json.dumps(doc))
        subprocess.run(
            run + ["compile", str(feats), "--out", str(spec)], check=True, capture_output=True
        )
        specs[name] = load_spec(spec)
    # the item is held tilted by 40 deg about x at the scanner: the offset point moves with it
    a = [c for c in specs["plain"].constraints if c.kind == "waypoint"][0]
    b = [c for c in specs["offset"].constraints if c.kind == "waypoint"][0]
    moved = np.subtract(b.position, a.position)
    assert np.linalg.norm(moved) == pytest.approx(0.1, abs=0.005)
    assert moved[2] == pytest.approx(0.1 * np.cos(np.radians(40)), abs=0.01)


def test_overlapping_shakes_of_different_frequencies_contradict():
    a = feat("sh1", "shaking", 7.0, 8.0, frequency=3.0, amplitude=0.01, axis=[0, 1, 0])
    b = feat("sh2", "shaking", 7.5, 8.5, frequency=5.0, amplitude=0.01, axis=[0, 1, 0])
    with pytest.raises(InputError) as info:
        compile_features(doc_of(a, b), make_demo(), where="approved.json")
    message = str(info.value)
    assert "sh1" in message and "sh2" in message and "differ by 40 %" in message, message
    assert message.startswith("approved.json: $.features[0], $.features[1]: contradicting")
    # within the judge's 20 % they merge into one shake of the mean frequency
    b["frequency"] = 3.3
    (shake,) = compile_features(doc_of(a, b), make_demo())[0].constraints
    assert (shake.t_start, shake.t_end) == (7.0, 8.5) and shake.source == ("sh1", "sh2")
    assert shake.frequency == pytest.approx(3.15, abs=1e-9)


def test_angular_velocities_with_zero_rates_merge_without_dividing_by_zero():
    def spin(fid, t0, t1, rate, axis=(0, 0, 1)):
        return feat(fid, "constant_angular_velocity", t0, t1, axis=list(axis), rate=rate)

    with np.errstate(all="raise"):  # a division by zero would raise here
        (both,) = compile_features(
            doc_of(spin("a", 1.2, 2.0, 0.0), spin("b", 1.5, 2.8, 0.0, (1, 0, 0))), make_demo()
        )[0].constraints
    assert both.rate == 0.0 and both.axis == (0.0, 0.0, 1.0)
    assert (both.t_start, both.t_end) == (1.2, 2.8)
    # a zero rate against a turning one contradicts by the rate, not by a NaN axis
    with pytest.raises(InputError, match=r"rotation rates 0 and 0.5 rad/s differ by 100 %"):
        compile_features(doc_of(spin("a", 1.2, 2.0, 0.0), spin("b", 1.5, 2.8, 0.5)), make_demo())
