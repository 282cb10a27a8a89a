"""Task spec dataclasses and files: round trips, YAML export, validation on load, hand edits."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.features.spec import (
    KINDS,
    AngularVelocity,
    AxisHold,
    ConstantSpeed,
    Direction,
    OrientationHold,
    Plane,
    Shaking,
    SpecPose,
    SpeedLimit,
    SurfaceContact,
    TaskSpec,
    Waypoint,
    load_spec,
    save_spec,
)

Q = (0.0, 0.0, 0.0, 1.0)


def make_spec() -> TaskSpec:
    """One constraint of every kind, with awkward floats (exponents, long fractions)."""
    tilt = (0.0, math.sin(0.3), 0.0, math.cos(0.3))
    return TaskSpec(
        duration=12.345678901234,
        start=SpecPose((0.4, -0.1, 0.1), Q),
        goal=SpecPose((0.6, 0.2, 0.1), tilt),
        constraints=(
            Waypoint(
                id="waypoint_1",
                t_start=2.0,
                t_end=3.5,
                source=("ip1", "oh1"),
                position=(0.5, 1e-05, 0.2),
                tolerance=0.01,
                orientation=tilt,
                orientation_tolerance=0.0873,
            ),
            SurfaceContact(
                id="surface_contact_1",
                t_start=4.0,
                t_end=5.0,
                source=("sp1",),
                plane=Plane(
                    (0.0, 0.0, 1.0), (0.5, 0.0, 0.0), ((1, 0, 0), (0, 1, 0)), ((-1, 1), (-2, 2))
                ),
                offset=0.012,
                path=((4.0, 0.4, 0.0, 0.012), (4.5, 0.45, 1.5e-7, 0.012), (5.0, 0.5, 0.0, 0.012)),
                surface="s0",
            ),
            SpeedLimit(id="speed_limit_1", t_start=4.0, t_end=6.0, source=("sb1",), max_speed=0.1),
            ConstantSpeed(
                id="cs_1", t_start=4.0, t_end=6.0, source=("cs1",), speed=0.05, tolerance=0.15
            ),
            Direction(id="d_1", t_start=4.0, t_end=5.0, source=(), direction=(1.0, 0.0, 0.0)),
            OrientationHold(
                id="o_1",
                t_start=1.0,
                t_end=9.0,
                source=("oh1",),
                orientation=tilt,
                tolerance=0.0873,
            ),
            AxisHold(
                id="h_1",
                t_start=1.0,
                t_end=6.0,
                source=("ah1",),
                axis=(0.0, 0.0, 1.0),
                direction=(0.0, 0.28, 0.96),
                tolerance=0.2617993878,
            ),
            AngularVelocity(
                id="a_1", t_start=7.0, t_end=9.0, source=("c",), axis=(0.0, 0.0, 1.0), rate=-0.5
            ),
            Shaking(
                id="k_1",
                t_start=10.0,
                t_end=11.0,
                source=("s",),
                frequency=3.0,
                amplitude=0.01,
                axis=(0.0, 1.0, 0.0),
            ),
        ),
    )


@pytest.mark.parametrize("name", ["spec.json", "spec.yaml", "spec.yml"])
def test_write_read_write_is_byte_identical(tmp_path, name):
    spec = make_spec()
    first = tmp_path / name
    save_spec(spec, first)
    loaded = load_spec(first)
    assert loaded == spec
    second = tmp_path / f"again_{name}"
    save_spec(loaded, second)
    assert first.read_bytes() == second.read_bytes()


def test_yaml_and_json_hold_the_same_document(tmp_path):
    import yaml

    save_spec(make_spec(), tmp_path / "s.json")
    save_spec(make_spec(), tmp_path / "s.yaml")
    from_json = json.loads((tmp_path / "s.json").read_text())
    from_yaml = yaml.safe_load((tmp_path / "s.yaml").read_text())
    assert from_json == from_yaml
    # awkward floats survive YAML as floats, not strings
    assert from_yaml["constraints"][0]["position"][1] == 1e-05
    assert from_yaml["constraints"][1]["path"][1][2] == 1.5e-07
    assert from_json["format"] == "tacit.spec" and from_json["version"] == 1


def test_json_keys_are_those_of_the_contract(tmp_path):
    save_spec(make_spec(), tmp_path / "s.json")
    doc = json.loads((tmp_path / "s.json").read_text())
    assert list(doc) == ["format", "version", "duration", "start", "goal", "constraints"]
    assert list(doc["start"]) == ["position", "orientation"]
    by_kind = {c["kind"]: c for c in doc["constraints"]}
    assert set(by_kind) == set(KINDS)
    for c in doc["constraints"]:
        assert list(c)[:5] == ["id", "kind", "t_start", "t_end", "source"]
    assert {"plane", "offset", "path"} <= set(by_kind["surface_contact"])
    assert set(by_kind["surface_contact"]["plane"]) >= {"normal", "point"}
    assert {"frequency", "amplitude", "axis"} <= set(by_kind["shaking"])
    assert {"axis", "rate"} <= set(by_kind["angular_velocity"])
    assert {"axis", "direction", "tolerance"} <= set(by_kind["axis_hold"])
    assert "tolerance" not in by_kind["direction"]  # None fields are left out


def test_load_validates_with_json_path(tmp_path):
    path = tmp_path / "spec.json"
    save_spec(make_spec(), path)
    doc = json.loads(path.read_text())
    doc["constraints"][2]["max_speed"] = "abc"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError) as info:
        load_spec(path)
    assert str(info.value) == f'{path}: $.constraints[2].max_speed: expected number, got "abc"'


def test_yaml_syntax_error_names_line_and_column(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text("format: tacit.spec\nversion: 1\nduration: [1, 2\n")
    with pytest.raises(InputError) as info:
        load_spec(path)
    assert str(info.value).startswith(f"{path}:4:1: not valid YAML")


def test_yaml_schema_error_names_json_path(tmp_path):
    save_spec(make_spec(), tmp_path / "spec.yaml")
    text = (tmp_path / "spec.yaml").read_text().replace("tolerance: 0.01\n", "tolerance: abc\n")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(
        InputError, match=r'\$\.constraints\[0\]\.tolerance: expected number, got "abc"'
    ):
        load_spec(tmp_path / "bad.yaml")


def test_missing_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_spec(tmp_path / "nope.json")
    with pytest.raises(InputError, match="file not found"):
        load_spec(tmp_path / "nope.yaml")


def test_save_refuses_an_invalid_spec_and_writes_nothing(tmp_path):
    bad = replace(make_spec(), duration=1.0)  # constraints end after the duration
    with pytest.raises(InputError, match=r"\$\.constraints\[0\]\.t_end: expected a time within"):
        save_spec(bad, tmp_path / "spec.json")
    assert list(tmp_path.iterdir()) == []


def test_hand_edited_spec_is_honoured(tmp_path):
    """A waypoint moved and a surface raised by hand validate and change what is read."""
    path = tmp_path / "spec.json"
    save_spec(make_spec(), path)
    doc = json.loads(path.read_text())
    doc["constraints"][0]["position"] = [0.55, 0.05, 0.25]
    doc["constraints"][1]["plane"]["point"] = [0.5, 0.0, 0.05]  # the table is 5 cm higher
    path.write_text(json.dumps(doc, indent=4))
    spec = load_spec(path)
    assert spec.by_id("waypoint_1").position == (0.55, 0.05, 0.25)
    t, targets = spec.by_id("surface_contact_1").targets()
    np.testing.assert_allclose(t, [4.0, 4.5, 5.0], atol=1e-12)
    np.testing.assert_allclose(targets[:, 2], 0.05 + 0.012, atol=1e-12)
    np.testing.assert_allclose(targets[:, :2], [[0.4, 0.0], [0.45, 1.5e-7], [0.5, 0.0]], atol=1e-12)


def test_targets_on_a_tilted_plane():
    normal = np.array([0.0, -math.sin(0.4), math.cos(0.4)])
    point = np.array([0.5, 0.0, 0.1])
    c = SurfaceContact(
        id="s",
        t_start=0.0,
        t_end=1.0,
        plane=Plane(tuple(normal), tuple(point)),
        offset=0.02,
        path=((0.0, 0.5, 0.1, 0.3), (1.0, 0.6, -0.1, 0.0)),
    )
    _, targets = c.targets()
    np.testing.assert_allclose((targets - point) @ normal, [0.02, 0.02], atol=1e-12)
    # the in-plane coordinates are kept: the move is along the normal only
    raw = np.array([[0.5, 0.1, 0.3], [0.6, -0.1, 0.0]])
    moved = targets - raw
    np.testing.assert_allclose(np.cross(moved, normal), 0.0, atol=1e-12)


def test_non_unit_quaternions_and_vectors_are_normalised_on_load(tmp_path):
    doc = make_spec().to_dict()
    doc["goal"]["orientation"] = [0.0, 0.0, 0.0, 2.0]
    doc["constraints"][4]["direction"] = [3.0, 4.0, 0.0]
    spec = TaskSpec.from_dict(doc, "hand.json")
    assert spec.goal.orientation == (0.0, 0.0, 0.0, 1.0)
    np.testing.assert_allclose(spec.by_id("d_1").direction, [0.6, 0.8, 0.0], atol=1e-15)


def test_of_kind_and_by_id():
    spec = make_spec()
    assert [c.id for c in spec.of_kind("speed_limit")] == ["speed_limit_1"]
    assert spec.of_kind(Shaking)[0].axis == (0.0, 1.0, 0.0)
    with pytest.raises(KeyError):
        spec.of_kind("teleport")
    with pytest.raises(KeyError):
        spec.by_id("nope")
