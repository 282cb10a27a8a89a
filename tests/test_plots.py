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


def test_plots_leave_matplotlib_as_the_caller_set_it(robot, tmp_path):
    """No backend switched, no pyplot figure left open (a notebook's own plots unaffected)."""
    import matplotlib
    import matplotlib.pyplot as plt

    before = matplotlib.get_backend()
    matplotlib.use("svg")
    try:
        t = np.linspace(0.0, 1.0, 21)
        q = robot.q_home + np.sin(t)[:, None] * np.array([0.3, 0.1, 0, 0.2, 0, 0, 0])
        entry = [{"id": "w", "kind": "waypoint", "error": 0.01, "unit": "m", "held": True,
                  "tolerance": 0.02}]  # fmt: skip
        metrics = {"optimized": {"constraints": entry}}
        plots.plot_reconstruction(tmp_path, robot, {"optimized": (t, q)}, metrics=metrics)
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == []
    finally:
        matplotlib.use(before)


def test_every_label_lies_inside_the_figure(robot, tmp_path, monkeypatch):
    """The margins hold the labels also for tiny speeds (an offset text) and for nine measures
    over twelve decades (rotated labels, long names)."""
    figures = []
    save = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path: (figures.append(fig), save(fig, path))[1])
    t = np.linspace(0.0, 2.0, 41)
    q = robot.q_home + 1e-5 * np.sin(np.pi * t)[:, None] * np.array([1.0, 0, 0, 0, 0, 0, 0])
    entries = [
        {"id": f"a_rather_long_constraint_name_{i}", "kind": "waypoint", "error": 10.0 ** (i - 6),
         "unit": "m", "held": i % 2 == 0, "tolerance": 0.01}
        for i in range(9)
    ]  # fmt: skip
    metrics = {"optimized": {"constraints": entries}, "cloned": {"constraints": entries}}
    replays = {"optimized": (t, q), "cloned": (t, q[::-1])}
    written = plots.plot_reconstruction(tmp_path, robot, replays, metrics=metrics)
    assert [p.name for p in written] == ["speed.png", "errors.png"] and len(figures) == 2
    for fig, path in zip(figures, written, strict=True):
        box = fig.get_tightbbox(fig.canvas.get_renderer())  # [in], every artist drawn
        width, height = fig.get_size_inches()
        assert box.x0 >= 0 and box.y0 >= 0, (path.name, box)
        assert box.x1 <= width and box.y1 <= height, (path.name, box, width, height)
        # and the labels do not leave more than the layout's padding free either
        assert box.x0 < 0.3 and box.y0 < 0.3 and box.y1 > height - 0.3, (path.name, box)
    errors = figures[1].axes[0]
    labels = [x.get_text() for x in errors.get_yticklabels()]
    assert "10\u207b\u2076" in labels and "10\u2070" in labels, labels
