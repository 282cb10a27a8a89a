"""The warm start of a shake (issue 16, item 6): the shake goes into the joints through the arm's
Jacobian, weighed by the joints' acceleration limits and scaled to a share of them, instead of
into the path that IK follows.

IK of the smoothed demonstration plus the shake's sinusoid drove shake_bottle's shoulder, elbow
and wrist to 1.4 to 3.3 times their acceleration limits (seeds 0 to 2); the warm start now adds
the shake to the smoothed joints by a weighted least-squares step
(``robots.ik.object_shift_joints``) scaled so that its own accelerations stay within
``warm_start_shift_share`` (80 %) of every limit.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.features.compile import compile_features
from tacit.features.config import DetectionConfig
from tacit.features.constraints.base import inside
from tacit.features.constraints.shaking import shaking_figures
from tacit.features.truth import label, labels_document
from tacit.perception.synthetic import RELEVANT, simulate
from tacit.reconstruction.problem import OptimizerOptions, build_problem, joint_limits
from tacit.reconstruction.reconstruct import (
    ReconstructionConfig,
    demo_in_spec_time,
    smoothed_reference,
)
from tacit.reconstruction.warm_start import second_differences, warm_start
from tacit.robots.ik import object_shift_joints


def shake_bottle(seed: int = 0):
    """shake_bottle's demonstration and the spec of its approved ground truth (as the
    reconstruction benchmark builds it)."""
    sim = simulate("shake_bottle", seed=seed, rate=60.0, noise="default")
    config = DetectionConfig()
    labels = label(sim.clean, sim.surfaces, sim.segments, config)
    for f in labels:
        f["approved"] = f["kind"] in RELEVANT["shake_bottle"]
    spec, _ = compile_features(labels_document(labels, sim.surfaces, config), sim.demo)
    return sim.demo, spec


def test_the_shift_moves_the_object_and_keeps_its_orientation(robot):
    rng = np.random.default_rng(3)
    q = np.asarray(robot.q_home, float) + rng.normal(0.0, 0.2, (4, robot.nq))
    shift = np.array([[0.0, 0.0, 0.002], [0.001, -0.001, 0.0], [0.0, 0.0, 0.0], [0.0, 0.002, 0.0]])
    a_max = joint_limits(robot, OptimizerOptions())[3]
    dq = object_shift_joints(robot, q, shift, weight=1.0 / a_max**2)
    assert np.all(dq[2] == 0.0)  # no shift, no motion
    before, after = robot.object_placements(q), robot.object_placements(q + dq)
    moved = after[:, :3, 3] - before[:, :3, 3]
    np.testing.assert_allclose(moved, shift, atol=5e-5)  # [m] first order: 2 mm within 50 um
    turn = Rotation.from_matrix(after[:, :3, :3] @ before[:, :3, :3].transpose(0, 2, 1))
    assert turn.magnitude().max() < 1e-3  # [rad]
    # the weighted solution is the one of least weighted norm, not above the unweighted one's
    w = 1.0 / a_max**2
    plain = object_shift_joints(robot, q, shift)
    plain_moved = robot.object_placements(q + plain)[:, :3, 3] - before[:, :3, 3]
    np.testing.assert_allclose(plain_moved, shift, atol=5e-5)
    # (to 0.1 %: both are damped)
    assert np.all((dq**2 * w).sum(axis=1) <= (plain**2 * w).sum(axis=1) * 1.001)
    # a joint weighed 100 times more moves less (one redundant joint: not 100 times less)
    heavy = w.copy()
    heavy[1] *= 100.0
    light = np.abs(dq[:, 1]).max()
    assert np.abs(object_shift_joints(robot, q, shift, weight=heavy)[:, 1]).max() < 0.8 * light


def test_the_shake_bottle_warm_start_shakes_within_the_acceleration_limits(robot):
    """The warm start's joint accelerations stay within 1.5 times the limits (the shake's own
    share within 80 %, the smooth path's on top: 1.34 on seed 0; IK of the shifted path reached
    3.3), and along the shake's axis it oscillates at the spec's frequency with part of its
    amplitude (0.46 of it on seed 0; the smoothed path alone keeps 0.22)."""
    demo, spec = shake_bottle(0)
    shake = next(c for c in spec.constraints if c.kind == "shaking")
    reference = smoothed_reference(demo_in_spec_time(demo))
    config = ReconstructionConfig()
    problem = build_problem(spec, robot, config.optimizer, reference)
    q = warm_start(problem, spec, robot, reference, config)
    a_max = joint_limits(robot, config.optimizer)[3]
    ratio = np.abs(second_differences(problem.t, q)).max(axis=0) / a_max
    assert ratio.max() <= 1.5, np.round(ratio, 2)
    within = inside(problem.t, shake.t_start, shake.t_end)
    along = robot.object_placements(q)[within, :3, 3] @ np.asarray(shake.axis)
    frequency, amplitude = shaking_figures(problem.t[within], along)
    assert frequency == pytest.approx(shake.frequency, rel=0.02)
    assert 0.35 * shake.amplitude <= amplitude <= shake.amplitude, amplitude / shake.amplitude


def test_second_differences_are_the_accelerations_on_any_spacing():
    t = np.array([0.0, 0.1, 0.3, 0.4, 0.7])
    q = np.stack([t**2, 3.0 * t - 1.0], axis=1)  # [rad] constant acceleration 2, then 0
    np.testing.assert_allclose(second_differences(t, q), [[2.0, 0.0]] * 3, atol=1e-12)
