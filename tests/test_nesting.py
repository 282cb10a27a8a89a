"""Phases and details: every feature kept by its definition, details nested under their phase,
and the ``movement`` kind from rest to rest."""

from __future__ import annotations

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.features.detect import detect
from tacit.features.evaluate import evaluate
from tacit.features.io import Feature, FeatureSet
from tacit.features.nesting import nest, parents
from tacit.features.schemas import validate_features
from tacit.features.truth import label
from tacit.perception.synthetic import MotionBuilder
from tacit.perception.synthetic.noise import noise_model, observe


def _f(fid: str, kind: str, t0: float, t1: float) -> tuple[str, str, float, float]:
    return (fid, kind, t0, t1)


def test_a_detail_takes_the_shortest_phase_that_contains_it_earliest_on_a_tie():
    items = [
        _f("movement-1", "movement", 0.0, 10.0),
        _f("movement-2", "movement", 2.0, 6.0),  # shorter, also contains the ramp
        _f("movement-3", "movement", 2.5, 6.5),  # as long as movement-2, later
        _f("accelerating-1", "accelerating", 3.0, 3.5),
        _f("accelerating-2", "accelerating", 8.0, 8.5),  # only in movement-1
        _f("decelerating-1", "decelerating", 20.0, 20.5),  # in no phase: a phase itself
        _f("axis_hold-1", "axis_hold", 0.0, 10.0),
        _f("orientation_hold-1", "orientation_hold", 1.0, 4.0),
        _f("orientation_hold-2", "orientation_hold", 0.0, 10.0),  # not shorter: a phase
        _f("constant_direction-1", "constant_direction", 9.9, 10.9),  # 30 % (0.2 s slack): a phase
        _f("constant_speed-1", "constant_speed", 9.0, 10.4),  # 86 % with the slack: a detail
        _f("intermediary_point-1", "intermediary_point", 11.0, 13.0),
        _f("decelerating-2", "decelerating", 10.9, 11.3),  # the settling into the halt
    ]
    got = dict(zip([i[0] for i in items], parents(items), strict=True))
    assert got["accelerating-1"] == "movement-2"
    assert got["accelerating-2"] == "movement-1"
    assert got["decelerating-1"] is None
    assert got["orientation_hold-1"] == "axis_hold-1"
    assert got["orientation_hold-2"] is None
    assert got["constant_direction-1"] is None
    assert got["constant_speed-1"] == "movement-1"
    assert got["decelerating-2"] == "intermediary_point-1"
    # phases are never details: one level deep
    for kind_id in ("movement-1", "movement-2", "movement-3", "axis_hold-1"):
        assert got[kind_id] is None


def test_parent_must_name_a_phase_of_the_same_file():
    base = {"format": "tacit.features", "version": 1, "parameters": {}}
    phase = {"id": "movement-1", "kind": "movement", "t_start": 0, "t_end": 5, "approved": None}
    ramp = {"id": "accelerating-1", "kind": "accelerating", "t_start": 1, "t_end": 1.5,
            "approved": None, "acceleration": 0.3, "parent": "movement-1"}  # fmt: skip
    validate_features({**base, "features": [phase, ramp]})
    with pytest.raises(InputError, match=r"\$\.features\[1\]\.parent: expected the id"):
        validate_features({**base, "features": [phase, {**ramp, "parent": "movement-9"}]})
    nested = {**ramp, "id": "decelerating-1", "kind": "decelerating", "parent": "accelerating-1"}
    with pytest.raises(InputError, match=r"features\[2\]\.parent: expected a phase"):
        validate_features({**base, "features": [phase, ramp, nested]})


def test_approving_a_phase_approves_none_of_its_details():
    features = nest(
        [
            Feature("movement-1", "movement", 0.0, 5.0),
            Feature("accelerating-1", "accelerating", 0.5, 1.0, fields={"acceleration": 0.3}),
        ]
    )
    assert features[1].parent == "movement-1"
    approved = FeatureSet(tuple(features)).approve(ids=["movement-1"])
    assert [f.approved for f in approved] == [True, None]
    assert approved["accelerating-1"].parent == "movement-1"  # kept through the file round trip


@pytest.fixture(scope="module")
def reach_and_carry():
    """Rest, reach, halt 1.5 s, an upright carry that turns about the vertical, goal."""
    from scipy.spatial.transform import Rotation

    m = MotionBuilder([0.4, -0.2, 0.15])
    m.dwell(1.0)
    m.line([0.5, 0.05, 0.25], speed=0.2)
    m.dwell(1.5)
    m.rotate([0, 0, 1], rate=0.5, duration=4.0, center=[0.55, 0.15, 0.25])
    m.dwell(1.0)
    clean = m.build("test")
    demo = observe(clean, 60.0, noise_model("default"), np.random.default_rng(3))
    truth = [Feature.from_dict(f) for f in label(clean)]
    assert Rotation.from_quat(clean.quat[0]).magnitude() < 1e-9
    return truth, detect(demo)


def test_movements_run_from_rest_to_rest(reach_and_carry):
    truth, found = reach_and_carry
    moves = [f for f in truth if f.kind == "movement"]
    assert len(moves) == 2  # the reach, then the carry (the halt between them is a rest)
    halt = next(f for f in truth if f.kind == "intermediary_point")
    # the reach starts at 1 s and passes v_rest = 0.02 m/s within its 0.4 s ramp
    assert 1.0 < moves[0].t_start < 1.2
    assert moves[0].t_end == pytest.approx(halt.t_start, abs=0.05)
    assert moves[1].t_start == pytest.approx(halt.t_end, abs=0.05)
    score = evaluate(truth, found)["movement"]
    assert (score.tp, score.fp, score.fn) == (2, 0, 0)


def test_details_are_nested_under_their_movement_and_none_is_dropped(reach_and_carry):
    truth, found = reach_and_carry
    by_id = {f.id: f for f in found}
    ramps = [f for f in found if f.kind in ("accelerating", "decelerating")]
    assert ramps and all(by_id[f.parent].kind in ("movement", "intermediary_point") for f in ramps)
    assert sum(by_id[f.parent].kind == "movement" for f in ramps) >= len(ramps) - 2
    for f in found:
        if f.parent is not None:
            phase = by_id[f.parent]
            inside = min(f.t_end, phase.t_end + 0.2) - max(f.t_start, phase.t_start - 0.2)
            assert inside >= 0.5 * f.duration and phase.parent is None
    # the truth nests alike, and labels every orientation hold by its definition
    truth_ids = {f.id: f for f in truth}
    for f in truth:
        if f.parent is not None:
            assert truth_ids[f.parent].parent is None
    holds = [f for f in truth if f.kind == "orientation_hold"]
    axis = [f for f in truth if f.kind == "axis_hold"]
    assert axis and holds
    assert evaluate(truth, found)["orientation_hold"].fn == 0


def test_an_approved_movement_compiles_to_no_constraint():
    from tacit.features.compile import compile_features

    m = MotionBuilder([0.4, -0.2, 0.15])
    m.dwell(1.0)
    m.line([0.5, 0.05, 0.25], speed=0.2)
    m.dwell(1.0)
    demo = m.build("test")
    doc = FeatureSet(tuple(detect(demo))).approve(kinds=["movement"]).to_dict()
    moves = [f["id"] for f in doc["features"] if f["kind"] == "movement"]
    assert moves == ["movement-1"]
    spec, notes = compile_features(doc, demo)
    assert f"movement has no constraint kind; left out 1: {moves[0]}" in notes
    assert all(moves[0] not in c.source for c in spec.constraints)
