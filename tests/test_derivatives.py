"""The derivatives IPOPT is handed, the lifted pose rows' part built knot by knot
(``reconstruction.derivatives``), equal CasADi's own derivatives of the same NLP: for a fixed
base and a grasp off the hand's axis, and for a base the optimiser places (its variables
enter every knot's kinematics)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from test_problem import hand_demo, hand_spec

from tacit.features.constraints.base import JudgeConfig
from tacit.reconstruction.placement import plan_base
from tacit.reconstruction.problem import OptimizerOptions, build_problem, knot_times
from tacit.reconstruction.reference import smoothed_reference

KNOTS = 50  # [1] a coarse layout of the 6 s task: the exact derivatives are what the tests cost


def exact_derivatives(problem):
    """CasADi's Jacobian of the rows and upper-triangular Hessian of the Lagrangian of the
    problem's own objective and rows (its MX functions, expanded)."""
    nx, n_p = len(problem.x_lb), len(problem.p)
    x, p = ca.SX.sym("x", nx), ca.SX.sym("p", n_p)
    f = problem.objective_function.expand()(x, p)
    g = problem.rows_function.expand()(x, p)
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
    jac = ca.Function("J", [x, p], [ca.jacobian(g, x)])
    hess = ca.Function(
        "H", [x, p, sigma, lam], [ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), x)[0])]
    )
    return jac, hess


def compare(problem, seed=0):
    rng = np.random.default_rng(seed)
    x = problem.initial_guess(
        np.zeros((problem.knots, problem.nq)) + rng.normal(0, 0.3, problem.nq)
    )
    x = x + rng.normal(0, 0.01, x.shape)  # off the kinematics: the pose rows not at zero
    lam = rng.normal(0, 1.0, len(problem.g_lb))
    jac_g = problem.solver.get_function("nlp_jac_g")
    hess_lag = problem.solver.get_function("nlp_hess_l")
    jac, hess = exact_derivatives(problem)
    ours_j = np.asarray(ca.densify(jac_g(x, problem.p)[1]))
    exact_j = np.asarray(ca.densify(jac(x, problem.p)))
    ours_h = np.asarray(ca.densify(hess_lag(x, problem.p, 0.7, lam)))
    exact_h = np.asarray(ca.densify(hess(x, problem.p, 0.7, lam)))
    assert ours_j.shape == exact_j.shape and ours_h.shape == exact_h.shape
    np.testing.assert_allclose(ours_j, exact_j, rtol=0, atol=1e-9 * np.abs(exact_j).max())
    np.testing.assert_allclose(ours_h, exact_h, rtol=0, atol=1e-9 * np.abs(exact_h).max())
    return exact_h


def test_fixed_base_and_an_offset_grasp(robot):
    base = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, 0.4), np.array([0.1, -0.2, 0.05]))
    grasp = robot.grasp * pin.SE3(
        pin.utils.rpyToMatrix(0.2, -0.1, 0.3), np.array([0.02, 0.0, 0.05])
    )
    placed = robot.placed(base=base, grasp=grasp)
    problem = build_problem(
        hand_spec(), placed, OptimizerOptions(), smoothed_reference(hand_demo())
    )
    assert problem.n_lifted == 12 * problem.knots
    hess = compare(problem)
    # the kinematics' part is there (joint-joint entries of the knots), not only the objective's
    q = slice(0, problem.knots * problem.nq)
    assert np.count_nonzero(hess[q, q]) > 20 * problem.knots


def test_a_base_the_optimiser_places(robot):
    spec, reference = hand_spec(), smoothed_reference(hand_demo())
    options = OptimizerOptions(knots=KNOTS)
    plan = plan_base(spec, robot, reference, None, options, JudgeConfig())
    problem = build_problem(spec, robot, options, reference, base=plan)
    nb = problem.placement.size
    assert nb == 4
    hess = compare(problem, seed=1)
    base = slice(len(problem.x_lb) - nb, len(problem.x_lb))
    assert np.count_nonzero(hess[: problem.knots * problem.nq, base]) > 0  # joints x base
    assert np.count_nonzero(hess[base, base]) > 0  # summed over the knots


def test_without_lifted_poses_casadi_builds_them_all(robot):
    problem = build_problem(
        hand_spec(),
        robot,
        OptimizerOptions(poses="none", knots=KNOTS),
        smoothed_reference(hand_demo()),
    )
    assert problem.n_lifted == 0
    compare(problem, seed=2)


@pytest.mark.parametrize("poses", ["lifted", "none"])
def test_effort_rows(robot, poses):
    """The joint-effort rows (one knot's inverse dynamics of its joints and finite-difference
    velocities and accelerations, with their offsets) differentiated on one knot, with or
    without the pose rows; at a few knots, the first and the last among them."""
    from tacit.reconstruction.effort import EffortRows

    rng = np.random.default_rng(4)
    options = OptimizerOptions(poses=poses, payload=0.5, knots=KNOTS)
    knots = np.array([0, 1, 30, 31, 32, len(knot_times(hand_spec(), options)) - 1])
    rows = EffortRows(knots, rng.normal(0, 0.1, (6, 7)), rng.normal(0, 0.5, (6, 7)))
    problem = build_problem(
        hand_spec(), robot, options, smoothed_reference(hand_demo()), effort=rows
    )
    hess = compare(problem, seed=3)
    # the inverse dynamics couple a knot's joints with its neighbours' (the differences)
    nq = problem.nq
    assert np.count_nonzero(hess[nq * 30 : nq * 31, nq * 31 : nq * 32]) > 0
