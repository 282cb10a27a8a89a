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


@pytest.mark.parametrize("n", [2, 3, 5, 6, 7, 41, 320, 1600])
def test_the_spline_is_scipys_make_interp_spline(n):
    """The NumPy spline is SciPy's interpolating B-spline with the rest conditions, to rounding,
    on irregular knots (below and above the size where the solve turns banded)."""
    from scipy.interpolate import make_interp_spline

    rng = np.random.default_rng(n)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.001, 0.2, n - 1)])
    q = np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)
    k = 3 if n < 6 else 5
    rest = [(nu, np.zeros(3)) for nu in range(1, (k + 1) // 2)]
    reference = make_interp_spline(t, q, k=k, bc_type=(rest, rest))
    spline = KnotSpline.through(t, q).spline
    x = np.r_[t, rng.uniform(t[0], t[-1], 400)]
    for nu in range(4):
        expected = reference(x, nu=nu)
        scale = max(1.0, np.abs(expected).max())
        assert np.abs(spline(x, nu) - expected).max() <= 1e-11 * scale, nu
