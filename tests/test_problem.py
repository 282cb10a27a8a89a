"""The trajectory optimiser on a small hand-made task, judged by the independent checker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.features.spec import TaskSpec
from tacit.reconstruction.metrics import Checker
from tacit.reconstruction.problem import OptimizerOptions, build_problem, knot_times
from tacit.reconstruction.solve import solve

UP = [0.0, 0.0, 0.0, 1.0]  # object upright: the top grasp points the Panda's hand down
A = [0.45, -0.15, 0.25]  # start
W = [0.50, 0.00, 0.15]  # waypoint, dwell 2-3 s
C = [0.50, 0.02, 0.02]  # touch down on the table (z = 0), reference point 2 cm above it
D = [0.50, 0.18, 0.02]  # end of the slide


def hand_spec(waypoint=W, extra=()) -> TaskSpec:
    """6 s: reach a waypoint, hold it 1 s, go down, slide 16 cm on the table below 0.12 m/s,
    upright from 2 s on."""
    path = [[3.8 + 0.1 * k, D[0], C[1] + (D[1] - C[1]) * k / 16, 0.02] for k in range(17)]
    doc = {
        "format": "tacit.spec",
        "version": 1,
        "duration": 6.0,
        "start": {"position": A, "orientation": UP},
        "goal": {"position": D, "orientation": UP},
        "constraints": [
            {"id": "wp", "kind": "waypoint", "t_start": 2.0, "t_end": 3.0, "source": [],
             "position": list(waypoint), "tolerance": 0.01},
            {"id": "table", "kind": "surface_contact", "t_start": 3.8, "t_end": 5.4,
             "source": [], "plane": {"normal": [0, 0, 1], "point": [0.5, 0, 0]},
             "offset": 0.02, "path": path},
            {"id": "slow", "kind": "speed_limit", "t_start": 3.8, "t_end": 5.4, "source": [],
             "max_speed": 0.12},
            {"id": "upright", "kind": "orientation_hold", "t_start": 2.0, "t_end": 6.0,
             "source": [], "orientation": UP, "tolerance": math.radians(5)},
            *extra,
        ],
    }  # fmt: skip
    return TaskSpec.from_dict(doc)


def hand_demo(seed: int = 0, rate: float = 30.0) -> Trajectory:
    """The demonstration of ``hand_spec``: smooth reaches, a constant-speed slide, 2 mm noise."""
    t = np.arange(0.0, 6.0 + 1e-9, 1.0 / rate)
    keys = [(0.0, A), (0.8, A), (2.0, W), (3.0, W), (3.8, C), (5.4, D), (6.0, D)]
    kt = np.array([k[0] for k in keys])
    kp = np.array([k[1] for k in keys], float)
    seg = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
    f = (t - kt[seg]) / (kt[seg + 1] - kt[seg])
    smooth = f * f * (3.0 - 2.0 * f)
    f = np.where(seg == 4, f, smooth)  # the slide at constant speed
    position = kp[seg] + (kp[seg + 1] - kp[seg]) * f[:, None]
    rng = np.random.default_rng(seed)
    position = position + rng.normal(0.0, 0.002, position.shape)
    return Trajectory(t, position, np.tile(UP, (len(t), 1)), source="hand demo")


@pytest.fixture(scope="module")
def solved(robot):
    from tacit.reconstruction.cloning import clone
    from tacit.reconstruction.reference import smoothed_reference

    spec = hand_spec()
    reference = smoothed_reference(hand_demo())
    problem = build_problem(spec, robot, OptimizerOptions(), reference)
    warm = clone(robot, Trajectory(problem.t, *reference.sample(problem.t)))
    result = solve(problem, warm.q, show_progress=False)
    return spec, problem, result


def test_knot_times_rate_knots_and_shaking():
    spec = hand_spec()
    t = knot_times(spec, OptimizerOptions(rate=20.0))
    assert len(t) == 121 and t[0] == 0.0 and t[-1] == pytest.approx(6.0, abs=1e-12)
    np.testing.assert_allclose(np.diff(t), 0.05, atol=1e-12)
    assert len(knot_times(spec, OptimizerOptions(knots=50))) == 50
    shake = {"id": "sh", "kind": "shaking", "t_start": 1.0, "t_end": 2.0, "source": [],
             "frequency": 4.0, "amplitude": 0.02, "axis": [0, 0, 1]}  # fmt: skip
    t = knot_times(hand_spec(extra=[shake]), OptimizerOptions(rate=20.0))
    inside_shake = np.diff(t[(t >= 1.0 - 1e-9) & (t <= 2.0 + 1e-9)])
    assert inside_shake.max() <= 1.0 / 40.0 + 1e-12  # 10 knots per 4 Hz period, there only
    assert np.diff(t).max() <= 0.05 + 1e-12 and np.diff(t)[-1] > 0.049


def test_options_validated():
    with pytest.raises(InputError, match="knots"):
        OptimizerOptions(knots=2)
    with pytest.raises(InputError, match="rate"):
        OptimizerOptions(rate=0.0)


def test_solution_holds_every_constraint_by_the_independent_checker(solved, robot):
    spec, problem, result = solved
    assert result.success, result.status
    assert result.phases == 1 and result.max_slack <= 1e-3
    assert result.q.shape == (problem.knots, robot.nq) and result.t.shape == (problem.knots,)
    figures = Checker(robot, spec).evaluate(result.t, result.q, result.solve_time)
    by_id = {c["id"]: c for c in figures["constraints"]}
    assert by_id["wp"]["waypoint_error"] <= 0.01 + 1e-6, by_id["wp"]
    assert by_id["table"]["surface_distance_error"] <= 0.002 + 1e-6, by_id["table"]
    assert by_id["table"]["path_error"] <= 0.01 + 1e-6, by_id["table"]
    assert by_id["slow"]["peak_speed"] <= 0.12 * 1.05, by_id["slow"]
    assert by_id["upright"]["max_angle"] <= math.radians(5) + 1e-6, by_id["upright"]
    assert figures["all_held"], figures
    assert figures["joint_limits"]["violations"] == 0
    assert figures["velocity_limits"]["violations"] == 0
    assert figures["start"]["position_error"] <= 0.01 and figures["goal"]["position_error"] <= 0.01


def test_optimiser_checks_agree_with_pinocchio(solved, robot):
    """The optimiser's own verdict (the kinds' judges on its CasADi kinematics at the knots) and
    the Pinocchio checker measure the same numbers."""
    spec, problem, result = solved
    own = {(v.id, m.what): m.value for v in problem.verdicts(result.x) for m in v.verdict.measures}
    figures = Checker(robot, spec).evaluate(result.t, result.q)
    by_id = {c["id"]: c for c in figures["constraints"]}
    assert own[("wp", "position error")] == pytest.approx(by_id["wp"]["waypoint_error"], abs=1e-9)
    assert own[("table", "surface distance error")] == pytest.approx(
        by_id["table"]["surface_distance_error"], abs=1e-9
    )
    assert own[("upright", "orientation error")] == pytest.approx(
        by_id["upright"]["max_angle"], abs=1e-7
    )


def test_lifted_poses_solve_the_same_task_as_the_kinematics(solved, robot):
    """The object's poses as variables of their own, tied to the kinematics by hard rows, and
    the rows written on the kinematics directly: one NLP, two transcriptions. Both hold every
    constraint, the lifted poses equal the kinematics' at the solution, and the replays agree to
    a fraction of the tolerances."""
    spec, lifted, result = solved
    assert lifted.options.poses == "lifted" and lifted.n_lifted == 12 * lifted.knots
    from tacit.reconstruction.cloning import clone
    from tacit.reconstruction.reference import smoothed_reference

    reference = smoothed_reference(hand_demo())
    plain = build_problem(spec, robot, OptimizerOptions(poses="none"), reference)
    assert plain.n_lifted == 0 and len(plain.x_lb) == len(lifted.x_lb) - lifted.n_lifted
    assert plain.structure != lifted.structure
    warm = clone(robot, Trajectory(plain.t, *reference.sample(plain.t)))
    other = solve(plain, warm.q, show_progress=False)
    assert other.success and result.success
    # the lifted poses at the solution are the kinematics' (hard rows, IPOPT's tolerance)
    start = lifted.knots * lifted.nq + len(lifted.owners) + lifted.n_extra
    poses = lifted.object_poses(result.x)
    position = result.x[start : start + 3 * lifted.knots].reshape(3, -1, order="F").T
    np.testing.assert_allclose(position, poses[:, :3, 3], atol=1e-7)
    # the initial guess starts the lifted poses on the kinematics of the joint guess
    x0 = lifted.initial_guess(warm.q)
    np.testing.assert_allclose(
        x0[start : start + 3 * lifted.knots].reshape(3, -1, order="F").T,
        lifted.object_poses(x0)[:, :3, 3],
        atol=1e-12,
    )
    a = Checker(robot, spec).evaluate(result.t, result.q)
    b = Checker(robot, spec).evaluate(other.t, other.q)
    assert a["all_held"] and b["all_held"]
    gap = np.linalg.norm(
        lifted.object_poses(result.x)[:, :3, 3] - plain.object_poses(other.x)[:, :3, 3], axis=1
    )
    assert gap.max() < 1e-4, gap.max()  # the same optimum (IPOPT's tol 1e-6 on either)


def test_free_knots_are_outside_every_interval(solved):
    _, problem, _ = solved
    t = problem.t
    inside = ((t >= 2.0) & (t <= 6.0)) | ((t >= 3.8) & (t <= 5.4))
    assert not np.any(problem.free_knots & inside)
    assert problem.free_knots[(t > 0.1) & (t < 1.9)].all()
    assert not problem.free_knots[0] and not problem.free_knots[-1]


def test_initial_guess_shape_is_checked(solved):
    _, problem, _ = solved
    with pytest.raises(ValueError, match="shape"):
        problem.initial_guess(np.zeros((3, problem.nq)))


def test_bad_constraint_fields_name_the_constraint(robot):
    """A spec that skipped the schema (made in Python) is still checked where it is used."""
    from dataclasses import replace

    spec = hand_spec()
    bad = list(spec.constraints)
    bad[0] = replace(bad[0], t_end=1.0)  # before t_start
    with pytest.raises(InputError, match=r"constraints\[0\] \(wp\)"):
        build_problem(replace(spec, constraints=tuple(bad)), robot, OptimizerOptions(knots=20))
    bad = list(spec.constraints)
    bad[1] = replace(bad[1], path=((4.0, 0.5, 0.0),))
    with pytest.raises(InputError, match=r"constraints\[1\] \(table\).path"):
        build_problem(replace(spec, constraints=tuple(bad)), robot, OptimizerOptions(knots=20))


def test_angular_velocity_check_matches_pinocchio(robot):
    """Turning the Panda's last joint at 0.8 rad/s spins the object at 0.8 rad/s about the
    joint axis: the optimiser's finite-difference angular velocity and the checker agree."""
    from tacit.reconstruction.metrics import object_motion

    t = np.linspace(0.0, 2.0, 41)
    q = np.tile(robot.q_home, (len(t), 1))
    q[:, 6] += 0.8 * t
    motion = object_motion(robot, t, q)
    axis = motion.angular_velocity[20] / np.linalg.norm(motion.angular_velocity[20])
    doc = hand_spec().to_dict()
    doc["duration"] = 2.0
    doc["constraints"] = [
        {"id": "spin", "kind": "angular_velocity", "t_start": 0.5, "t_end": 1.5, "source": [],
         "axis": axis.tolist(), "rate": rate}
        for rate in (0.8, 0.9)
    ]  # fmt: skip
    doc["constraints"][1]["id"] = "spin_fast"
    spec = TaskSpec.from_dict(doc)
    problem = build_problem(spec, robot, OptimizerOptions(knots=41))
    own = {v.id: v.verdict.measures[0].value for v in problem.verdicts(problem.decision_vector(q))}
    assert own["spin"] < 1e-3  # [1] the rows' rotation log of R[k+1] R[k-1]^T is exact
    assert own["spin_fast"] == pytest.approx(0.1 / 0.9, abs=2e-3)
    figures = {c["id"]: c for c in Checker(robot, spec).evaluate(t, q)["constraints"]}
    assert figures["spin"]["held"] and figures["spin"]["rate_error"] < 1e-3
    assert figures["spin_fast"]["rate_error"] == pytest.approx(0.1 / 0.9, abs=2e-3)
    assert own["spin_fast"] == pytest.approx(figures["spin_fast"]["rate_error"], abs=1e-9)
    # the rows' symbolic angular velocity is the judge's, sample for sample
    import casadi as ca

    from tacit.features.constraints.knots import KnotContext

    rotations = ca.MX.sym("R", 9, len(t))
    ctx = KnotContext(t, ca.MX.zeros(3, len(t)), rotations, OptimizerOptions())
    ctx.begin("spin", "angular_velocity", "test")
    w = ctx.angular_velocity(np.arange(len(t)))
    rv = robot.object_placements(q)[:, :3, :3].transpose(0, 2, 1).reshape(len(t), 9).T
    value = ca.Function("w", [rotations, ctx.parameter_symbol()], [w])(rv, ctx.parameter_vector())
    np.testing.assert_allclose(np.asarray(value).T, motion.angular_velocity, atol=1e-9)


def test_shaking_constant_speed_and_direction_without_a_demo(robot):
    """No demonstration: shake 2 cm at 2 Hz, then slide 20 cm along +y at 0.1 m/s; every
    constraint held by the checker (shaking frequency and amplitude from the motion itself)."""
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct

    b = [A[0], A[1] + 0.2, A[2]]
    doc = {
        "format": "tacit.spec", "version": 1, "duration": 5.5,
        "start": {"position": A, "orientation": UP}, "goal": {"position": b, "orientation": UP},
        "constraints": [
            {"id": "shake", "kind": "shaking", "t_start": 0.5, "t_end": 2.5, "source": [],
             "frequency": 2.0, "amplitude": 0.02, "axis": [0, 0, 1]},
            {"id": "steady", "kind": "constant_speed", "t_start": 3.0, "t_end": 5.0,
             "source": [], "speed": 0.1, "tolerance": 0.15},
            {"id": "along_y", "kind": "direction", "t_start": 3.0, "t_end": 5.0, "source": [],
             "direction": [0, 1, 0]},
        ],
    }  # fmt: skip
    spec = TaskSpec.from_dict(doc)
    run = reconstruct(spec, robot, None, ReconstructionConfig(show_progress=False))
    figures = run.metrics["optimized"]
    by_id = {c["id"]: c for c in figures["constraints"]}
    assert figures["all_held"], figures
    assert by_id["shake"]["frequency"] == pytest.approx(2.0, rel=0.05)
    assert by_id["shake"]["amplitude"] == pytest.approx(0.02, rel=0.2)
    assert by_id["steady"]["constant_speed_error"] <= 0.05 + 1e-6
    assert by_id["along_y"]["direction_error"] <= math.radians(10)
    assert "cloned" not in run.metrics


def _tilted_spec(degrees: float) -> TaskSpec:
    """4 s: start tilted 25 deg about x, upright within ``degrees`` from 1 s to the end."""
    from scipy.spatial.transform import Rotation

    tilt = Rotation.from_rotvec([math.radians(25), 0, 0]).as_quat().tolist()
    return TaskSpec.from_dict({
        "format": "tacit.spec", "version": 1, "duration": 4.0,
        "start": {"position": [0.45, -0.05, 0.25], "orientation": tilt},
        "goal": {"position": [0.45, 0.10, 0.25], "orientation": UP},
        "constraints": [{"id": "hold", "kind": "orientation_hold", "t_start": 1.0, "t_end": 4.0,
                         "source": [], "orientation": UP, "tolerance": math.radians(degrees)}],
    })  # fmt: skip


@pytest.mark.parametrize("order", [(20.0, 2.0), (2.0, 20.0)])
def test_a_cached_solver_holds_each_spec_at_its_own_tolerance(robot, order):
    """Issue 11: the same layout at 20 deg and at 2 deg in one process: the second build reuses
    the first's compiled solver, and each is held at its own tolerance (the old module-level
    cache baked the first tolerance into the graph: 20 then 2 ended in a SolverError, 2 then 20
    was silently held at 1.4 deg)."""
    from tacit.reconstruction.problem import SolverCache
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct

    cache = SolverCache()
    config = ReconstructionConfig(show_progress=False, replay_html=False, plots=False)
    runs = {deg: reconstruct(_tilted_spec(deg), robot, None, config, cache) for deg in order}
    assert (cache.misses, cache.hits) == (1, 1)
    first, second = (runs[deg].result.problem for deg in order)
    assert second.solver is first.solver
    for deg, run in runs.items():
        (hold,) = run.metrics["optimized"]["constraints"]
        assert hold["held"], hold
        assert hold["max_angle"] <= math.radians(deg) + 1e-6
    # the 20 deg replay turns only as far as it must: 70 % of 20 deg, not 70 % of 2 deg
    (loose,) = runs[20.0].metrics["optimized"]["constraints"]
    assert loose["max_angle"] == pytest.approx(math.radians(14.0), abs=math.radians(0.5))


@pytest.mark.parametrize("third_holds", [True, False])
def test_a_relaxed_solution_that_misses_is_tried_hard_once_more(monkeypatch, third_holds):
    """The phases of ``solve``: the hard solve fails, the relaxed one converges but misses a
    constraint, and the hard problem is solved again from the relaxed point; its answer is kept
    only when it converges, with the time and iterations of all three runs. When only the ends
    are missed and a solve by their position follows (``ends_fallback``), there is no third."""
    from dataclasses import dataclass, field
    from types import SimpleNamespace

    import tacit.reconstruction.solve as solving

    @dataclass(frozen=True)
    class Run:
        success: bool
        x: np.ndarray
        violations: list = field(default_factory=list)
        solve_time: float = 1.0
        iterations: int = 10
        phases: int = 1

    class Bounds:  # what solve asks of the problem
        x_lb, x_ub = np.zeros(2), np.ones(2)
        options = OptimizerOptions()

        def initial_guess(self, q):
            return np.zeros(2)

        def relaxed_bounds(self):
            return np.zeros(2), np.full(2, 2.0)

    def scripted(missed):
        runs = iter([Run(False, np.zeros(2)), Run(True, np.full(2, 0.5), [missed]),
                     Run(third_holds, np.full(2, 0.7))])  # fmt: skip
        starts = []

        def run(problem, x0, x_lb, x_ub, show_progress, what, lam=None):
            starts.append((what, x0.copy(), x_ub.copy()))
            return next(runs)

        monkeypatch.setattr(solving, "_run", run)
        return starts

    missed = SimpleNamespace(kind="waypoint")
    starts = scripted(missed)
    result = solving.solve(Bounds(), np.zeros((2, 1)), show_progress=False)
    assert [w for w, _, _ in starts] == ["optimising", "diagnosing", "retrying"]
    assert np.allclose(starts[2][1], 0.5) and np.allclose(starts[2][2], 1.0)  # hard, relaxed x
    assert (result.phases, result.solve_time, result.iterations) == (3, 3.0, 30)
    assert np.allclose(result.x, 0.7 if third_holds else 0.5)
    assert result.violations == ([] if third_holds else [missed])

    falls_back = Bounds()
    falls_back.options = OptimizerOptions(ends_fallback=True)
    starts = scripted(SimpleNamespace(kind="goal"))
    result = solving.solve(falls_back, np.zeros((2, 1)), show_progress=False)
    assert [w for w, _, _ in starts] == ["optimising", "diagnosing"]
    assert result.phases == 2 and np.allclose(result.x, 0.5)


def test_a_second_problem_of_the_same_structure_takes_the_shared_solver(robot, monkeypatch):
    """Without a cache of the caller's, problems of one structure in one thread share the
    compiled solver (``shared_cache``); ``TACIT_SOLVER_CACHE=0`` builds every time."""
    from tacit.reconstruction.problem import shared_cache

    spec = TaskSpec.from_dict({
        "format": "tacit.spec", "version": 1, "duration": 2.0,
        "start": {"position": [0.45, -0.05, 0.25], "orientation": UP},
        "goal": {"position": [0.45, 0.10, 0.25], "orientation": UP}, "constraints": [],
    })  # fmt: skip
    shared_cache().clear()
    options = OptimizerOptions()
    assert [build_problem(spec, robot, options).cached for _ in range(2)] == [False, True]
    monkeypatch.setenv("TACIT_SOLVER_CACHE", "0")
    assert [build_problem(spec, robot, options).cached for _ in range(2)] == [False, False]
