"""CasADi inverse dynamics (robots.dynamics) against pinocchio.rnea, every registered arm."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tacit.robots.dynamics import GRAVITY, SymbolicDynamics, base_gravity, with_payload
from tacit.robots.registry import known_robots, load_robot

N_STATES = 200


def _random_states(model: pin.Model, n: int, seed: int):
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    q = rng.uniform(lo, hi, size=(n, model.nq))
    v = rng.uniform(-2.0, 2.0, size=(n, model.nv))
    a = rng.uniform(-10.0, 10.0, size=(n, model.nv))
    return q, v, a


def _reference(model: pin.Model, q, v, a, gravity) -> np.ndarray:
    model = pin.Model(model)
    model.gravity.linear = np.asarray(gravity, float)
    data = model.createData()
    return np.array([pin.rnea(model, data, *s) for s in zip(q, v, a, strict=True)])


@pytest.mark.parametrize("name", known_robots())
def test_rnea_matches_pinocchio(name):
    robot = load_robot(name)
    dyn = SymbolicDynamics(robot)
    q, v, a = _random_states(robot.model, N_STATES, seed=len(name))
    tau = dyn.evaluate(q, v, a)
    ref = _reference(robot.model, q, v, a, GRAVITY)
    err = np.abs(tau - ref).max()
    assert err < 1e-9, f"{name}: RNEA differs from pinocchio.rnea by {err:.2e} N m"
    # a non-trivial check: the efforts are of the order of the arm's limits, not zero
    assert np.abs(ref).max() > 1.0


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_payload_and_tilted_gravity_match_pinocchio(name):
    robot = load_robot(name)
    dyn = SymbolicDynamics(robot)
    q, v, a = _random_states(robot.model, N_STATES, seed=7)
    tilted = pin.SE3(pin.utils.rotate("y", 0.4) @ pin.utils.rotate("z", 1.0), np.zeros(3))
    g = base_gravity(tilted)
    assert np.allclose(np.linalg.norm(g), 9.81) and not np.allclose(g, GRAVITY)
    mass = 1.3
    tau = dyn.evaluate(q, v, a, gravity=g, payload=mass)
    loaded = with_payload(robot.model, dyn.payload_joint, dyn.payload_point, mass)
    ref = _reference(loaded, q, v, a, g)
    err = np.abs(tau - ref).max()
    assert err < 1e-9, f"{name}: RNEA with payload differs by {err:.2e} N m"
    # the payload matters: at rest it adds m g times a lever arm to the shoulder
    bare = _reference(robot.model, q, v, a, g)
    assert np.abs(ref - bare).max() > 0.5


def test_payload_sits_at_the_object_frame(robot):
    """A point mass at the object frame: its static effort is J_obj^T (m g) (virtual work)."""
    dyn = SymbolicDynamics(robot)
    q = robot.q_home[None, :]
    zero = np.zeros_like(q)
    mass = 2.0
    extra = dyn.evaluate(q, zero, zero, payload=mass) - dyn.evaluate(q, zero, zero)
    jac = robot.kinematics.evaluate(q, "object_jac")[0]  # (6, nv), world axes
    weight = mass * np.asarray(GRAVITY)  # the force gravity puts on the payload
    expected = -jac[:3].T @ weight  # the joints must push back
    assert np.allclose(extra[0], expected, atol=1e-9)


def test_effort_limits_come_from_the_urdf(robot):
    dyn = SymbolicDynamics(robot)
    # the Panda's URDF: 87 N m on the first four joints, 12 N m on the wrist
    assert np.allclose(dyn.effort_limit, [87, 87, 87, 87, 12, 12, 12])
