"""Reconstruction benchmark: the optimised replay against its baselines on the built-in tasks.

For every task in ``perception.synthetic.TABLE_TASKS`` and 3 seeds: simulate a demonstration
(60 Hz, noise ``default``), label it with the ground truth, approve the labels of the kinds that
matter for the task (``RELEVANT``, the oracle of ``tacit demo``), compile them into a spec
(``features.compile``) and reconstruct on the Panda with every baseline
(``reconstruction.baselines``: naive cloning, a Cartesian DMP, keyframes): once as demonstrated,
once with the first waypoint moved by 5 cm (tasks that have one) and once with the final goal
moved by 5 cm (horizontally toward y = 0). Every method is judged by the independent checker
(``reconstruction.metrics``).

Tables: per scenario, per kind and measure (every figure that decides held, in its unit), each
method's held count and worst value; the constraints held in all, the cases with limit
violations and each method's compute time (the optimiser's IPOPT wall time; a baseline's path
and IK); then the solve time of one ~20 s demonstration (write_board, 21.6 s) against the number
of knots (50 to 800); then the knot layout (``reconstruction.layout``) on the tasks with a
shake, ``tacit demo --task mixed`` (its spec and demo as the demo makes them) and shake_bottle,
solved on uniform knots at the shake's rate (``refine_knots=False``, the layout before
refinement) and on refined knots. Targets: the optimised replay holds every approved
constraint in every case and solves a 20 s demonstration in under 2 s, growing close to
linearly in the knots; a baseline adds under 1 s to a 20 s reconstruction.

Run: ``.venv/bin/python benchmarks/reconstruction.py [--seeds 3] [--tasks a,b] [--knots ...]
[--baselines all] [--dmp-window S] [--layout-only]``. Wall times depend on the machine's load;
CPU time (this process) is printed beside the optimiser's.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
os.environ.setdefault("TACIT_QUIET", "1")

from tacit.core.errors import InputError, SolverError  # noqa: E402
from tacit.features.compile import compile_features  # noqa: E402
from tacit.features.config import DetectionConfig  # noqa: E402
from tacit.features.spec import TaskSpec  # noqa: E402
from tacit.features.truth import label, labels_document  # noqa: E402
from tacit.perception.synthetic import RELEVANT, TABLE_TASKS, moved, simulate  # noqa: E402
from tacit.reconstruction.baselines import parse_baselines  # noqa: E402
from tacit.reconstruction.baselines.dmp import DMPConfig  # noqa: E402
from tacit.reconstruction.metrics import Checker  # noqa: E402
from tacit.reconstruction.placement import PlacementConfig  # noqa: E402
from tacit.reconstruction.problem import (  # noqa: E402
    OptimizerOptions,
    SolverCache,
    build_problem,
    knot_times,
)
from tacit.reconstruction.reconstruct import (  # noqa: E402
    ReconstructionConfig,
    demo_in_spec_time,
    reconstruct,
    replay_baselines,
    smoothed_reference,
)
from tacit.reconstruction.solve import solve  # noqa: E402
from tacit.reconstruction.warm_start import warm_start  # noqa: E402
from tacit.robots.registry import load_robot  # noqa: E402

MOVE = 0.05  # [m] how far a goal is moved
METHODS = ("optimized", "cloned", "dmp", "keyframes")


def task_spec(task: str, seed: int, move: np.ndarray | None = None, surfaces: bool = False):
    """The demonstration and the compiled spec of the approved ground truth (``move``: the
    generated world moved into another frame first, world2frame (4, 4)); with ``surfaces``
    also the scene's true surfaces."""
    sim = simulate(task, seed=seed, rate=60.0, noise="default")
    if move is not None:
        sim = moved(sim, move)
    config = DetectionConfig()
    labels = label(sim.clean, sim.surfaces, sim.segments, config)
    for f in labels:
        f["approved"] = f["kind"] in RELEVANT[task]
    spec, _ = compile_features(labels_document(labels, sim.surfaces, config), sim.demo)
    return (sim.demo, spec, sim.surfaces) if surfaces else (sim.demo, spec)


def foreign_frame(task: str, seed: int) -> np.ndarray:
    """A known rigid transform (world2frame (4, 4)) per task and seed: a turn about z anywhere
    in a full turn, a shift up to 1.5 m across and 0.4 m up or down."""
    rng = np.random.default_rng([seed, sum(map(ord, task))])
    out = np.eye(4)
    yaw = rng.uniform(-np.pi, np.pi)
    out[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    out[:3, 3] = rng.uniform([-1.5, -1.5, -0.4], [1.5, 1.5, 0.4])
    return out


def _toward_middle(position: list) -> None:
    position[1] += -MOVE if position[1] > 0 else MOVE  # horizontally, toward y = 0


def moved_spec(spec: TaskSpec, what: str = "waypoint") -> tuple[TaskSpec | None, str]:
    """The spec with its first waypoint (``what="waypoint"``; None when it has none) or its
    final goal (``"goal"``) moved by ``MOVE`` toward y = 0."""
    doc = spec.to_dict()
    if what == "goal":
        _toward_middle(doc["goal"]["position"])
        return TaskSpec.from_dict(doc), "goal"
    for c in doc["constraints"]:
        if c["kind"] == "waypoint":
            _toward_middle(c["position"])
            return TaskSpec.from_dict(doc), c["id"]
    return None, "no waypoint"


def run_case(robot, demo, spec, config, cache, surfaces=None):
    """Metrics of every method, or the optimiser's failure message (the baselines are judged
    all the same)."""
    start = time.process_time()
    try:
        run = reconstruct(spec, robot, demo, config, cache, surfaces=surfaces)
    except (InputError, SolverError) as err:
        demo = demo_in_spec_time(demo)
        reference = smoothed_reference(demo, config.reference_window)
        t = knot_times(spec, config.optimizer)
        names = config.baselines or ("cloned",)
        runs = replay_baselines(names, spec, robot, t, demo, reference, config)
        checker = Checker(robot, spec)
        return {n: checker.evaluate(r.t, r.q, r.solve_time) for n, r in runs.items()}, str(err), 0
    return run.metrics, None, time.process_time() - start


def summarise(cases: list[dict], method: str) -> tuple[dict, dict, int, int]:
    """Per (kind, measure): [held, total] and (worst value, unit); plus the constraint totals."""
    held = defaultdict(lambda: [0, 0])
    worst = defaultdict(float)
    units = {}
    n_held = n_total = 0
    for metrics in cases:
        if method not in metrics:  # the optimiser failed: every constraint counts as missed
            continue
        for c in metrics[method]["constraints"]:
            n_held += int(c["held"])
            n_total += 1
            for m in c["measures"]:
                key = (c["kind"], m["what"])
                held[key][0] += int(m["held"])
                held[key][1] += 1
                value = m["value"]
                worst[key] = max(worst[key], float("inf") if value is None else float(value))
                units[key] = m["unit"]
    return held, {k: (worst[k], units[k]) for k in worst}, n_held, n_total


def print_scenario(name: str, cases: list[dict], failures: list[str], methods: list[str]) -> None:
    """Per kind and measure, each method's held count and worst value; then the totals, the
    limit violations and the compute times per method."""
    stats = {m: summarise(cases, m) for m in methods}
    print(f"\n## {name}: {len(cases)} cases, optimiser failures: {len(failures)}")
    for f in failures:
        print(f"   failure: {f}")
    header = f"{'kind':17s} {'measure':25s} {'unit':4s}"
    for m in methods:
        header += f" {m[:9] + ' held':>14s} {'worst':>9s}"
    print(header)
    print("-" * len(header))
    keys = sorted({k for h, *_ in stats.values() for k in h})
    for key in keys:
        kind, what = key
        unit = next(w[key][1] for _, w, *_ in stats.values() if key in w)
        row = f"{kind:17s} {what:25s} {unit:4s}"
        for m in methods:
            held, worst = stats[m][0].get(key, [0, 0]), stats[m][1].get(key, (float("nan"), ""))
            row += f" {f'{held[0]}/{held[1]}':>14s} {worst[0]:9.4g}"
        print(row)
    total = max(stats[m][3] for m in methods)  # the optimiser's failures count as missed
    row = f"{'all constraints':17s} {'':25s} {'':4s}"
    for m in methods:
        row += f" {f'{stats[m][2]}/{total}':>14s} {'':9s}"
    print(row.rstrip())
    limits = []
    for m in methods:
        entries = [c[m] for c in cases if m in c]
        joint = sum(e["joint_limits"]["violations"] > 0 for e in entries)
        velocity = sum(e["velocity_limits"]["violations"] > 0 for e in entries)
        limits.append(f"{m} {joint} / {velocity}")
    print(f"cases with joint-limit / velocity-limit violations: {', '.join(limits)}")
    print(
        "compute time per method [s], median / max (optimised: IPOPT; a baseline: its path and IK):"
    )
    for m in methods:
        times = np.array([c[m]["solve_time"] for c in cases if m in c], float)
        if len(times):
            print(f"  {m:10s} {np.median(times):6.2f} / {times.max():5.2f}")


def baseline_times(robot, baselines: tuple[str, ...], repeats: int = 3) -> None:
    """Each baseline's time (its path and IK) on write_board seed 0 (21.6 s), the median and
    the worst of ``repeats`` runs, wall clock and this process's CPU: the target is under 1 s
    beside a 20 s reconstruction. The baselines are single-threaded, so on an idle machine their
    wall time is their CPU time; on a loaded one the wall time also counts the others' turns."""
    demo, spec = task_spec("write_board", 0)
    demo = demo_in_spec_time(demo)
    reference = smoothed_reference(demo)
    config = ReconstructionConfig()
    t = knot_times(spec, config.optimizer)
    print(f"\n## baselines on write_board seed 0, {spec.duration:.1f} s ({len(t)} knots), Panda")
    print(
        f"{'baseline':10s} {'wall median s':>14s} {'max s':>6s} {'cpu median s':>13s} "
        f"{'max s':>6s}  target: cpu < 1 s"
    )
    for name in baselines:
        wall, cpu = [], []
        for _ in range(repeats):
            start = time.process_time()
            runs = replay_baselines((name,), spec, robot, t, demo, reference, config)
            cpu.append(time.process_time() - start)
            wall.append(runs[name].solve_time)
        verdict = "met" if max(cpu) < 1.0 else "MISSED"
        print(
            f"{name:10s} {np.median(wall):14.3f} {max(wall):6.3f} {np.median(cpu):13.3f} "
            f"{max(cpu):6.3f}  {verdict}"
        )


def reaches(robot, spec, metrics) -> float:
    """The largest distance [m] of any place of the spec (start, goal, waypoints, surface paths)
    from the shoulder of the base found, over the arm's reach: at most the margin (0.9)."""
    from scipy.spatial.transform import Rotation

    from tacit.reconstruction.placement import places_of
    from tacit.robots.reach import reach_of

    base = np.eye(4)
    base[:3, :3] = Rotation.from_quat(metrics["base"][3:]).as_matrix()
    base[:3, 3] = metrics["base"][:3]
    reach = reach_of(robot)
    shoulder = reach.shoulder_in_world(base)
    places = places_of(spec, OptimizerOptions(), Checker(robot, spec).config)
    distance = np.linalg.norm(places.points - shoulder, axis=1) - places.tolerance
    return float(distance.max() / reach.radius)


def foreign_frames(
    robot, tasks: list[str], seeds: int, optimise: bool, config, methods: list[str]
) -> None:
    """Every task moved into a known other frame and replayed with the base chosen (auto); every
    baseline stands on that base."""
    config = replace(config, placement=PlacementConfig(optimise=optimise))
    how = "base x, y, z, yaw NLP variables" if optimise else "the search's base"
    print(f"\n## moved into another frame, --base auto ({how})")
    cases, failures, times = [], [], []
    for task in tasks:
        for seed in range(seeds):
            move = foreign_frame(task, seed)
            demo, spec, surfaces = task_spec(task, seed, move, surfaces=True)
            metrics, failure, cpu = run_case(robot, demo, spec, config, None, surfaces)
            cases.append(metrics)
            yaw = np.degrees(np.arctan2(move[1, 0], move[0, 0]))
            tag = f"{task} seed {seed} (turned {yaw:.0f} deg, moved {np.round(move[:3, 3], 2)})"
            if failure:
                failures.append(f"{tag}: {failure}")
                print(f"  {tag}: FAILED {failure}", flush=True)
                continue
            o, place = metrics["optimized"], metrics["placement"]
            times.append((spec.duration, o["solve_time"], place["search_time"]))
            others = "; ".join(
                f"{m} {metrics[m]['held']}/{metrics[m]['total']}"
                for m in methods[1:]
                if m in metrics
            )
            print(
                f"  {tag:58s} held {o['held']}/{o['total']}, solve {o['solve_time']:.2f} s, "
                f"{o['solver']['iterations']} it, search {place['search_time']:.2f} s, places "
                f"within {reaches(robot, spec, metrics):.2f} of the reach, stands on "
                f"{place['stands_on']}; {others}",
                flush=True,
            )
    print_scenario(f"moved into another frame ({how})", cases, failures, methods)
    if times:
        arr = np.array(times)
        print(
            f"optimised solve time: median {np.median(arr[:, 1]):.2f} s, max "
            f"{arr[:, 1].max():.2f} s; base search: median {np.median(arr[:, 2]):.2f} s, max "
            f"{arr[:, 2].max():.2f} s"
        )


def knots_sweep(robot, knots: list[int]) -> None:
    """Solve time of write_board (seed 0) against the number of knots."""
    demo, spec = task_spec("write_board", 0)
    demo = demo_in_spec_time(demo)
    reference = smoothed_reference(demo)
    config = ReconstructionConfig()
    print(f"\n## solve time against knots: write_board seed 0, {spec.duration:.1f} s, Panda")
    print(
        f"{'knots':>6s} {'rate Hz':>8s} {'build s':>8s} {'solve s':>8s} {'cpu s':>7s} "
        f"{'iters':>6s} {'ms/iter':>8s} {'phases':>7s} {'held':>6s}"
    )
    for k in knots:
        start = time.perf_counter()
        problem = build_problem(spec, robot, OptimizerOptions(knots=k), reference)
        build = time.perf_counter() - start
        q_init = warm_start(problem, spec, robot, reference, config)
        cpu = time.process_time()
        result = solve(problem, q_init, show_progress=False)
        cpu = time.process_time() - cpu
        figures = Checker(robot, spec).evaluate(result.t, result.q)
        per_iter = 1e3 * result.solve_time / max(result.iterations, 1)
        held = f"{figures['held']}/{figures['total']}"
        print(
            f"{k:6d} {(k - 1) / spec.duration:8.1f} {build:8.2f} {result.solve_time:8.2f} "
            f"{cpu:7.2f} {result.iterations:6d} {per_iter:8.1f} {result.phases:7d} {held:>6s}"
        )


def mixed_demo(seed: int, folder: Path):
    """The demonstration and spec ``tacit demo --task mixed --seed SEED`` reconstructs: its steps
    (simulate at 60 Hz, noise default; detect with the scene; the ground truth's approval of the
    kinds that matter; compile) run as the demo runs them, without its reconstruction."""
    import contextlib
    import io

    from tacit.cli import main as cli
    from tacit.commands._pipeline import write_simulation
    from tacit.commands.demo import oracle
    from tacit.core.trajectory import Trajectory
    from tacit.features.spec import load_spec
    from tacit.perception.synthetic import RELEVANT

    features, approved, spec = (
        folder / "features.json",
        folder / "approved.json",
        folder / "spec.json",
    )
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        write_simulation("mixed", folder, seed, 60.0, "default", False)
        steps = [["detect", str(folder / "demo.csv"), "--scene", str(folder / "scene.ply"),
                  "--out", str(features)]]  # fmt: skip
        codes = [cli(steps[0])]
        accept, reject = oracle(features, folder / "labels.json", RELEVANT["mixed"])
        argv = ["approve", str(features), "--out", str(approved), "--no-plots"]
        argv += ["--accept", *accept] if accept else []
        argv += ["--reject", *reject] if reject else []
        codes += [cli(argv), cli(["compile", str(approved), "--out", str(spec)])]
    if any(codes):
        raise RuntimeError(f"tacit demo --task mixed --seed {seed}: a step exited {codes}")
    return Trajectory.read(folder / "demo.csv"), load_spec(spec)


def layout_table(robot, seeds: int) -> None:
    """Uniform knots at the shake's rate against refined knots, on the tasks with a shake."""
    import tempfile

    print(
        f"\n## knot layout: uniform at the shake's rate against refined (load average "
        f"{os.getloadavg()[0]:.1f})"
    )
    header = (
        f"{'case':22s} {'dur s':>6s} {'layout':8s} {'knots':>6s} {'solve s':>8s} {'cpu s':>7s} "
        f"{'iters':>6s} {'ms/iter':>8s} {'held':>5s}"
    )
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        cases = [(f"mixed seed {s}", *mixed_demo(s, Path(tmp) / f"mixed{s}")) for s in range(seeds)]
        cases += [(f"shake_bottle seed {s}", *task_spec("shake_bottle", s)) for s in range(seeds)]
        for name, demo, spec in cases:
            if not any(c.kind == "shaking" for c in spec.constraints):
                print(f"{name:22s} {spec.duration:6.1f} (no shake approved)")
                continue
            for layout, refine in (("uniform", False), ("refined", True)):
                config = ReconstructionConfig(
                    optimizer=OptimizerOptions(refine_knots=refine),
                    replay_html=False,
                    show_progress=False,
                )
                cpu = time.process_time()
                try:
                    run = reconstruct(spec, robot, demo, config)
                except (InputError, SolverError) as err:
                    print(f"{name:22s} {spec.duration:6.1f} {layout:8s} FAILED: {err}")
                    continue
                cpu = time.process_time() - cpu
                o = run.metrics["optimized"]
                its = o["solver"]["iterations"]
                held = f"{o['held']}/{o['total']}"
                print(
                    f"{name:22s} {spec.duration:6.1f} {layout:8s} {o['solver']['knots']:6d} "
                    f"{o['solve_time']:8.2f} {cpu:7.2f} {its:6d} "
                    f"{1e3 * o['solve_time'] / max(its, 1):8.1f} "
                    f"{held:>5s}"
                )
    print(f"(load average at the end {os.getloadavg()[0]:.1f}; cpu s: the whole reconstruct)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--tasks", default=",".join(TABLE_TASKS))
    parser.add_argument("--knots", default="50,100,200,400,800", help="sweep; 'none' skips it")
    parser.add_argument("--baselines", default="all", help="as tacit reconstruct --baselines")
    parser.add_argument(
        "--dmp-window",
        type=float,
        help="[s] smoothing window of the demonstration the DMP imitates (default: the "
        "optimiser's smoothed reference, 0.5 s)",
    )
    parser.add_argument(
        "--scenarios",
        default="demonstrated,foreign",
        help="demonstrated: as demonstrated and a goal moved 5 cm; foreign: each task moved "
        "into another frame and replayed with --base auto",
    )
    parser.add_argument(
        "--placement",
        choices=("search", "nlp", "both"),
        default="search",
        help="--base auto in the foreign scenario: the search's base (the default), the base as "
        "NLP variables, or both one after the other",
    )
    parser.add_argument("--layout-only", action="store_true", help="only the knot layout table")
    args = parser.parse_args()
    which = set(args.scenarios.split(","))
    robot = load_robot("panda")
    if args.layout_only:
        layout_table(robot, args.seeds)
        return 0
    baselines = parse_baselines(args.baselines)
    configs = {"dmp": DMPConfig(smoothing_window=args.dmp_window)} if args.dmp_window else {}
    config = ReconstructionConfig(
        replay_html=False, show_progress=False, baselines=baselines, baseline_configs=configs
    )
    methods = ["optimized", *baselines]
    scenarios = {
        "as demonstrated": ([], []),
        f"first waypoint moved {100 * MOVE:g} cm": ([], []),
        f"final goal moved {100 * MOVE:g} cm": ([], []),
    }
    cache = SolverCache(size=1)  # a moved goal has its spec's layout: its solver is reused
    print(
        f"reconstruction benchmark: tasks {args.tasks}, {args.seeds} seeds, Panda, 20 Hz knots, "
        f"methods {', '.join(methods)}"
        + (f" (dmp imitates a {args.dmp_window:g} s smoothing)" if args.dmp_window else "")
    )
    for task in args.tasks.split(",") if "demonstrated" in which else ():
        for seed in range(args.seeds):
            demo, spec = task_spec(task, seed)
            variants = [(spec, "")]
            for what in ("waypoint", "goal"):
                moved, moved_id = moved_spec(spec, what)
                variants.append((moved, f" ({moved_id} moved)"))
            for (cases, failures), (s, note) in zip(scenarios.values(), variants, strict=True):
                if s is None:
                    continue  # no waypoint to move
                metrics, failure, cpu = run_case(robot, demo, s, config, cache)
                cases.append(metrics)
                tag = f"{task} seed {seed}{note}"
                if failure:
                    failures.append(f"{tag}: {failure}")
                    opt = "FAILED"
                else:
                    o = metrics["optimized"]
                    opt = (
                        f"held {o['held']}/{o['total']}, {o['solve_time']:.2f} s wall "
                        f"{cpu:.2f} s cpu (pipeline), {o['solver']['iterations']} it"
                    )
                others = "; ".join(
                    f"{m} {metrics[m]['held']}/{metrics[m]['total']} "
                    f"{metrics[m]['solve_time']:.2f} s"
                    for m in baselines
                    if m in metrics
                )
                print(f"  {tag:38s} optimised {opt}; {others}", flush=True)
    for name, (cases, failures) in scenarios.items():
        if cases:
            print_scenario(name, cases, failures, methods)
    if "foreign" in which:
        for mode in ("search", "nlp") if args.placement == "both" else (args.placement,):
            foreign_frames(robot, args.tasks.split(","), args.seeds, mode == "nlp", config, methods)
    if baselines:
        baseline_times(robot, baselines)
    if args.knots != "none":
        knots_sweep(robot, [int(k) for k in args.knots.split(",")])
    layout_table(robot, args.seeds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
