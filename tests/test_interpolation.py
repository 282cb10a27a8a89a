"""The one interpolation through a replay's knots (reconstruction.interpolation)."""

from __future__ import annotations

import numpy as np
import pytest

from tacit.reconstruction.interpolation import KnotSpline


def test_through_every_knot_from_rest_to_rest():
    rng = np.random.default_rng(0)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.03, 0.07, 40)])
    q = np.cumsum(rng.normal(0, 0.01, (41, 7)), axis=0)
    spline = KnotSpline.through(t, q)
    at = spline.at(t)
    assert np.allclose(at.q, q, atol=1e-12)
    for d in (at.qd, at.qdd):
        assert np.allclose(d[[0, -1]], 0.0, atol=1e-9)
    dense = spline.sample(1000.0)
    assert dense.t[0] == t[0] and dense.t[-1] == t[-1]
    assert np.allclose(np.diff(dense.t)[:-1], 1e-3)
    # acceleration is continuous: at 1 kHz it changes by no more than jerk * dt
    step = np.abs(np.diff(dense.qdd, axis=0))
    assert np.all(step <= np.abs(dense.qddd).max(axis=0) * 1e-3 * 1.01 + 1e-12)


def test_derivatives_agree_with_finite_differences():
    t = np.linspace(0.0, 2.0, 41)
    tau = t / 2.0
    q = np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, [1.0, -2.0])  # minimum jerk, at rest
    dense = KnotSpline.through(t, q).sample(2000.0)
    inner = (dense.t > 0.05) & (dense.t < 1.95)
    truth = 60 * (dense.t / 2) - 180 * (dense.t / 2) ** 2 + 120 * (dense.t / 2) ** 3  # s''
    assert np.allclose(dense.qdd[:, 0], truth / 4.0, atol=2e-3)
    fd = np.gradient(dense.q, dense.t, axis=0)
    assert np.allclose(dense.qd[inner], fd[inner], atol=1e-5)
    fd2 = np.gradient(dense.qd, dense.t, axis=0)
    assert np.allclose(dense.qdd[inner], fd2[inner], atol=1e-4)


def test_few_knots_and_bad_times():
    spline = KnotSpline.through([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]])
    assert np.allclose(spline.at(np.array([0.0, 1.0, 2.0])).q.ravel(), [0, 1, 0])
    with pytest.raises(ValueError):
        KnotSpline.through([0.0, 0.0, 1.0], np.zeros((3, 1)))
