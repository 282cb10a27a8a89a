"""Reconstruction plots: the object speed from forward kinematics, and the PNGs themselves."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from tacit.reconstruction import plots


def test_object_speed_of_a_turn_about_the_base_axis(robot):
    # only joint 1 (a vertical axis through the base) turns, at 0.5 rad/s: the object runs on a
    # circle about z, so its speed is 0.5 * its distance to the axis at every sample
    rate = 0.5  # [rad/s]
    rng = np.random.default_rng(11)
    t = np.cumsum(rng.uniform(0.03, 0.06, 60))  # irregular sampling
    q = np.tile(robot.q_home, (len(t), 1))
    q[:, 0] += rate * (t - t[0])
    speed = plots.object_speed(robot, t, q)
    radius = np.linalg.norm(robot.object_placements(q)[:, :2, 3], axis=1)
    np.testing.assert_allclose(speed, rate * radius, rtol=2e-3)
    # with the base turned and moved the speed is the same (FK in the world, base applied)
    import pinocchio as pin

    base = pin.SE3(pin.utils.rotate("x", 0.4), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(plots.object_speed(robot.placed(base=base), t, q), speed, rtol=1e-9)


def test_plot_reconstruction_writes_the_pngs_beside_metrics(robot, tmp_path):
    t = np.linspace(0.0, 2.0, 41)
    q = robot.q_home + np.sin(np.pi * t)[:, None] * np.array([0.3, 0.1, 0, 0.2, 0, 0, 0])
    spec = {"constraints": [
        {"id": "slow", "kind": "speed_limit", "t_start": 0.5, "t_end": 1.5, "max_speed": 0.1},
        {"id": "wp", "kind": "waypoint", "t_start": 1.0, "t_end": 1.2,
         "position": [0.4, 0.0, 0.2], "tolerance": 0.01},
    ]}  # fmt: skip
    entry = [
        {"id": "slow", "kind": "speed_limit", "error": 0.0, "unit": "m/s", "held": True},
        {"id": "wp", "kind": "waypoint", "error": 0.03, "unit": "m", "held": False},
    ]
    metrics = {"optimized": {"constraints": entry}, "cloned": {"constraints": list(entry)}}
    replays = {"optimized": (t, q), "cloned": (t, q[::-1])}
    written = plots.plot_reconstruction(tmp_path, robot, replays, spec=spec, metrics=metrics)
    assert [p.name for p in written] == ["speed.png", "errors.png"]
    cfg = plots.PlotConfig()
    for path in written:
        image = np.asarray(Image.open(path).convert("RGB"))
        assert image.shape[1] >= cfg.width * cfg.dpi - 1 and image.shape[0] >= cfg.height * cfg.dpi
        # the optimised curve or bars are drawn in their colour
        blue = np.all(np.abs(image.astype(int) - [0x1A, 0x33, 0xCC]) < 40, axis=2)
        assert blue.sum() > 200, path.name
    # the tolerance of each constraint, in the unit of its error
    assert plots.constraint_tolerance(entry[0], spec["constraints"][0], cfg) == pytest.approx(0.005)
    assert plots.constraint_tolerance(entry[1], spec["constraints"][1], cfg) == pytest.approx(0.01)
    # a tolerance the spec leaves out (or null) is the checker's, which decides "held"
    steady = {"id": "s", "kind": "constant_speed", "speed": 0.1, "tolerance": None}
    assert plots.constraint_tolerance(steady, steady, cfg) == cfg.metrics.constant_speed_tolerance
    # no metrics, no error plot
    only = plots.plot_reconstruction(tmp_path / "b", robot, {"optimized": (t, q)})
    assert [p.name for p in only] == ["speed.png"]
