"""``--ends``: the start and goal demand the full pose where the arm can hold it, else their
position (and what the approved holds demand there), with a note; a refusal names the demand."""

from __future__ import annotations

import math

import pytest

from tacit.core.errors import InputError
from tacit.features.constraints.anchor import Anchor
from tacit.features.constraints.base import Attitude, Place
from tacit.features.spec import TaskSpec
from tacit.reconstruction.feasibility import with_ends
from tacit.reconstruction.problem import OptimizerOptions
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct_spec

START = "constraint start (start) cannot be held: from none of the 12 base placements ..."


def test_anchor_demands_follow_the_ends():
    anchor = Anchor("start", (0.4, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))
    full = anchor.demands(0.0, OptimizerOptions())
    assert [type(d) for d in full] == [Place, Attitude]
    assert full[1].tolerance == pytest.approx(math.radians(5.0))
    (place,) = anchor.demands(0.0, OptimizerOptions(ends="position"))
    assert isinstance(place, Place) and place.tolerance == 0.01


def test_auto_keeps_the_full_pose_where_it_holds_and_falls_back_with_a_note():
    asked = []

    def holds(mode):
        asked.append(mode)
        return f"ran {mode}"

    assert with_ends(holds, "auto", 7) == ("ran full", "full", None)
    assert asked == ["full"]  # every result that holds with the full pose stays as it was
    result, mode, note = with_ends(holds, "auto", 5)
    assert (result, mode) == ("ran position", "position") and "5 joints" in note
    assert with_ends(holds, "full", 5) == ("ran full", "full", None)
    assert with_ends(holds, "position", 7) == ("ran position", "position", None)

    def refuses_full_pose(mode):
        if mode == "full":
            raise InputError(START, "<spec>")
        return "ran position"

    result, mode, note = with_ends(refuses_full_pose, "auto", 6)
    assert mode == "position" and note.startswith("the start cannot be held with its full")
    with pytest.raises(InputError, match="cannot be held"):
        with_ends(refuses_full_pose, "full", 6)  # --ends full refuses, as before

    def refuses_a_constraint(mode):
        raise InputError("constraint waypoint_1 (waypoint) cannot be held: too far", "<spec>")

    with pytest.raises(InputError, match="waypoint_1") as err:
        with_ends(refuses_a_constraint, "auto", 6)  # not the ends: refused as it was
    assert "full pose" not in str(err.value)
    with pytest.raises(InputError, match="--ends"):
        with_ends(holds, "half", 6)


def _spec(orientation):
    return TaskSpec.from_dict(
        {
            "format": "tacit.spec",
            "version": 1,
            "duration": 3.0,
            "start": {"position": [0.2, -0.05, 0.08], "orientation": orientation},
            "goal": {"position": [0.22, 0.05, 0.08], "orientation": orientation},
            "constraints": [],
        }
    )


def test_a_five_joint_arm_replays_the_ends_by_position():
    """so100 (5 joints) cannot take a pose turned about the approach axis and tilted at once;
    with the ends by position it replays the task, says so in the metrics, and the full pose
    is still there to ask for (and refused with the demand named)."""
    tilted = [0.3, 0.2, 0.4, 0.84]  # an attitude no 5-joint arm takes at an arbitrary place
    config = ReconstructionConfig(replay_html=False, plots=False, baselines=())
    run = reconstruct_spec(_spec(tilted), "so100", None, config)
    placement = run.metrics["placement"]
    assert placement["ends"] == "position" and "5 joints" in placement["ends_note"]
    optimized = run.metrics["optimized"]
    for end in ("start", "goal"):  # at the place, within the optimiser's 1 cm
        assert optimized[end]["position_error"] <= 0.01, end
    assert optimized["start"]["orientation_error"] > math.radians(5.0)  # not the full pose
    with pytest.raises(InputError, match=r"constraint (goal|start) \((goal|start)\) cannot"):
        reconstruct_spec(_spec(tilted), "so100", None, config, ends="full")
