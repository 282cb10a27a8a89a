"""The IK trial of ``--base auto`` judges its candidates as the optimiser will: the arm's
collision spheres along the trial's path against the plane the base stands on (and the scene's
obstacles), with the rows' margins, and the places reached well inside their tolerances.

A base from which the trial's arm passes through the plane it stands on is not chosen while a
clear one is tried; where the plane is only a guess (no surface known), it is lowered under the
arm; a base from which a place is reached only at the edge of its tolerance (a joint at its
limit) is tried after one that reaches it inside the optimiser's aim. The two built-in tasks
whose chosen bases could not be held before, turn_knob's goal and wipe_tilted's contact, are
held and clear of the plane from the bases chosen now.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tasks import approved_spec
from test_problem import hand_spec

from tacit.features.constraints.base import JudgeConfig
from tacit.reconstruction.collision.rows import CollisionSettings
from tacit.reconstruction.placement import PlacementConfig, base_pose, keys_of
from tacit.reconstruction.placement.attitude import Key
from tacit.reconstruction.placement.clearance import TrialWorld
from tacit.reconstruction.placement.trial import try_by_ik
from tacit.reconstruction.problem import OptimizerOptions, knot_times
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct
from tacit.reconstruction.warm_start import anchor_path
from tacit.robots.ik import HoldIK

FAST = PlacementConfig(branches=1)  # one start configuration per trial: the test's time
HIGH = np.array([0.0, 0.0, 0.06, 0.0])  # stands 4 cm above the slide's reference points
LOW = np.array([0.0, 0.0, -0.05, 0.0])  # stands under the table the hand slides on


@pytest.fixture(scope="module")
def hand(robot):
    """The hand task (a slide on the table z = 0, its reference point 2 cm above it): its spec,
    the keys the trial follows (no demo: the anchor path) and the world the trial is judged in
    (no scene: the plane each candidate stands on)."""
    spec = hand_spec()
    options = OptimizerOptions()
    guide = anchor_path(spec, knot_times(spec, options))
    keys = keys_of(spec, robot, guide, options, JudgeConfig(), FAST)
    return spec, keys, TrialWorld.of(robot, spec, None, CollisionSettings())


def test_a_base_whose_trial_passes_through_its_plane_is_not_chosen(robot, hand):
    spec, keys, world = hand
    # without the world the first candidate that follows the path is chosen: HIGH
    blind, _, tried, _ = try_by_ik(robot, keys, [HIGH, LOW], FAST, 0)
    np.testing.assert_allclose(blind, HIGH)
    assert tried == 1
    chosen, trial, tried, _ = try_by_ik(robot, keys, [HIGH, LOW], FAST, 0, world)
    np.testing.assert_allclose(chosen, LOW)
    assert tried == 2 and trial.follows and trial.good
    assert trial.clearance.depth <= 0.0  # every sphere at least its margin from the plane
    high = world.measure(robot.placed(base=base_pose(*HIGH)), [k.t for k in keys],
                         _path_from(robot, HIGH, keys))  # fmt: skip
    assert high.depth > 0.03 and high.obstacle == "base-support"  # [m] the fingers, 4 cm in
    assert high.link in ("panda_leftfinger", "panda_rightfinger", "panda_hand")


def _path_from(robot, candidate, keys):
    _, trial, _, _ = try_by_ik(robot, keys, [candidate], FAST, 0)
    return trial.q_path


def test_a_guessed_level_is_lowered_under_the_trial_arm(robot, hand):
    _, keys, world = hand

    def lower(candidate, by):
        out = np.array(candidate, float)
        out[2] -= by
        return out if out[2] >= -0.3 else None

    chosen, trial, _, _ = try_by_ik(robot, keys, [HIGH], FAST, 0, world, lower)
    assert trial.good and trial.clearance.depth <= 0.0
    # lowered by what the fingers needed (4 cm into the plane and its 1 cm margin), not more
    # than that and a few steps of 5 mm
    assert HIGH[2] - 0.09 <= chosen[2] <= HIGH[2] - 0.05
    np.testing.assert_allclose(chosen[[0, 1, 3]], HIGH[[0, 1, 3]])
    # where the rule forbids lowering, the candidate stays and is not good
    _, stuck, _, _ = try_by_ik(robot, keys, [HIGH], FAST, 0, world, lambda c, by: None)
    assert not stuck.good and stuck.clearance.depth > 0.03


def test_the_shortfall_of_a_pose_is_its_share_of_the_tolerance(robot):
    ik = HoldIK(robot, 0.01, math.radians(5.0), np.random.default_rng(0))
    q = robot.q_home
    ee = robot.ee_placements(q[None])[0]  # ee2world (4, 4) at home
    exact = Key(0.0, ee, "pose", math.radians(5.0), "goal")
    assert ik.shortfall(exact, q) < 1e-6
    off = np.array(ee)
    off[:3, 3] += [0.004, 0.0, 0.003]  # 5 mm: half the position tolerance
    assert ik.shortfall(Key(0.0, off, "pose", math.radians(5.0), "goal"), q) == pytest.approx(
        0.5, abs=1e-6
    )
    turned = np.array(ee)
    turned[:3, :3] = Rotation.from_rotvec([0.0, 0.0, math.radians(4.0)]).as_matrix() @ ee[:3, :3]
    share = ik.shortfall(Key(0.0, turned, "pose", math.radians(5.0), "goal"), q)
    assert share == pytest.approx(0.8, abs=1e-6)  # 4 deg of the 5 deg it may miss by
    free = Key(0.0, turned, "toward", math.pi, "the demonstrated path", place=False)
    assert ik.shortfall(free, q) < 1e-6  # the orientation does not count there


def _task(task: str):
    return approved_spec(task)


@pytest.mark.parametrize("task", ["turn_knob", "wipe_tilted"])
def test_tasks_refused_from_the_bases_chosen_before_are_held_and_clear(robot, task):
    """turn_knob's goal was reached by the trial only at the edge of its tolerance (its wrist at
    its limits) and the optimiser missed it by 1.1 mm; wipe_tilted's hand passed 1.5 cm through
    the level of its lowest point (the table is tilted: no surface to stand on) and its contact
    could not be held clear of it. Both as benchmarks/export.py runs them (a 1 kg payload)."""
    demo, spec, surfaces = _task(task)
    config = ReconstructionConfig(
        optimizer=OptimizerOptions(payload=1.0), replay_html=False, plots=False, baselines=(),
        placement=PlacementConfig(), show_progress=False,
    )  # fmt: skip
    run = reconstruct(spec, robot, demo, config, surfaces=surfaces)
    optimized = run.metrics["optimized"]
    assert optimized["all_held"], optimized["missed"]
    assert optimized["collisions"]["samples"] == 0, optimized["collisions"]
    assert optimized["collisions"]["min_clearance"] >= 0.005  # [m] the judge's, of every link
    placement = run.metrics["placement"]
    assert placement["trial_clear"] and placement["trial_edge"] <= OptimizerOptions().margin
