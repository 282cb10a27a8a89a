"""An impossible edit names the constraint that asks for the impossible, not a bystander.

Per kind, the hand task of ``test_problem`` gets one constraint of that kind made alone
impossible (out of reach, too slow for the places it runs between, turned against the start,
faster than the joints allow); ``tacit reconstruct`` refuses it (``InputError``, exit 2) with
that constraint's id first. The cheap checks of ``reconstruction.feasibility`` catch these
before the solve; what they cannot see (a speed the joints allow but the path's curvature does
not) is named by the relaxed solve, whose slacks rank relative to each constraint's tolerance.
"""

from __future__ import annotations

import math

import pytest
from scipy.spatial.transform import Rotation
from test_problem import hand_spec

from tacit.core.errors import InputError
from tacit.features.spec import TaskSpec
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct

CONFIG = ReconstructionConfig(replay_html=False, plots=False, show_progress=False)
REACH = (0.9, 1.9)  # [s] the reach from the start to the waypoint: the object moves


def edited(change=None, extra=None, drop=()) -> TaskSpec:
    """The hand task with constraint fields changed (id -> fields), one constraint added and
    some dropped."""
    doc = hand_spec().to_dict()
    doc["constraints"] = [c for c in doc["constraints"] if c["id"] not in drop]
    for c in doc["constraints"]:
        c.update((change or {}).get(c["id"], {}))
    if extra is not None:
        doc["constraints"].append({"source": [], **extra})
    return TaskSpec.from_dict(doc)


def far_table() -> dict:
    """The slide's plane and path moved 1.5 m along x: out of the Panda's reach."""
    table = next(c for c in hand_spec().to_dict()["constraints"] if c["id"] == "table")
    return {
        "plane": {"normal": [0, 0, 1], "point": [2.0, 0.0, 0.0]},
        "path": [[s[0], s[1] + 1.5, s[2], s[3]] for s in table["path"]],
    }


TILTED = list(Rotation.from_euler("x", 90, degrees=True).as_quat())
CASES = {
    "waypoint": (edited({"wp": {"position": [2.0, 0.0, 0.15]}}), "wp", "out of panda's reach"),
    "surface_contact": (edited({"table": far_table()}), "table", "out of panda's reach"),
    "speed_limit": (edited({"slow": {"max_speed": 0.001}}), "slow", "on average, above"),
    "constant_speed": (
        edited(extra={"id": "steady", "kind": "constant_speed", "t_start": REACH[0],
                      "t_end": REACH[1], "speed": 20.0, "tolerance": 0.15}),
        "steady",
        "joint velocity limits allow at most",
    ),
    "direction": (
        edited(extra={"id": "heading", "kind": "direction", "t_start": 3.8, "t_end": 5.4,
                      "direction": [0, -1, 0], "tolerance": math.radians(10)}),
        "heading",
        "outside its 10 deg cone",
    ),
    "orientation_hold": (
        edited(extra={"id": "tilted", "kind": "orientation_hold", "t_start": 0.0,
                      "t_end": 1.0, "orientation": TILTED, "tolerance": math.radians(5)}),
        "tilted",
        "start's and tilted's orientations are 1.57 rad apart",
    ),
    "axis_hold": (
        edited(extra={"id": "sideways", "kind": "axis_hold", "t_start": 0.0, "t_end": 1.0,
                      "axis": [0, 0, 1], "direction": [1, 0, 0],
                      "tolerance": math.radians(15)}),
        "sideways",
        "start's orientation puts sideways's axis 1.57 rad from its direction",
    ),
    "angular_velocity": (
        edited(extra={"id": "spin", "kind": "angular_velocity", "t_start": REACH[0],
                      "t_end": REACH[1], "axis": [0, 0, 1], "rate": 60.0}),
        "spin",
        "joint velocity limits allow at most",
    ),
    "shaking": (
        edited(extra={"id": "shake", "kind": "shaking", "t_start": REACH[0], "t_end": REACH[1],
                      "frequency": 8.0, "amplitude": 0.5, "axis": [0, 0, 1]}),
        "shake",
        "joint velocity limits allow at most",
    ),
}  # fmt: skip


@pytest.mark.parametrize("kind", list(CASES))
def test_a_kind_made_alone_impossible_is_named_first(robot, kind):
    spec, cid, why = CASES[kind]
    assert any(c.kind == kind and c.id == cid for c in spec.constraints)
    with pytest.raises(InputError) as err:
        reconstruct(spec, robot, None, CONFIG)
    text = err.value.reason
    assert text.startswith(f"constraint {cid} ({kind}) cannot be held: "), text
    assert why in text, text


def test_every_kind_has_a_case():
    from tacit.features.constraints import KINDS

    assert set(CASES) == set(KINDS)


def test_feasible_edits_pass_the_checks(robot):
    """The checks refuse nothing the optimiser holds: the hand task, a waypoint moved, a
    reachable speed."""
    from tacit.reconstruction.feasibility import conflict_failures, reach_failures
    from tacit.reconstruction.problem import OptimizerOptions

    for spec in (hand_spec(), hand_spec(waypoint=[0.5, 0.05, 0.15])):
        assert conflict_failures(spec, OptimizerOptions(), CONFIG.judge) == []
        assert reach_failures(spec, robot, OptimizerOptions(), CONFIG.judge) == []


def test_a_speed_the_joints_allow_but_the_path_does_not_is_named_by_the_relaxed_solve(robot):
    """The issue's case: a constant speed far above the slide's, over the slide whose path the
    surface contact keeps: the joints could move that fast there, the path (1 cm of the
    recorded one at every instant) cannot. The relaxed problem gives up the speed, not the
    contact, since its slacks count in each constraint's tolerances."""
    fast = {"id": "fast", "kind": "constant_speed", "t_start": 4.0, "t_end": 5.2,
            "speed": 1.5, "tolerance": 0.15}  # fmt: skip
    spec = edited(extra=fast, drop=("slow",))
    with pytest.raises(InputError) as err:
        reconstruct(spec, robot, None, CONFIG)
    assert err.value.reason.startswith("constraint fast (constant_speed) cannot be held"), (
        err.value.reason
    )


def test_the_demands_answer_the_checks_themselves():
    """The checks ask each demand, never its type: the positions it fixes, the speed it needs,
    its check against the places, and a hold's against another hold (either way round)."""
    from tacit.features.constraints.base import (
        Attitude,
        AxisAttitude,
        Demand,
        JudgeConfig,
        Pace,
        Place,
        Turn,
    )

    pins = Place((0.0, 1.0), ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), 0.01).pins("wp")
    assert [(p.t, p.owner, p.tolerance) for p in pins] == [(0.0, "wp", 0.01), (1.0, "wp", 0.01)]
    misfit = Pace(0.0, 1.0, max_speed=0.5).against_pins(pins, JudgeConfig())
    assert misfit.why.startswith("between wp at 0 s and wp at 1 s the object must move at 0.98")
    assert Pace(0.0, 1.0, max_speed=2.0).against_pins(pins, JudgeConfig()) is None
    assert Pace(0.0, 1.0, min_speed=0.2).need() == (0.2, "linear")
    assert Turn(0.0, 1.0, 0.0).need() is None
    plain = Demand()
    assert plain.pins("x") == [] and plain.need() is None and not plain.holds_attitude
    upright = Attitude(0.0, 1.0, (0.0, 0.0, 0.0, 1.0), 0.1)
    sideways = AxisAttitude(0.5, 2.0, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), 0.2)
    off, what = upright.misfit(sideways, "a", "b")
    assert (off, what) == sideways.misfit(upright, "b", "a")
    assert off == pytest.approx(math.pi / 2)
    assert what == "a's orientation puts b's axis 1.57 rad from its direction"
