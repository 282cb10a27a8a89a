"""What a chosen base (``--base auto``) stands on when the scene is unknown, or tilted.

Without a scene or a surface contact, the base stands level with the demonstration's lowest
point, where the object rests on or passes over what it touches, or lower where the arm holding
the task reaches below it (the fingers around a glass's top reach below its tag): a base at the
shoulder-level guess stood inside the table the glass rests on. On a tilted table the base
stands no lower than the table lies under the task. The command says where the base stands and
on what, in one line.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_placement import elsewhere  # noqa: F401 (the moved carry_glass, a module fixture)

from tacit.features.constraints.base import JudgeConfig
from tacit.reconstruction.placement import PlacementConfig, plan_base, support_of
from tacit.reconstruction.problem import OptimizerOptions
from tacit.reconstruction.reference import demo_in_spec_time, smoothed_reference


def test_without_a_surface_the_base_stands_level_with_the_lowest_point(elsewhere):  # noqa: F811
    _, spec, _ = elsewhere
    points = np.array([[0.4, 0.0, 0.30], [0.5, 0.1, 0.05], [0.6, 0.0, 0.20]])
    bare = replace(spec, constraints=())
    support = support_of(bare, None, points, PlacementConfig(), level=True)
    assert support is not None and "lowest point" in support.what
    np.testing.assert_allclose(support.height(np.array([3.0, -2.0]), np.zeros(2)), 0.05)
    assert support_of(bare, None, points, PlacementConfig()) is None


def test_a_tilted_table_keeps_the_base_no_lower_than_under_the_task(elsewhere):  # noqa: F811
    _, spec, _ = elsewhere
    bare = replace(spec, constraints=())
    tilt = math.radians(10.0)  # the table falls away along +x
    table = {"id": "tilted", "normal": [math.sin(tilt), 0.0, math.cos(tilt)],
             "point": [0.5, 0.0, 0.0]}  # fmt: skip
    points = np.array([[0.4, 0.0, 0.10], [0.6, 0.1, 0.12]])
    support = support_of(bare, [table], points, PlacementConfig())
    lowest_under_task = -math.tan(tilt) * 0.1  # [m] the plane's height at x = 0.6
    assert support.floor == pytest.approx(lowest_under_task, abs=1e-9)
    far = float(support.height(np.array([1.5]), np.array([0.0]))[0])
    assert far == pytest.approx(lowest_under_task, abs=1e-9)  # not the plane's -0.176 m there
    near = float(support.height(np.array([0.45]), np.array([0.0]))[0])
    assert near == pytest.approx(math.tan(tilt) * 0.05, abs=1e-9)  # on the plane itself


def test_the_moved_glass_without_a_scene_stands_on_the_table_level(robot, elsewhere):  # noqa: F811
    demo, spec, surfaces = elsewhere
    reference = smoothed_reference(demo_in_spec_time(demo))
    plan = plan_base(spec, robot, reference, None, OptimizerOptions(), JudgeConfig())
    table = next(s for s in surfaces if s["id"] == "table")["point"][2]  # [m] the glass's table
    lowest = float(np.nanmin(reference.position[:, 2]))
    # at most the glass's lowest point (its tag, on top of it), lowered under the fingers that
    # hold the glass below the tag (a few cm), and over the table, not inside it
    assert lowest - 0.05 <= plan.guess[2] <= lowest + 1e-9
    assert table - 1e-9 <= plan.guess[2] <= table + 0.15
    assert plan.trial_clearance.clear  # the trial's arm at least its margin above that level
    line = plan.summary()
    assert line.startswith("base at x ") and "the demonstration's lowest point" in line
    assert f"z {plan.guess[2]:.3f} m" in line
