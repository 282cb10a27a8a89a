"""The packaged JSON Schemas: valid documents pass, each kind of offence names its JSON path."""

from __future__ import annotations

import copy

import pytest
from jsonschema import Draft202012Validator

from tacit.core.errors import InputError
from tacit.features.schemas import load_schema, validate_features, validate_spec

Q = [0.0, 0.0, 0.0, 1.0]


def feature(fid: str, kind: str, **extra) -> dict:
    return {"id": fid, "kind": kind, "t_start": 1.0, "t_end": 3.0, "approved": None, **extra}


def features_doc() -> dict:
    """One feature of every kind (docs/formats.md), with its extra fields."""
    return {
        "format": "tacit.features",
        "version": 1,
        "demo": "demo.csv",
        "parameters": {"speed_below": {"threshold": 0.1}},
        "surfaces": [
            {
                "id": "s0",
                "normal": [0.0, 0.0, 1.0],
                "point": [0.5, 0.0, 0.0],
                "axes": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                "extent": [[-0.2, 0.2], [-0.3, 0.3]],
                "points": 12000,
            }
        ],
        "features": [
            feature("ip1", "intermediary_point", position=[0.5, 0.1, 0.2]),
            feature("sp1", "surface_proximity", surface="s0", distance=-0.002, approved=True),
            feature("sb1", "speed_below", threshold=0.1, max_speed=0.08, score=0.9),
            feature("cs1", "constant_speed", speed=0.05, approved=False),
            feature("cav1", "constant_angular_velocity", axis=[0.0, 0.0, 1.0], rate=0.5),
            feature("acc1", "accelerating", acceleration=0.3),
            feature("dec1", "decelerating", acceleration=-0.3, optional=True),
            feature("cd1", "constant_direction", direction=[1.0, 0.0, 0.0], detector_note="x"),
            feature("sh1", "shaking", frequency=3.0, amplitude=0.01),
            feature("oh1", "orientation_hold", orientation=Q, tolerance=0.087),
        ],
    }


def spec_doc() -> dict:
    """A spec with one constraint of every kind (docs/formats.md)."""

    def c(cid, kind, **fields):
        return {"id": cid, "kind": kind, "t_start": 1.0, "t_end": 2.0, "source": ["f"], **fields}

    pose = {"position": [0.4, 0.0, 0.1], "orientation": Q}
    return {
        "format": "tacit.spec",
        "version": 1,
        "duration": 10.0,
        "start": pose,
        "goal": copy.deepcopy(pose),
        "constraints": [
            c("w1", "waypoint", position=[0.5, 0.0, 0.2], tolerance=0.01, orientation=Q),
            c(
                "s1",
                "surface_contact",
                surface="s0",
                plane={"normal": [0.0, 0.0, 1.0], "point": [0.0, 0.0, 0.0]},
                offset=0.01,
                path=[[1.0, 0.4, 0.0, 0.01], [2.0, 0.5, 0.0, 0.01]],
            ),
            c("v1", "speed_limit", max_speed=0.1),
            c("v2", "constant_speed", speed=0.05, tolerance=0.15),
            c("d1", "direction", direction=[1.0, 0.0, 0.0], tolerance=0.17),
            c("o1", "orientation_hold", orientation=Q, tolerance=0.087),
            c("a1", "angular_velocity", axis=[0.0, 0.0, 1.0], rate=0.5),
            c("k1", "shaking", frequency=3.0, amplitude=0.01, axis=[0.0, 1.0, 0.0]),
        ],
    }


def test_schemas_are_valid_draft_2020_12():
    for name in ("features", "spec"):
        schema = load_schema(name)
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        Draft202012Validator.check_schema(schema)


def test_valid_documents_pass():
    validate_features(features_doc(), "features.json")
    validate_spec(spec_doc(), "spec.json")
    labels = features_doc()
    for f in labels["features"]:
        f["approved"] = True
    del labels["surfaces"], labels["demo"], labels["parameters"]
    validate_features(labels, "labels.json")


def _error(validate, doc, where) -> str:
    with pytest.raises(InputError) as info:
        validate(doc, where)
    return str(info.value)


def _edit(doc, path, value):
    """Set (or with value=KeyError delete) the item at ``path`` (a list of keys/indices)."""
    doc = copy.deepcopy(doc)
    node = doc
    for part in path[:-1]:
        node = node[part]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


SPEC_CASES = [
    (
        ["constraints", 2, "max_speed"],
        "abc",
        '$.constraints[2].max_speed: expected number, got "abc"',
    ),
    (
        ["constraints", 0, "tolerance"],
        KeyError,
        "$.constraints[0].tolerance: missing required field",
    ),
    (["constraints", 0, "postion"], [0, 0, 0], "$.constraints[0].postion: unknown field"),
    (["constraints", 3, "kind"], "fast", '$.constraints[3].kind: expected one of "waypoint"'),
    (["constraints", 0, "position"], [0.5, 0.0], "$.constraints[0].position: expected exactly 3"),
    (
        ["constraints", 0, "position", 1],
        None,
        "$.constraints[0].position[1]: expected number, got null",
    ),
    (
        ["constraints", 2, "max_speed"],
        0.0,
        "$.constraints[2].max_speed: expected a number > 0, got 0.0",
    ),
    (["constraints", 0, "tolerance"], -0.01, "$.constraints[0].tolerance: expected a number > 0"),
    (
        ["constraints", 1, "path"],
        [[1.0, 0.4, 0.0, 0.01]],
        "$.constraints[1].path: expected at least 2",
    ),
    (
        ["constraints", 1, "plane", "normal"],
        [0, 0, 0],
        "$.constraints[1].plane.normal: expected a non-zero",
    ),
    (["constraints", 1, "path", 1, 0], 2.5, "$.constraints[1].path[1][0]: expected a time within"),
    (["constraints", 1, "path", 1, 0], 0.5, "$.constraints[1].path[1][0]: expected a time within"),
    (["constraints", 4, "direction"], [0, 0, 0], "$.constraints[4].direction: expected a non-zero"),
    (
        ["constraints", 5, "orientation"],
        [0, 0, 0, 0.1],
        "$.constraints[5].orientation: expected a unit",
    ),
    (["constraints", 7, "axis"], KeyError, "$.constraints[7].axis: missing required field"),
    (
        ["constraints", 3, "id"],
        "w1",
        "$.constraints[3].id: duplicate id 'w1' (also at $.constraints[0])",
    ),
    (["constraints", 3, "id"], "", "$.constraints[3].id: expected a non-empty string"),
    (["constraints", 3, "t_end"], 0.5, "$.constraints[3].t_end: expected a time >= t_start"),
    (
        ["constraints", 3, "t_end"],
        11.0,
        "$.constraints[3].t_end: expected a time within the duration",
    ),
    (["constraints", 3, "t_start"], -1.0, "$.constraints[3].t_start: expected a number >= 0"),
    (["constraints", 3, "source"], "f", '$.constraints[3].source: expected list, got "f"'),
    (["start", "orientation"], [0, 0, 1], "$.start.orientation: expected exactly 4 numbers, got 3"),
    (
        ["goal", "position", 2],
        float("nan"),
        "$.goal.position[2]: expected a finite number, got nan",
    ),
    (["goal"], KeyError, "$.goal: missing required field"),
    (["duration"], 0, "$.duration: expected a number > 0, got 0"),
    (["format"], "tacit.features", '$.format: expected "tacit.spec", got "tacit.features"'),
    (["version"], 2, "$.version: expected 1, got 2"),
    (["extra"], 1, "$.extra: unknown field: expected one of format, version"),
    (["constraints"], {}, "$.constraints: expected list, got {}"),
]


@pytest.mark.parametrize("path,value,expected", SPEC_CASES)
def test_spec_errors_name_the_json_path(path, value, expected):
    message = _error(validate_spec, _edit(spec_doc(), path, value), "spec.json")
    assert message.startswith(f"spec.json: {expected}"), message


FEATURE_CASES = [
    (["features", 2, "threshold"], "fast", '$.features[2].threshold: expected number, got "fast"'),
    (
        ["features", 0, "approved"],
        "yes",
        "$.features[0].approved: expected boolean (true/false) or null",
    ),
    (["features", 0, "approved"], KeyError, "$.features[0].approved: missing required field"),
    (
        ["features", 0, "position"],
        KeyError,
        "$.features[0].position: missing required field (needed by kind 'intermediary_point')",
    ),
    (["features", 1, "surface"], 1.5, "$.features[1].surface: expected string or integer, got 1.5"),
    (
        ["features", 4, "kind"],
        "spinning",
        '$.features[4].kind: expected one of "intermediary_point"',
    ),
    (["features", 8, "frequency"], 0, "$.features[8].frequency: expected a number > 0, got 0"),
    (
        ["features", 9, "orientation"],
        [0, 0, 0, 3],
        "$.features[9].orientation: expected a unit quaternion",
    ),
    (["features", 3, "id"], "ip1", "$.features[3].id: duplicate id 'ip1' (also at $.features[0])"),
    (["features", 3, "t_end"], 0.0, "$.features[3].t_end: expected a time >= t_start"),
    (["features", 3, "score"], "high", '$.features[3].score: expected number, got "high"'),
    (["surfaces", 0, "normal"], [0, 1], "$.surfaces[0].normal: expected exactly 3 numbers, got 2"),
    (
        ["surfaces", 0, "extent", 1],
        [0.1],
        "$.surfaces[0].extent[1]: expected exactly 2 numbers, got 1",
    ),
    (["format"], "tacit.spec", '$.format: expected "tacit.features", got "tacit.spec"'),
    (["features"], KeyError, "$.features: missing required field"),
]


@pytest.mark.parametrize("path,value,expected", FEATURE_CASES)
def test_feature_errors_name_the_json_path(path, value, expected):
    message = _error(validate_features, _edit(features_doc(), path, value), "features.json")
    assert message.startswith(f"features.json: {expected}"), message


def test_first_offence_in_document_order_is_reported():
    doc = spec_doc()
    doc["constraints"][6]["rate"] = "slow"
    doc["constraints"][2]["max_speed"] = "fast"
    doc["duration"] = -1  # comes before "constraints" in the file
    assert "$.duration:" in _error(validate_spec, doc, "spec.json")
    doc["duration"] = 10.0
    assert "$.constraints[2].max_speed:" in _error(validate_spec, doc, "spec.json")
    # a wrong field inside a constraint of a known kind is reported, not its unevaluated siblings
    doc = spec_doc()
    doc["constraints"][0]["tolerance"] = "abc"
    assert (
        _error(validate_spec, doc, "s.json")
        == 's.json: $.constraints[0].tolerance: expected number, got "abc"'
    )


def test_error_is_one_line_and_carries_where():
    doc = _edit(spec_doc(), ["constraints", 2, "max_speed"], "abc")
    with pytest.raises(InputError) as info:
        validate_spec(doc, "spec.json")
    assert info.value.where == "spec.json: $.constraints[2].max_speed"
    assert "\n" not in str(info.value)


def test_shipped_spec_schema_is_the_composition_of_the_kinds():
    """One source: the kinds' fragments; the shipped file is that composition written out."""
    from tacit.features.constraints import KINDS, spec_schema
    from tacit.features.schemas import shipped_schema

    assert shipped_schema("spec") == spec_schema()
    assert load_schema("spec") == spec_schema()
    kinds = spec_schema()["$defs"]["constraint"]["properties"]["kind"]["enum"]
    assert kinds == list(KINDS)


# ----- the check on write ------------------------------------------------------------------
BROKEN = [
    ("a feature without its kind's field", lambda d: d["features"][0].pop("position")),
    ("an unknown kind", lambda d: d["features"][1].update(kind="speed_abov")),
    ("a missing common field", lambda d: d["features"][2].pop("approved")),
    ("a duplicate id", lambda d: d["features"][3].update(id="ip1")),
    ("an interval that ends before it starts", lambda d: d["features"][4].update(t_end=0.5)),
    ("a time that is a string", lambda d: d["features"][5].update(t_start="1.0")),
    ("a score that is a boolean", lambda d: d["features"][6].update(score=True)),
    ("a NaN", lambda d: d["features"][7].update(t_end=float("nan"))),
    ("a zero direction", lambda d: d["features"][7].update(direction=[0.0, 0.0, 0.0])),
    ("a surface without its normal", lambda d: d["surfaces"][0].pop("normal")),
    ("another format", lambda d: d.update(format="tacit.spec")),
    ("no features list", lambda d: d.pop("features")),
]


@pytest.mark.parametrize("what,edit", BROKEN, ids=[b[0] for b in BROKEN])
def test_the_check_on_write_refuses_what_the_schema_refuses(what, edit):
    from tacit.features.schemas import check_features

    doc = features_doc()
    check_features(copy.deepcopy(doc), "features.json")  # the valid document passes
    edit(doc)
    with pytest.raises(InputError, match=r"^features\.json"):
        validate_features(copy.deepcopy(doc), "features.json")
    with pytest.raises(InputError, match=r"^features\.json"):
        check_features(doc, "features.json")


def test_what_detect_writes_passes_the_full_schema(tmp_path):
    """Every built-in task's features file, written with the check on write, is valid against
    the full JSON Schema when read back (``read_features`` validates it)."""
    from tacit.features.detect import detect
    from tacit.features.io import read_features, write_features
    from tacit.perception.synthetic import TASKS, simulate

    for task in TASKS:
        sim = simulate(task, seed=3, rate=30.0)
        found = detect(sim.demo, sim.surfaces)
        path = tmp_path / f"{task}.json"
        doc = write_features(path, found, demo="demo.csv", surfaces=sim.surfaces)
        validate_features(doc, str(path))
        assert len(read_features(path)) == len(found), task
