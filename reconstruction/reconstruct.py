"""The reconstruction pipeline behind ``tacit reconstruct``: spec (+ demo) -> replays, judged.

1. Load and validate the spec (``features.spec``), the robot (``robots.registry``) and, when
   given, the demonstration (times shifted so that the first sample is the spec's ``t = 0``).
2. The optimiser's problem (``reconstruction.problem``): the smoothed demonstration
   (Savitzky-Golay positions, smoothed and renormalised quaternions) is the weak pull at the free
   knots.
3. The baselines (``reconstruction.baselines``, ``ReconstructionConfig.baselines``; by default
   naive cloning with a demo): each an object path (the raw demonstration, a DMP, keyframes) at
   the knot times, turned into joints by cloning's damped least-squares IK.
4. The optimiser solves (``reconstruction.solve``), warm-started from the IK of the smoothed
   path at the knot times; without a demonstration from the IK of a path through the spec's own
   anchors (start, waypoints, contact paths, goal), and nothing pulls.
5. Every method is judged by the independent checker (``reconstruction.metrics``: Pinocchio
   forward kinematics, not the optimiser's CasADi model) into one ``metrics.json`` document.
6. Files, all of them or none (``core.fileio.staged_folder``), into ``out``: ``optimized.csv``,
   ``<method>.csv`` per baseline (``cloned.csv``, ``dmp.csv``, ``keyframes.csv``),
   ``metrics.json``, ``replay.html`` (``reconstruction.viewer``) and the plots.

A spec that asks for the impossible (an unreachable waypoint, say) raises ``InputError`` naming the
constraint and by how much it cannot be held; nothing is written then, nor after an internal
failure. A replay that IPOPT converged on but that the independent check finds short of an
approved constraint is written like any other; ``metrics.json`` says which (``held: false``,
``missed``) and ``Reconstruction.missed`` names them (``tacit reconstruct`` exits 3).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation, Slerp

from tacit.core.errors import InputError
from tacit.core.fileio import staged_folder
from tacit.core.trajectory import Trajectory
from tacit.features.constraints.base import JudgeConfig
from tacit.features.spec import TaskSpec
from tacit.reconstruction.effort import enforce_efforts
from tacit.reconstruction.feasibility import (
    conflict_failures,
    raise_failures,
    reach_failures,
    speed_failures,
)
from tacit.reconstruction.methods import Replay
from tacit.reconstruction.placement import PlacementConfig, plan_base
from tacit.reconstruction.problem import (
    OptimizerOptions,
    Problem,
    SolverCache,
    build_problem,
    joint_limits,
    knot_times,
)
from tacit.reconstruction.solve import Result, solve

if TYPE_CHECKING:
    from tacit.reconstruction.cloning import CloneResult
    from tacit.robots.registry import Robot

MIN_REPLAY_RATE = 20.0  # [Hz] docs/formats.md: replays are written at least this densely


@dataclass(frozen=True)
class ReconstructionConfig:
    """Settings of the whole pipeline."""

    optimizer: OptimizerOptions = field(default_factory=OptimizerOptions)
    judge: JudgeConfig = field(default_factory=JudgeConfig)  # what decides held (both judges)
    reference_window: float = 0.5  # [s] Savitzky-Golay window of the smoothed demonstration
    warm_start_window: float = 0.5  # [s] Savitzky-Golay window of the warm start's joints
    warm_start_shift_share: float = 0.8  # [1] of each acceleration limit a shake's shift may use
    ik_restarts: int = 8  # [1] random IK seeds tried when the home seed misses the first pose
    ik_seed: int = 0  # seed of those restarts
    # None: the robot's own base (the default world's origin, or --base POSE); a
    # PlacementConfig: --base auto, the base chosen for the task (reconstruction.placement)
    placement: PlacementConfig | None = None
    replay_html: bool = True  # write replay.html (meshcat page)
    plots: bool = True  # write speed.png and errors.png beside metrics.json
    show_progress: bool = True  # IPOPT iterations as a progress bar on stderr
    # the methods beside the optimiser (reconstruction.baselines: cloned, dmp, keyframes), in
    # their order; None: cloned when there is a demonstration, none without one
    baselines: tuple[str, ...] | None = None
    # name -> that baseline's own settings (e.g. "dmp": DMPConfig(...)); defaults otherwise
    baseline_configs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """Everything one run produced: t (K,) [s] and q (K, nq) [rad] of the optimised replay, the
    clone (``CloneResult`` or None), the optimiser's ``Result`` and the metrics document."""

    spec: TaskSpec
    robot: Robot
    result: Result
    clone: CloneResult | None
    metrics: dict
    files: dict[str, Path] = field(default_factory=dict)
    baselines: dict[str, Replay] = field(default_factory=dict)  # further methods, by name
    demo: Trajectory | None = None  # the demonstration, in spec time (t = 0 at its start)
    surfaces: Any = None  # the scene's surfaces (surfaces.json entries), drawn by replay.html
    config: ReconstructionConfig | None = None  # the settings it ran with (what save writes)

    @property
    def held(self) -> bool:
        """Whether the optimised replay holds every approved constraint by the independent
        check (``tacit reconstruct`` exits 0 then, 3 otherwise)."""
        return not self.missed()

    def save(self, out_dir: str | os.PathLike) -> Reconstruction:
        """Write what ``tacit reconstruct`` writes into ``out_dir`` (``optimized.csv``, one
        ``<method>.csv`` per baseline, ``metrics.json``, ``replay.html`` and the plots, as
        ``config`` asks): all of them or, when anything fails, none. Returns this run with
        ``files`` naming what was written."""
        config = self.config or ReconstructionConfig()
        out = Path(out_dir)
        with staged_folder(out) as stage:  # all the outputs, or none of them
            _write_outputs(stage, self, self.robot, self.spec, self.demo, self.surfaces, config)
            names = sorted(p.name for p in stage.iterdir())
        return replace(self, files={name: out / name for name in names})

    @property
    def t(self) -> np.ndarray:
        return self.result.t

    def replays(self) -> dict[str, Replay]:
        """Every method's joint trajectory, in display order: the optimised replay, the clone
        (with a demo), then any further baseline (``baselines``). Metrics, the joint CSVs
        (``<method>.csv``), the plots and the viewer all take this mapping."""
        out = {"optimized": Replay(self.result.t, self.result.q, self.result.solve_time)}
        if self.clone is not None:
            out["cloned"] = Replay(self.clone.t, self.clone.q, self.clone.solve_time)
        return {**out, **self.baselines}

    @property
    def q(self) -> np.ndarray:
        return self.result.q

    def table(self) -> str:
        from tacit.reconstruction.metrics import comparison_table

        return comparison_table(self.metrics)

    def missed(self, method: str = "optimized") -> list[str]:
        """The constraints ``method`` misses by the independent check, each as ``"id (kind):
        what value > tolerance unit"`` naming the first measure it misses."""
        out = []
        for c in self.metrics[method]["constraints"]:
            if c["held"]:
                continue
            bad = next((m for m in c.get("measures", []) if not m["held"]), None)
            if bad is None:
                out.append(f"{c['id']} ({c['kind']})")
                continue
            value = "n/a" if bad["value"] is None else f"{bad['value']:.4g}"
            unit = "" if bad["unit"] in ("", "1") else f" {bad['unit']}"
            out.append(
                f"{c['id']} ({c['kind']}): {bad['what']} {value}{unit} > {bad['tolerance']:.4g}"
                f"{unit}"
            )
        return out


# ----- the demonstration --------------------------------------------------------------------
def demo_in_spec_time(demo: Trajectory) -> Trajectory:
    """The demonstration with its first sample at ``t = 0`` (spec times count from there)."""
    return replace(demo, t=demo.t - demo.t[0])


def smoothed_reference(demo: Trajectory, window: float = 0.5) -> Trajectory:
    """The smoothed demonstration: glitches rejected, resampled at its own rate, positions by a
    Savitzky-Golay filter of ``window`` [s], quaternions filtered alike and renormalised."""
    uniform = demo.preprocess()
    kin = uniform.kinematics(window=window)
    n_win = max(5, int(round(window * uniform.rate)) | 1)
    n_win = min(n_win, len(uniform) if len(uniform) % 2 else len(uniform) - 1)
    quat = uniform.quat
    if n_win >= 5:
        quat = savgol_filter(quat, n_win, min(2, n_win - 1), axis=0, mode="interp")
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return Trajectory(uniform.t, kin.position, quat, uniform.valid, demo.source)


def anchor_path(spec: TaskSpec, t: np.ndarray) -> Trajectory:
    """A path through the spec's own anchors at times ``t`` (K,): start, the constraints'
    keyframes (``Constraint.path_keys``: waypoints held over their dwell, contact paths,
    orientation holds), goal; positions linear, orientations by Slerp. The warm start without a
    demo."""
    p_keys = [
        (0.0, np.asarray(spec.start.position)),
        (float(spec.duration), np.asarray(spec.goal.position)),
    ]
    r_keys = [
        (0.0, np.asarray(spec.start.orientation)),
        (float(spec.duration), np.asarray(spec.goal.orientation)),
    ]
    for c in spec.constraints:
        positions, orientations = c.path_keys()
        p_keys += positions
        r_keys += orientations
    p_t = [k[0] for k in p_keys]
    order = np.argsort(p_t, kind="stable")
    pt = np.asarray(p_t, float)[order]
    px = np.asarray([k[1] for k in p_keys], float)[order]
    position = np.stack([np.interp(t, pt, px[:, j]) for j in range(3)], axis=-1)
    r_t = [k[0] for k in r_keys]
    order = np.argsort(r_t, kind="stable")
    rt = np.asarray(r_t, float)[order]
    rq = np.asarray([k[1] for k in r_keys], float)[order]
    keep = np.r_[True, np.diff(rt) > 1e-9]  # Slerp needs strictly increasing times
    rt, rq = rt[keep], rq[keep]
    if len(rt) < 2:
        quat = np.tile(rq[0], (len(t), 1))
    else:
        quat = Slerp(rt, Rotation.from_quat(rq))(np.clip(t, rt[0], rt[-1])).as_quat()
    return Trajectory(t, position, quat, source="spec anchors")


# ----- IK seeds -----------------------------------------------------------------------------
def start_configuration(
    robot: Robot, object2world: np.ndarray, config: ReconstructionConfig
) -> np.ndarray:
    """Joint positions (nq,) reaching the object pose ``object2world`` (4, 4): from the home
    configuration, else the best of ``ik_restarts`` seeded random seeds inside the limits."""
    from tacit.robots.ik import IKConfig, ee_targets, solve_ik

    ee2world = robot.base.homogeneous @ ee_targets(robot, object2world)[0]
    weight = IKConfig().orientation_weight  # [m/rad], as the clone weighs them

    def score(sol):
        return sol[1] + weight * sol[2]  # [m] + [m/rad] * [rad]

    best = solve_ik(robot, ee2world)
    if score(best) < 1e-4:
        return best[0]
    rng = np.random.default_rng(config.ik_seed)
    lo, hi = robot.lower, robot.upper
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    for _ in range(config.ik_restarts):
        sol = solve_ik(robot, ee2world, q0=rng.uniform(lo, hi))
        if score(sol) < score(best):
            best = sol
    return best[0]


def _first_pose(traj: Trajectory) -> np.ndarray:
    return traj.poses[np.array([0])].as_matrix()


def smooth_joints(t: np.ndarray, q: np.ndarray, window: float | np.ndarray) -> np.ndarray:
    """Joint positions ``q`` (K, nq) at knot times ``t`` (K,) [s] smoothed by a local quadratic
    least-squares fit over ``window`` [s] (one number, or one per knot (K,)): IK of a sampled path
    has acceleration spikes that would cost IPOPT iterations to remove.

    This is Savitzky-Golay's filter on any knot spacing: each knot's value is the quadratic
    fitted to the knots within half a window either side of it, evaluated there; near the ends
    the window is that of the first (last) knot whose window fits inside ``[t[0], t[-1]]``, as
    ``savgol_filter(..., mode="interp")`` does, and on uniform knots the result is exactly that
    filter's with the odd window of ``2 int(window / 2 / dt) + 1`` knots. A knot whose window
    holds fewer than 5 knots (or is longer than the trajectory) keeps its value."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    half = 0.5 * np.broadcast_to(np.asarray(window, float), t.shape)  # [s]
    eps = 1e-9 * max(float(t[-1] - t[0]), 1.0)  # [s] so that windows of whole steps are whole
    # a window is cut by an end when it would hold a knot beyond it, the grid continued at its
    # end spacing (on uniform knots: when it would hold fewer knots than a whole one)
    before, after = 2 * t[0] - t[1], 2 * t[-1] - t[-2]  # [s] those knots
    out = q.copy()
    for k in range(len(t)):
        r = half[k] + eps
        centre = k
        if t[k] - before <= r:  # shifted inside, as savgol's "interp" mode
            centre = int(np.searchsorted(t, before + r, side="right"))
        elif after - t[k] <= r:
            centre = int(np.searchsorted(t, after - r)) - 1
        if not 0 <= centre < len(t) or t[centre] - before <= r or after - t[centre] <= r:
            continue  # the window is longer than the knots
        lo = int(np.searchsorted(t, t[centre] - r))
        hi = int(np.searchsorted(t, t[centre] + r, side="right"))
        if hi - lo < 5:
            continue
        d = t[lo:hi] - t[centre]
        scale = max(float(np.max(np.abs(d))), 1e-12)  # [s] conditions the quadratic's basis
        basis = np.vander(d / scale, 3, increasing=True)  # (n, 3)
        coef = np.linalg.lstsq(basis, q[lo:hi], rcond=None)[0]  # (3, nq)
        x = (t[k] - t[centre]) / scale
        out[k] = coef[0] + x * coef[1] + x * x * coef[2]
    return out


def warm_start_windows(spec: TaskSpec, t: np.ndarray, window: float) -> np.ndarray:
    """The joint-smoothing window (K,) [s] at each knot ``t`` (K,) [s]: ``window``, but near a
    constraint that allows less (``Constraint.warm_start_window``: a quarter period of a shake)
    no longer than what keeps the window out of its interval, and at least that allowance: a
    knot ``d`` seconds from the interval gets ``max(limit, min(window, 2 d))``. Smoothing thus
    fades out toward the interval instead of stopping at a step."""
    t = np.asarray(t, float)
    out = np.full(len(t), float(window))
    for c in spec.constraints:
        limit = c.warm_start_window()
        if limit is None or limit >= window:
            continue
        distance = np.maximum(np.maximum(c.t_start - t, t - c.t_end), 0.0)  # [s]
        out = np.minimum(out, np.maximum(limit, np.minimum(window, 2.0 * distance)))
    return out


def warm_start(
    problem: Problem,
    spec: TaskSpec,
    robot: Robot,
    reference: Trajectory | None,
    config: ReconstructionConfig,
    q_start: np.ndarray | None = None,
    seeds: np.ndarray | None = None,
) -> np.ndarray:
    """Joint positions (K, nq) at the knots: IK of the smoothed demonstration (or, without one,
    of the spec's anchor path), smoothed in joint space (:func:`smooth_joints`, any knot
    spacing) over no more than a constraint allows near its interval
    (:func:`warm_start_windows`), then moved by what the constraints add
    (``Constraint.warm_start_shift``: a shake) through the arm's Jacobian
    (``robots.ik.object_shift_joints``): the object's orientation kept, the joints weighed by
    their acceleration limits, and the whole shift scaled down until its own joint
    accelerations stay within ``config.warm_start_shift_share`` of every limit. The warm start
    then shakes at the spec's frequency but, where the full shake would exceed the limits, at a
    fraction of its amplitude; the optimiser adds the rest. (IK of the path plus the shift
    drove shake_bottle's shoulder, elbow and wrist to 1.4 to 3.3 times their acceleration
    limits, seeds 0 to 2.)

    The IK is cloning's, each knot warm-started from the last (from ``q_start``, else from the
    IK of the first pose); with ``seeds`` (K, nq) [rad] (a chosen base: the configurations its
    IK trial followed the path with, ``BasePlan.joint_path``) each knot starts from its own
    seed instead, so that it cannot drift away into another configuration or a joint limit."""
    from tacit.reconstruction.cloning import clone
    from tacit.robots.ik import object_shift_joints

    guide = (
        Trajectory(problem.t, *reference.sample(problem.t))
        if reference is not None
        else anchor_path(spec, problem.t)
    )
    windows = warm_start_windows(spec, problem.t, config.warm_start_window)
    if seeds is not None:
        q = smooth_joints(problem.t, track_from_seeds(robot, guide, seeds), windows)
    else:
        if q_start is None:  # else: the start the base placement's trial followed the path from
            q_start = start_configuration(robot, _first_pose(guide), config)
        warm = clone(robot, guide, q_start=q_start)
        q = smooth_joints(problem.t, warm.q, windows)
    shift = np.zeros((problem.knots, 3))
    for c in spec.constraints:
        extra = c.warm_start_shift(problem.t)
        if extra is not None:
            shift += extra
    if not np.any(shift):
        return q
    a_max = joint_limits(robot, problem.options)[3]  # [rad/s^2]
    dq = object_shift_joints(robot, q, shift, weight=1.0 / a_max**2)
    ratio = float((np.abs(second_differences(problem.t, dq)).max(axis=0) / a_max).max())  # [1]
    return q + dq * min(1.0, config.warm_start_shift_share / max(ratio, 1e-12))


def second_differences(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Joint accelerations (K - 2, nq) of ``q`` (K, nq) at the inner knots ``t`` (K,) [s], on any
    spacing: the optimiser's ``2 (qd_k - qd_{k-1}) / (h_k + h_{k-1})``."""
    h = np.diff(t)
    qd = np.diff(q, axis=0) / h[:, None]
    return (qd[1:] - qd[:-1]) * (2.0 / (h[1:] + h[:-1]))[:, None]


def track_from_seeds(robot: Robot, path: Trajectory, seeds: np.ndarray) -> np.ndarray:
    """Joint positions (K, nq) reaching the object poses of ``path`` (K samples), each by
    cloning's damped least-squares IK from its own seed (``seeds`` (K, nq) [rad]) with the
    per-sample budget of a warm-started clone."""
    from tacit.robots.ik import DLSSolver, IKConfig, ee_targets

    ik = IKConfig()
    solver = DLSSolver(robot, ik)
    targets = ee_targets(robot, path.poses.as_matrix())
    out = np.empty((len(targets), robot.nq))
    for k, (target, seed) in enumerate(zip(targets, seeds, strict=True)):
        seed = np.clip(np.asarray(seed, float), solver.lower, solver.upper)
        out[k] = solver.solve(seed, pin.SE3(target), ik.iterations)[0]
    return out


# ----- the baselines ------------------------------------------------------------------------
def selected_baselines(names: tuple[str, ...] | None, has_demo: bool) -> tuple[str, ...]:
    """The baselines to run: ``names`` (refused with ``InputError`` when one needs a
    demonstration and there is none), or by default cloning when there is a demonstration."""
    from tacit.reconstruction.baselines import DEFAULT, check_inputs

    if names is None:
        return DEFAULT if has_demo else ()
    check_inputs(tuple(names), has_demo)
    return tuple(names)


def replay_baselines(
    names: tuple[str, ...],
    spec: TaskSpec,
    robot: Robot,
    t: np.ndarray,
    demo: Trajectory | None,
    reference: Trajectory | None,
    config: ReconstructionConfig,
    q_start: np.ndarray | None = None,
) -> dict[str, CloneResult]:
    """Every named baseline (``reconstruction.baselines``) as joints: its object path at the
    knot times ``t`` (K,) [s] (cloning: at the demonstration's own), reached by the cloning IK
    from one start configuration, that of the smoothed demonstration's first pose (without a
    demo, of the spec's start). ``demo`` and ``reference`` in spec time."""
    if not names:
        return {}
    from tacit.reconstruction.baselines import BaselineInputs, run_baselines

    seed = reference if reference is not None else anchor_path(spec, np.zeros(1))
    if q_start is None:  # else: the optimised replay's (a base the search chose)
        q_start = start_configuration(robot, _first_pose(seed), config)
    inputs = BaselineInputs(spec, t, demo, reference)
    return run_baselines(names, robot, inputs, q_start, config.baseline_configs)


# ----- the pipeline -------------------------------------------------------------------------
PLACE_HINT = (
    "place the robot nearer with --base x,y,z,qx,qy,qz,qw, or let tacit choose a place with "
    "--base auto"
)


def reconstruct(
    spec: TaskSpec,
    robot: Robot,
    demo: Trajectory | None = None,
    config: ReconstructionConfig | None = None,
    cache: SolverCache | None = None,
    surfaces: Any = None,
) -> Reconstruction:
    """Optimise and replay the baselines (cloning with a demo by default), then judge every
    method; writes nothing.

    ``demo``: the raw demonstration (object2world, any time origin). ``cache``: compiled solvers
    to reuse (see :class:`reconstruction.problem.SolverCache`). ``surfaces``: the scene's (for
    the plane a chosen base stands on). The robot stands at ``robot.base``, or where
    ``config.placement`` chooses (``reconstruction.placement``); the returned
    ``Reconstruction.robot`` is placed where the replays were computed, the clone's too.

    Before the solve, what the spec demands is checked against the arm and against itself
    (``reconstruction.feasibility``: places out of reach, a speed limit between places too far
    apart, a speed the joints cannot give at the warm start's poses, ...). Raises ``InputError``
    naming the constraint when the spec cannot be held and ``SolverError`` when IPOPT fails for
    another reason; a replay that converged but misses a constraint by the independent check is
    returned (its metrics say so).
    """
    from tacit.reconstruction.metrics import metrics_document

    config = config or ReconstructionConfig()
    options, judge = config.optimizer, config.judge
    names = selected_baselines(config.baselines, demo is not None)
    reference = None
    if demo is not None:
        demo = demo_in_spec_time(demo)
        reference = smoothed_reference(demo, config.reference_window)
    raise_failures(conflict_failures(spec, options, judge))
    plan = None
    if config.placement is not None:
        guide = reference if reference is not None else anchor_path(spec, knot_times(spec, options))
        plan = plan_base(
            spec, robot, guide, surfaces, options, judge, config.placement, config.ik_seed
        )
        robot = robot.placed(base=plan.pose)
    else:
        raise_failures(reach_failures(spec, robot, options, judge), hint=PLACE_HINT)
    # the search's base is a parameter like a given one; with ``optimise`` the NLP moves it
    chosen = plan if plan is not None and plan.optimise else None
    problem = build_problem(spec, robot, options, reference, cache, judge, base=chosen)
    q_start = None if plan is None or chosen is not None else plan.q_start
    seeds = None if plan is None or chosen is not None else plan.joint_path(problem.t)
    # a chosen base: the warm start follows the orientations the base's IK trial held (along
    # the smoothed demonstration, or without one along the spec's anchor path)
    guide = reference
    if plan is not None:
        guide = plan.followed_path(
            reference if reference is not None else anchor_path(spec, problem.t)
        )
    q_init = warm_start(problem, spec, robot, guide, config, q_start, seeds)
    velocity = joint_limits(robot, options)[2]
    raise_failures(speed_failures(spec, robot, problem.t, q_init, judge, velocity))
    result = solve(problem, q_init, show_progress=config.show_progress)
    problem, result, effort_knots = enforce_efforts(
        problem, result, robot,
        lambda knots: build_problem(spec, robot, options, reference, cache, judge, chosen, knots),
        config.show_progress,
    )  # fmt: skip
    result.raise_for_status()
    if chosen is not None:  # where the optimiser put it
        robot = robot.placed(base=problem.base_pose(result.x))
    # every baseline stands on the optimised replay's base: the comparison stays fair
    baselines = replay_baselines(names, spec, robot, problem.t, demo, reference, config, q_start)
    cloned = baselines.pop("cloned", None)

    others = {name: Replay(b.t, b.q, b.solve_time) for name, b in baselines.items()}
    run = Reconstruction(
        spec, robot, result, cloned, {}, baselines=others, demo=demo, surfaces=surfaces,
        config=config,
    )  # fmt: skip
    metrics = metrics_document(robot, spec, run.replays(), config.judge, options.payload)
    metrics["placement"] = plan.describe() if plan is not None else {"base": "given"}
    metrics["optimized"]["solver"] = {
        "status": result.status,
        "iterations": result.iterations,
        "phases": result.phases,
        "knots": problem.knots,
        "max_slack": result.max_slack,
        "effort_knots": effort_knots,  # knots with effort rows (reconstruction.effort)
    }
    return replace(run, metrics=metrics)


def reconstruct_files(
    spec_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    demo_path: str | os.PathLike | None = None,
    robot: str = "panda",
    config: ReconstructionConfig | None = None,
    surfaces: Any = None,
    min_rate: float | None = None,
    ee_frame: str | None = None,
    demo: Trajectory | None = None,
    demo_reader: dict | None = None,
    base: pin.SE3 | str | None = None,
    grasp: pin.SE3 | str | None = None,
) -> Reconstruction:
    """``tacit reconstruct``: read the files, run :func:`reconstruct_spec`, write the outputs.

    Writes ``optimized.csv``, ``<method>.csv`` per baseline (``cloned.csv`` with a demo by
    default), ``metrics.json``, ``replay.html`` and the plots into ``out_dir``: all of them or,
    when anything fails (a spec that cannot be held, an internal error while writing), none
    (``core.fileio.staged_folder``). ``demo``: the demonstration already read from
    ``demo_path`` (any source ``perception.readers`` takes), with ``demo_reader`` its reader
    options (``ReadOptions.to_parameters``), recorded in ``metrics.json`` so that ``tacit view``
    reads it the same way. The other arguments are :func:`reconstruct_spec`'s.
    """
    from tacit.features.spec import load_spec

    spec = load_spec(spec_path)
    if demo is None and demo_path is not None:
        demo = Trajectory.read(demo_path)
    try:
        run = reconstruct_spec(
            spec, robot, demo, config, surfaces=surfaces, min_rate=min_rate, ee_frame=ee_frame,
            base=base, grasp=grasp,
        )  # fmt: skip
    except InputError as err:
        if err.where in (None, "<spec>"):
            raise InputError(err.reason, str(spec_path)) from err
        if err.where.startswith(("constraints[", "start", "goal", "duration")):
            raise InputError(err.reason, f"{spec_path}: {err.where}") from err
        raise
    out = Path(out_dir)
    # where the inputs were, relative to the output folder, so `tacit view DIR` finds them
    sources = {"spec": spec_path, "demo": demo_path}
    run = replace(
        run,
        metrics={
            **run.metrics,
            **{
                k: os.path.relpath(Path(v).resolve(), out.resolve())
                for k, v in sources.items()
                if v
            },
            **({"demo_reader": demo_reader} if demo_reader and demo_path else {}),
        },
    )
    return run.save(out)


def reconstruct_spec(
    spec: TaskSpec,
    robot: str | Robot = "panda",
    demo: Trajectory | None = None,
    config: ReconstructionConfig | None = None,
    surfaces: Any = None,
    min_rate: float | None = None,
    ee_frame: str | None = None,
    base: pin.SE3 | str | None = None,
    grasp: pin.SE3 | str | None = None,
) -> Reconstruction:
    """A spec replayed on a named arm (or a URDF path) placed as asked; writes nothing.

    ``min_rate`` [Hz]: refuse knots sparser than this (the command's 20 Hz). ``ee_frame``: the
    robot's end-effector frame (default the registry's, or a URDF's last frame). ``base``:
    base2world, or ``"auto"`` (chosen for the task, ``config.placement`` or its defaults), None:
    the default world's origin. ``grasp``: object2ee, or ``"ee"`` (the demonstration is the
    ee's own pose: the identity), None: the robot's top grasp. ``surfaces``: the scene's
    (``surfaces.json`` entries), drawn in ``replay.html`` and the planes a chosen base may stand
    on. A ``Robot`` given as ``robot`` is used as it is placed (``base`` and ``grasp`` unused).
    """
    from tacit.reconstruction.placement import AUTO, EE
    from tacit.robots.registry import load_robot

    config = config or ReconstructionConfig()
    if min_rate is not None:
        from tacit.reconstruction.layout import knot_times, max_spacing

        t = knot_times(spec, config.optimizer)
        rate = 1.0 / max_spacing(t)  # [Hz] the replay's lowest rate (the knots may be refined)
        if rate < min_rate - 1e-9:
            raise InputError(
                f"{len(t)} knots over {t[-1]:g} s is {rate:.3g} Hz; the replay needs at least "
                f"{min_rate:g} Hz, i.e. at least {int(np.ceil(t[-1] * min_rate - 1e-9)) + 1} knots",
                "--knots",
            )
    auto = isinstance(base, str) and base == AUTO
    if auto and config.placement is None:
        config = replace(config, placement=PlacementConfig())
    if isinstance(robot, str):
        held = pin.SE3.Identity() if isinstance(grasp, str) and grasp == EE else grasp
        arm = load_robot(robot, ee_frame=ee_frame, base=None if auto else base, grasp=held)
    else:
        arm = robot
    if config.replay_html:
        arm.require_meshes()  # before the solve, not after it
    run = reconstruct(spec, arm, demo, config, surfaces=surfaces)
    placement = {
        **run.metrics["placement"],
        **({} if base is not None or config.placement else {"base": "default"}),
        "grasp": grasp if isinstance(grasp, str) else ("top" if grasp is None else "given"),
    }
    return replace(run, metrics={**run.metrics, "placement": placement})


def _write_outputs(
    out: Path,
    run: Reconstruction,
    arm: Robot,
    spec: TaskSpec,
    demo: Trajectory | None,
    surfaces: Any,
    config: ReconstructionConfig,
) -> None:
    """Write optimized.csv, every baseline's <method>.csv, metrics.json, replay.html and the
    plots into ``out``."""
    from tacit.reconstruction.io import write_joint_csv
    from tacit.reconstruction.metrics import write_metrics

    for name, replay in run.replays().items():  # optimized.csv, cloned.csv, ...
        write_joint_csv(out / f"{name}.csv", replay.t, replay.q, arm.joint_names)
    write_metrics(out / "metrics.json", run.metrics)
    if config.replay_html:
        from tacit.reconstruction.viewer import write_replay_html

        write_replay_html(
            out,
            arm,
            run.replays(),
            spec=spec,
            demo=None if demo is None else demo_in_spec_time(demo),
            surfaces=surfaces,
        )
    if config.plots:
        from tacit.reconstruction.plots import plot_reconstruction

        plot_reconstruction(
            out,
            arm,
            run.replays(),
            spec=spec,
            demo=None if demo is None else demo_in_spec_time(demo),
            metrics=run.metrics,
        )
