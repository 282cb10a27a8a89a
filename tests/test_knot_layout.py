"""The knot layout (issue 16, item 6): fine knots only where a constraint needs them.

A 2.7 s shake at 4.65 Hz raised the knot rate of a whole 22.6 s task to 46.5 Hz (1053 knots);
``reconstruction.layout`` refines only the shake's interval and a short blend around it. These
tests check the layout's rule, the warm start's smoothing and the objective on such knots, and
solve a short fast shake in a long task end to end.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.signal import savgol_filter
from test_problem import hand_spec

from tacit.core.errors import InputError
from tacit.features.spec import TaskSpec, save_spec
from tacit.reconstruction.io import read_joint_csv
from tacit.reconstruction.layout import knot_times, refined_times
from tacit.reconstruction.problem import OptimizerOptions
from tacit.reconstruction.warm_start import smooth_joints, warm_start_windows

UP = [0.0, 0.0, 0.0, 1.0]


def shake_spec(duration: float = 30.0, t_start: float = 12.0, t_end: float = 14.0,
               frequency: float = 5.0, extra: tuple = ()) -> TaskSpec:  # fmt: skip
    """A long task: a slow reach to P, held there (waypoints before and after) while the object
    shakes along z, a slow reach on."""
    a, p, b = [0.45, -0.15, 0.25], [0.45, 0.0, 0.28], [0.45, 0.15, 0.30]
    hold = {"kind": "waypoint", "source": [], "position": p, "tolerance": 0.01}
    return TaskSpec.from_dict({
        "format": "tacit.spec", "version": 1, "duration": duration,
        "start": {"position": a, "orientation": UP}, "goal": {"position": b, "orientation": UP},
        "constraints": [
            {"id": "before", "t_start": t_start - 1.0, "t_end": t_start - 0.2, **hold},
            {"id": "shake", "kind": "shaking", "t_start": t_start, "t_end": t_end,
             "source": [], "frequency": frequency, "amplitude": 0.01, "axis": [0, 0, 1]},
            {"id": "after", "t_start": t_end + 0.2, "t_end": t_end + 1.0, **hold},
            *extra,
        ],
    })  # fmt: skip


def test_without_a_constraint_that_needs_more_the_knots_are_uniform_as_before():
    t = knot_times(hand_spec(), OptimizerOptions())
    np.testing.assert_array_equal(t, np.linspace(0.0, 6.0, 121))
    assert len(knot_times(hand_spec(), OptimizerOptions(knots=50))) == 50


def test_a_short_fast_shake_refines_only_its_interval_and_a_short_blend():
    spec = shake_spec()
    options = OptimizerOptions()
    t = knot_times(spec, options)
    uniform = knot_times(spec, OptimizerOptions(refine_knots=False))
    assert len(uniform) == 1501  # 50 Hz over the whole 30 s
    assert len(t) < 0.5 * len(uniform), len(t)  # 600 at 20 Hz, 100 in the shake, the blends
    h = np.diff(t)
    assert t[0] == 0.0 and t[-1] == 30.0 and np.all(h > 0)
    assert h.max() <= 1.0 / options.rate + 1e-12  # the replay is at least 20 Hz everywhere
    # inside the shake: uniform (the judge resamples onto the median spacing), 10 per period
    shake = np.diff(t[(t >= 12.0 - 1e-9) & (t <= 14.0 + 1e-9)])
    assert shake.max() <= 1.0 / 50.0 + 1e-12 and np.ptp(shake) < 1e-9
    # the blend: neighbouring spacings change by about knot_growth at most, within 0.15 s
    ratio = np.maximum(h[1:] / h[:-1], h[:-1] / h[1:])
    assert ratio.max() <= options.knot_growth * 1.05, ratio.max()
    reach = (1.0 / 20.0 - 1.0 / 50.0) / (options.knot_growth - 1.0)  # [s] 0.12
    far = (t[1:] < 12.0 - reach - 0.05) | (t[:-1] > 14.0 + reach + 0.05)
    assert np.ptp(h[far]) < 1e-9 and h[far].max() > 0.049  # 20 Hz away from the shake
    assert np.sum(~far) < 100 + 2 * 10  # the shake's 100 steps and a few in each blend


def test_overlapping_demands_and_a_shake_at_the_start():
    fast = {"id": "fast", "kind": "shaking", "t_start": 13.0, "t_end": 13.5, "source": [],
            "frequency": 8.0, "amplitude": 0.005, "axis": [0, 0, 1]}  # fmt: skip
    t = knot_times(shake_spec(extra=(fast,)), OptimizerOptions())
    h = np.diff(t)
    assert h.max() <= 0.05 + 1e-12
    inner = np.diff(t[(t >= 13.0) & (t <= 13.5)])
    assert inner.max() <= 1.0 / 80.0 + 1e-12  # the faster one wins where they overlap
    outer = np.diff(t[(t >= 12.0) & (t <= 12.8)])
    assert outer.max() <= 1.0 / 50.0 + 1e-12
    t = refined_times(10.0, 20.0, [(-1.0, 1.0, 50.0)], 1.25)  # clipped to [0, duration]
    assert t[0] == 0.0 and t[-1] == 10.0 and np.diff(t[t <= 1.0]).max() <= 0.02 + 1e-12
    with pytest.raises(InputError, match="knot_growth"):
        OptimizerOptions(knot_growth=1.0)


def test_the_warm_start_smoothing_is_savitzky_golay_on_any_spacing():
    rng = np.random.default_rng(0)
    # uniform knots: exactly scipy's filter ("interp" mode at the ends)
    t = np.arange(200) * 0.05
    q = rng.normal(size=(200, 7))
    np.testing.assert_allclose(
        smooth_joints(t, q, 0.37), savgol_filter(q, 7, 2, axis=0, mode="interp"), atol=1e-12
    )
    # refined knots: a quadratic is kept exactly, noise is reduced where the window holds knots
    t = refined_times(10.0, 20.0, [(4.0, 5.0, 50.0)], 1.25)
    quadratic = np.stack([0.3 * t**2 - t + 0.5, -0.1 * t**2 + 0.2], axis=1)
    np.testing.assert_allclose(smooth_joints(t, quadratic, 0.5), quadratic, atol=1e-9)
    noise = rng.normal(0.0, 0.01, quadratic.shape)
    smoothed = smooth_joints(t, quadratic + noise, 0.5)
    assert np.std(smoothed - quadratic) < 0.4 * np.std(noise)
    # the old filter, one spacing for all knots, distorts the same quadratic on these knots
    dt = float(np.median(np.diff(t)))
    old = savgol_filter(quadratic, 2 * int(0.25 / dt) + 1, 2, axis=0, mode="interp")
    assert np.abs(old - quadratic).max() > 1e-3
    # a shake limits the window near its interval only
    windows = warm_start_windows(shake_spec(), knot_times(shake_spec(), OptimizerOptions()), 0.5)
    assert windows.min() == pytest.approx(0.05) and windows.max() == 0.5


def test_the_objective_weighs_knots_by_their_spacing(robot):
    """The objective is a mean over time: the same smooth motion costs about the same on uniform
    and on refined knots (counting knots would weigh the refined interval 2.5 times)."""
    from tacit.reconstruction.problem import build_problem

    spec = shake_spec(duration=6.0, t_start=2.5, t_end=3.5)
    q_mid = np.asarray(robot.q_home, float)

    def cost(options: OptimizerOptions) -> float:
        problem = build_problem(spec, robot, options)
        t = problem.t
        q = q_mid + 0.3 * np.outer(np.sin(2 * np.pi * t / 6.0) * (t / 6.0), np.ones(7))
        return float(problem.objective_function(problem.decision_vector(q), problem.p))

    refined, uniform = cost(OptimizerOptions()), cost(OptimizerOptions(refine_knots=False))
    assert refined == pytest.approx(uniform, rel=0.02), (refined, uniform)


def test_a_short_fast_shake_in_a_long_task_is_held_on_far_fewer_knots(tmp_path):
    """End to end: a 1 s shake at 4 Hz in a 10 s task solves on less than 60 % of the uniform
    knots, every constraint held by the independent checker, the written replay at least 20 Hz
    everywhere (the knots as they are: every spacing at most 0.05 s)."""
    from tacit.cli import main

    spec = shake_spec(duration=10.0, t_start=4.0, t_end=5.0, frequency=4.0)
    save_spec(spec, tmp_path / "spec.json")
    out = tmp_path / "out"
    code = main(["reconstruct", str(tmp_path / "spec.json"), "--out", str(out), "--no-html",
                 "--no-plots"])  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())["optimized"]
    assert code == 0 and metrics["all_held"], metrics["constraints"]
    uniform = len(knot_times(spec, OptimizerOptions(refine_knots=False)))
    assert metrics["solver"]["knots"] < 0.6 * uniform, (metrics["solver"]["knots"], uniform)
    t, q, _ = read_joint_csv(out / "optimized.csv")
    assert len(t) == metrics["solver"]["knots"] == metrics["samples"]
    assert np.diff(t).max() <= 0.05 + 2e-6  # 6 decimals in the CSV
    shake = next(c for c in metrics["constraints"] if c["id"] == "shake")
    assert shake["held"] and shake["samples"] >= 40  # 10 knots per period over 4 periods
