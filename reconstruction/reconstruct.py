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

from tacit.core.errors import InputError
from tacit.core.fileio import staged_folder
from tacit.core.trajectory import Trajectory
from tacit.features.constraints.base import JudgeConfig
from tacit.features.spec import TaskSpec
from tacit.reconstruction.collision.rows import CollisionSettings
from tacit.reconstruction.collision.stage import (
    WarmKnots,
    checked_world,
    collision_metrics,
    laid_out_rows,
)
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
    SolverCache,
    build_problem,
    joint_limits,
    knot_times,
    shared_cache,
)
from tacit.reconstruction.reference import demo_in_spec_time, smoothed_reference
from tacit.reconstruction.resume import applies, read_state
from tacit.reconstruction.solve import Result, solve
from tacit.reconstruction.timing import Stopwatch
from tacit.reconstruction.warm_start import (
    anchor_path,
    first_pose,
    start_configuration,
    warm_start,
)

if TYPE_CHECKING:
    from tacit.reconstruction.cloning import CloneResult
    from tacit.robots.registry import Robot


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
    # the collision rows and the judge's margins (--clearance, --contact-clearance,
    # --no-collisions); the carried object (--object: ("box", (sx, sy, sz)) or ("cylinder",
    # (r, l)) [m]), None: none
    collisions: CollisionSettings = field(default_factory=CollisionSettings)
    carried: tuple[str, Any] | None = None
    judge_collisions: bool = True  # the coal judge's entries in metrics.json
    # a previous run's output folder: its solution and multipliers (solver_state.npz) start
    # IPOPT when the structure is the same (reconstruction.resume; --warm-start)
    warm_start_from: Path | None = None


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
    world: Any = None  # the obstacles (perception.world.World), drawn by replay.html
    timings: Stopwatch = field(default_factory=Stopwatch)  # wall time of each part [s]
    notes: tuple[str, ...] = ()  # one line each the command prints (a warm start not used)
    placed: str | None = None  # where a chosen base stands and on what (BasePlan.summary)

    @property
    def held(self) -> bool:
        """Whether the optimised replay holds every approved constraint by the independent
        check and the collision judge finds it clear (``tacit reconstruct`` exits 0 then, 3
        otherwise)."""
        return not self.missed() and self.collides() is None

    def collides(self, method: str = "optimized") -> str | None:
        """What the collision judge found of ``method`` when it collides, else None."""
        from tacit.reconstruction.collision.pipeline import collision_line

        return collision_line(self.metrics.get(method, {}).get("collisions"))

    def save(self, out_dir: str | os.PathLike) -> Reconstruction:
        """Write what ``tacit reconstruct`` writes into ``out_dir`` (``optimized.csv``, one
        ``<method>.csv`` per baseline, ``metrics.json``, ``replay.html`` and the plots, as
        ``config`` asks): all of them or, when anything fails, none. Returns this run with
        ``files`` naming what was written."""
        from tacit.reconstruction.outputs import write_outputs

        config = self.config or ReconstructionConfig()
        out = Path(out_dir)
        with self.timings.part("outputs"), staged_folder(out) as stage:  # all, or none
            write_outputs(stage, self, self.robot, self.spec, self.demo, self.surfaces, config)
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
        q_start = start_configuration(robot, first_pose(seed), config)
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
    world: Any = None,
) -> Reconstruction:
    """Optimise and replay the baselines (cloning with a demo by default), then judge every
    method; writes nothing.

    ``demo``: the raw demonstration (object2world, any time origin). ``cache``: compiled solvers
    to reuse (see :class:`reconstruction.problem.SolverCache`). ``surfaces``: the scene's (for
    the plane a chosen base stands on). ``world``: the obstacles
    (``perception.world.World``; under a chosen base also the plane it stands
    on), kept clear of by the collision rows and judged by coal. The robot stands at
    ``robot.base``, or where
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
    watch = Stopwatch()
    previous = None
    if config.warm_start_from is not None:
        previous = read_state(config.warm_start_from)
    names = selected_baselines(config.baselines, demo is not None)
    reference = None
    if demo is not None:
        demo = demo_in_spec_time(demo)
        reference = smoothed_reference(demo, config.reference_window)
    raise_failures(conflict_failures(spec, options, judge))
    plan = None
    if config.placement is not None:
        guide = reference if reference is not None else anchor_path(spec, knot_times(spec, options))
        with watch.part("base search"):
            plan = plan_base(
                spec, robot, guide, surfaces, options, judge, config.placement, config.ik_seed,
                world=world, collisions=config.collisions, carried=config.carried,
            )  # fmt: skip
        robot = robot.placed(base=plan.pose)
    else:
        raise_failures(reach_failures(spec, robot, options, judge), hint=PLACE_HINT)
    # the search's base is a parameter like a given one; with ``optimise`` the NLP moves it
    chosen = plan if plan is not None and plan.optimise else None
    world = checked_world(spec, robot, world, plan is not None)
    knots = WarmKnots(knot_times(spec, options), options)
    with watch.part("warm start"):
        q_init = _initial_joints(knots, spec, robot, reference, plan, chosen, config)
    velocity = joint_limits(robot, options)[2]
    raise_failures(speed_failures(spec, robot, knots.t, q_init, judge, velocity))
    with watch.part("collision rows"):
        row_notes: list[str] = []
        rows = laid_out_rows(spec, robot, world, knots.t, q_init, config, row_notes)
    problem, result, generation, effort_info, start, notes = _optimise(
        spec, robot, reference, cache, chosen, rows, q_init, previous, config, watch
    )
    if chosen is not None:  # where the optimiser put it
        robot = robot.placed(base=problem.base_pose(result.x))
    # every baseline stands on the optimised replay's base: the comparison stays fair
    q_start = None if plan is None or chosen is not None else plan.q_start
    with watch.part("baselines"):
        baselines = replay_baselines(
            names, spec, robot, problem.t, demo, reference, config, q_start
        )
    cloned = baselines.pop("cloned", None)

    others = {name: Replay(b.t, b.q, b.solve_time) for name, b in baselines.items()}
    run = Reconstruction(
        spec, robot, result, cloned, {}, baselines=others, demo=demo, surfaces=surfaces,
        config=config, world=world, timings=watch, notes=(*row_notes, *notes),
        placed=None if plan is None else plan.summary(),
    )  # fmt: skip
    with watch.part("metrics"):
        metrics = metrics_document(robot, spec, run.replays(), config.judge, options.payload)
        collision_metrics(metrics, run, generation)
    metrics["placement"] = plan.describe() if plan is not None else {"base": "given"}
    metrics["optimized"]["solver"] = {
        "status": result.status,
        "iterations": result.iterations,
        "phases": result.phases,
        "knots": problem.knots,
        "max_slack": result.max_slack,
        "warm_start": "previous solution" if start is not None else "inverse kinematics",
        **effort_info,  # the knots with effort rows (reconstruction.effort)
    }
    return replace(run, metrics=metrics)


def _optimise(spec, robot, reference, cache, chosen, rows, q_init, previous, config, watch):
    """Build and solve the NLP (with the collision rows laid out at the warm start, more added
    where the solution comes too close, and effort rows where a first solve exceeds a limit);
    a previous solution of the same structure starts IPOPT. Returns the problem, its result,
    the collision rows' figures, the effort rows' figures, the start used and notes."""
    options, judge = config.optimizer, config.judge
    warm_structure = None if previous is None else previous.structure
    # one cache across the rounds (an effort round with fresh offsets only changes parameters)
    # and, without the caller's, across this thread's reconstructions of the same structure
    cache = cache if cache is not None else shared_cache()

    last: dict[str, Any] = {"collision": rows, "effort": None}  # what the last build had

    def build(collision):
        last["collision"] = collision
        return build_problem(
            spec, robot, options, reference, cache, judge, chosen, collision, warm_structure,
            effort=last["effort"],
        )  # fmt: skip

    def build_effort(effort):  # the effort rows of reconstruction.effort, the same collisions
        last["effort"] = effort
        return build_problem(
            spec, robot, options, reference, cache, judge, chosen, last["collision"],
            effort=effort,
        )  # fmt: skip

    with watch.part("build"):
        problem = build(rows)
    watch.notes["build"] = "solver cached" if problem.cached else "solver built"
    start, notes = None, []
    if previous is not None:
        why = applies(previous, problem)
        if why is None:
            start = previous.start()
        else:
            notes.append(f"--warm-start {config.warm_start_from}: not used, {why}")
    with watch.part("solve"):
        result = solve(problem, q_init, config.show_progress, start)
        generation = None
        # converged but relaxed: the spec cannot be held as it stands, and raise_for_status
        # says which constraint; more rows or effort rounds would only take longer to say it
        refused = result.success and bool(result.violations)
        if rows is not None and result.success and not refused:
            from tacit.reconstruction.collision.pipeline import generate

            result, generation = generate(
                rows, build, lambda p, q: solve(p, q, show_progress=config.show_progress), result
            )
            problem = result.problem
        elif rows is not None and not result.success:  # not clear of the world: held, judged
            generation = {"rows": rows.count, "rounds": 0, "held": False,
                          "status": result.status, "solve_time": result.solve_time}  # fmt: skip
            problem = build(None)
            result = solve(problem, q_init, show_progress=config.show_progress)
        effort_info = {"effort_knots": 0, "effort_rows_gap": None}
        if not refused:
            problem, result, effort_info = enforce_efforts(
                problem, result, robot, build_effort,
                lambda p, q: solve(p, q, show_progress=config.show_progress),
            )  # fmt: skip
        result = result.raise_for_status()
    if start is not None:
        watch.notes["solve"] = "from the previous solution"
    return problem, result, generation, effort_info, start, notes


def _initial_joints(problem, spec, robot, reference, plan, chosen, config) -> np.ndarray:
    """The warm start's joints (``reconstruction.warm_start``); for a base the search chose,
    seeded by its IK trial and following the orientations it held (along the smoothed
    demonstration, or without one along the spec's anchor path)."""
    q_start = None if plan is None or chosen is not None else plan.q_start
    seeds = None if plan is None or chosen is not None else plan.joint_path(problem.t)
    guide = reference
    if plan is not None:
        guide = plan.followed_path(
            reference if reference is not None else anchor_path(spec, problem.t)
        )
    return warm_start(problem, spec, robot, guide, config, q_start, seeds)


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
    world: Any = None,
    ends: str = "auto",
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
            base=base, grasp=grasp, world=world, ends=ends,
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
    world: Any = None,
    ends: str = "auto",
) -> Reconstruction:
    """A spec replayed on a named arm (or a URDF path) placed as asked; writes nothing.

    ``ends`` (``--ends``): what the start and goal demand, ``full`` (the whole pose), ``position``
    (the position and the attitude the approved holds there demand) or ``auto`` (the full pose
    where the arm can hold it: ``reconstruction.feasibility.with_ends``); ``metrics.json``'s
    ``placement`` says when they were by position (``ends``) and why it fell back
    (``ends_note``).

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
    from tacit.reconstruction.feasibility import with_ends

    def once(mode: str) -> Reconstruction:
        fallback = ends == "auto" and mode == "full"
        options = replace(config.optimizer, ends=mode, ends_fallback=fallback)
        return reconstruct(
            spec, arm, demo, replace(config, optimizer=options), surfaces=surfaces, world=world
        )

    run, mode, note = with_ends(once, ends, len(arm.joint_names))
    placement = {
        **run.metrics["placement"],
        **({"ends": mode} if mode != "full" else {}),  # full, the default: not written
        **({"ends_note": note} if note else {}),
        **({} if base is not None or config.placement else {"base": "default"}),
        "grasp": grasp if isinstance(grasp, str) else ("top" if grasp is None else "given"),
    }
    return replace(run, metrics={**run.metrics, "placement": placement})
