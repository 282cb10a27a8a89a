"""Reconstruction benchmark: optimised replay against naive cloning on the built-in table tasks.

For every task in ``perception.synthetic.TABLE_TASKS`` and 3 seeds: simulate a demonstration
(60 Hz, noise ``default``), label it with the ground truth, approve the labels of the kinds that
matter for the task (``RELEVANT``, the oracle of ``tacit demo``), compile them into a spec
(``features.compile``) and reconstruct on the Panda, once as demonstrated and once with one goal
moved by 5 cm (the first waypoint, or the final goal when the task has none; horizontally
toward y = 0). Both replays are judged by the independent checker (``reconstruction.metrics``).

Tables: per kind and measure (every figure that decides held, in its unit), the fraction held
and the worst value, optimised against cloned, per scenario; the solve times; then the solve
time of one ~20 s demonstration (write_board, 21.6 s) against the number of knots (50 to 800).
Targets: the optimised replay holds every approved constraint in every case, solves a 20 s
demonstration in under 2 s, and grows close to linearly in the knots.

Run: ``.venv/bin/python benchmarks/reconstruction.py [--seeds 3] [--tasks a,b] [--knots ...]``.
Wall times depend on the machine's load; CPU time (this process) is printed beside them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("TACIT_QUIET", "1")

from core.errors import InputError, SolverError  # noqa: E402
from features.compile import compile_features  # noqa: E402
from features.config import DetectionConfig  # noqa: E402
from features.spec import TaskSpec  # noqa: E402
from features.truth import label, labels_document  # noqa: E402
from perception.synthetic import RELEVANT, TABLE_TASKS, moved, simulate  # noqa: E402
from reconstruction.metrics import Checker  # noqa: E402
from reconstruction.placement import PlacementConfig  # noqa: E402
from reconstruction.problem import OptimizerOptions, SolverCache, build_problem  # noqa: E402
from reconstruction.reconstruct import (  # noqa: E402
    ReconstructionConfig,
    demo_in_spec_time,
    reconstruct,
    smoothed_reference,
    warm_start,
)
from reconstruction.solve import solve  # noqa: E402
from robots.registry import load_robot  # noqa: E402

MOVE = 0.05  # [m] how far the goal is moved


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


def moved_spec(spec: TaskSpec) -> tuple[TaskSpec, str]:
    """The spec with its first waypoint (else its goal) moved by ``MOVE`` toward y = 0."""
    doc = spec.to_dict()
    for c in doc["constraints"]:
        if c["kind"] == "waypoint":
            c["position"][1] += -MOVE if c["position"][1] > 0 else MOVE
            return TaskSpec.from_dict(doc), c["id"]
    doc["goal"]["position"][1] += -MOVE if doc["goal"]["position"][1] > 0 else MOVE
    return TaskSpec.from_dict(doc), "goal"


def run_case(robot, demo, spec, config, cache, surfaces=None):
    """Metrics of both methods, or the optimiser's failure message."""
    start = time.process_time()
    try:
        run = reconstruct(spec, robot, demo, config, cache, surfaces=surfaces)
    except (InputError, SolverError) as err:
        from reconstruction.cloning import clone

        cloned = clone(robot, demo_in_spec_time(demo))
        checker = Checker(robot, spec)
        return {"cloned": checker.evaluate(cloned.t, cloned.q)}, str(err), 0.0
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


def print_scenario(name: str, cases: list[dict], failures: list[str], n_cases: int) -> None:
    opt_h, opt_w, opt_n, opt_t = summarise(cases, "optimized")
    cl_h, cl_w, cl_n, cl_t = summarise(cases, "cloned")
    print(f"\n## {name}: {n_cases} cases, optimiser failures: {len(failures)}")
    for f in failures:
        print(f"   failure: {f}")
    header = f"{'kind':18s} {'measure':26s} {'unit':5s} {'optimised held':>15s} {'worst':>10s} "
    header += f"{'cloned held':>12s} {'worst':>10s}"
    print(header)
    print("-" * len(header))
    for key in sorted(cl_h):
        kind, what = key
        oh = opt_h.get(key, [0, 0])
        ow = opt_w.get(key, (float("nan"), ""))[0]
        ch, (cw, unit) = cl_h[key], cl_w[key]
        print(
            f"{kind:18s} {what:26s} {unit:5s} {f'{oh[0]}/{oh[1]}':>15s} {ow:10.4g} "
            f"{f'{ch[0]}/{ch[1]}':>12s} {cw:10.4g}"
        )
    limits = [
        (m[meth]["joint_limits"]["violations"], m[meth]["velocity_limits"]["violations"])
        for m in cases
        for meth in ("optimized",)
        if meth in m
    ]
    cl_limits = [
        (m["cloned"]["joint_limits"]["violations"], m["cloned"]["velocity_limits"]["violations"])
        for m in cases
    ]
    print(
        f"{'all constraints':18s} {'':26s} {'':5s} {f'{opt_n}/{cl_t}':>15s} {'':>10s} "
        f"{f'{cl_n}/{cl_t}':>12s}"
    )
    print(
        f"cases with joint-limit / velocity-limit violations: optimised "
        f"{sum(a > 0 for a, _ in limits)} / {sum(b > 0 for _, b in limits)}, cloned "
        f"{sum(a > 0 for a, _ in cl_limits)} / {sum(b > 0 for _, b in cl_limits)}"
    )


def reaches(robot, spec, metrics) -> float:
    """The largest distance [m] of any place of the spec (start, goal, waypoints, surface paths)
    from the shoulder of the base found, over the arm's reach: at most the margin (0.9)."""
    from scipy.spatial.transform import Rotation

    from reconstruction.placement import places_of
    from robots.reach import reach_of

    base = np.eye(4)
    base[:3, :3] = Rotation.from_quat(metrics["base"][3:]).as_matrix()
    base[:3, 3] = metrics["base"][:3]
    reach = reach_of(robot)
    shoulder = reach.shoulder_in_world(base)
    places = places_of(spec, OptimizerOptions(), Checker(robot, spec).config)
    distance = np.linalg.norm(places.points - shoulder, axis=1) - places.tolerance
    return float(distance.max() / reach.radius)


def foreign_frames(robot, tasks: list[str], seeds: int, optimise: bool) -> None:
    """Every task moved into a known other frame and replayed with the base chosen (auto)."""
    config = ReconstructionConfig(
        replay_html=False, show_progress=False, placement=PlacementConfig(optimise=optimise)
    )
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
                print(f"  {tag}: FAILED {failure}")
                continue
            o, place = metrics["optimized"], metrics["placement"]
            times.append((spec.duration, o["solve_time"], place["search_time"]))
            print(
                f"  {tag:58s} held {o['held']}/{o['total']}, solve {o['solve_time']:.2f} s, "
                f"{o['solver']['iterations']} it, search {place['search_time']:.2f} s, places "
                f"within {reaches(robot, spec, metrics):.2f} of the reach, stands on "
                f"{place['stands_on']}; cloned held {metrics['cloned']['held']}"
            )
    print_scenario("moved into another frame", cases, failures, len(cases))
    if times:
        arr = np.array(times)
        print(
            f"solve time: median {np.median(arr[:, 1]):.2f} s, max {arr[:, 1].max():.2f} s; "
            f"base search: median {np.median(arr[:, 2]):.2f} s, max {arr[:, 2].max():.2f} s"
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--tasks", default=",".join(TABLE_TASKS))
    parser.add_argument("--knots", default="50,100,200,400,800")
    parser.add_argument(
        "--scenarios",
        default="demonstrated,moved,foreign,knots",
        help="which to run: demonstrated and moved (a goal moved 5 cm), foreign (each task "
        "moved into another frame, --base auto), knots (the knot sweep)",
    )
    parser.add_argument(
        "--placement",
        choices=("search", "nlp", "both"),
        default="search",
        help="--base auto in the foreign scenario: the search's base, the base as NLP "
        "variables, or both one after the other",
    )
    args = parser.parse_args()
    which = set(args.scenarios.split(","))
    robot = load_robot("panda")
    tasks = args.tasks.split(",")
    if "foreign" in which:
        for mode in ("search", "nlp") if args.placement == "both" else (args.placement,):
            foreign_frames(robot, tasks, args.seeds, optimise=mode == "nlp")

    config = ReconstructionConfig(replay_html=False, show_progress=False)
    scenarios = {"as demonstrated": ([], [], []), "goal moved 5 cm": ([], [], [])}
    cache = SolverCache(size=1)  # a moved goal has its spec's layout: its solver is reused
    print(f"reconstruction benchmark: tasks {args.tasks}, {args.seeds} seeds, Panda, 20 Hz knots")
    for task in tasks if which & {"demonstrated", "moved"} else ():
        for seed in range(args.seeds):
            demo, spec = task_spec(task, seed)
            moved, moved_id = moved_spec(spec)
            for (cases, failures, times), s in zip(scenarios.values(), (spec, moved), strict=True):
                metrics, failure, cpu = run_case(robot, demo, s, config, cache)
                cases.append(metrics)
                tag = f"{task} seed {seed}" + (f" ({moved_id} moved)" if s is moved else "")
                if failure:
                    failures.append(f"{tag}: {failure}")
                    opt = "FAILED"
                else:
                    o = metrics["optimized"]
                    times.append((spec.duration, o["solve_time"], cpu))
                    opt = (
                        f"held {o['held']}/{o['total']}, solve {o['solve_time']:.2f} s wall "
                        f"{cpu:.2f} s cpu (pipeline), {o['solver']['iterations']} it"
                    )
                c = metrics["cloned"]
                print(f"  {tag:40s} optimised {opt}; cloned held {c['held']}/{c['total']}")
    for name, (cases, failures, times) in scenarios.items():
        if not cases:
            continue
        print_scenario(name, cases, failures, len(cases))
        if times:
            arr = np.array(times)
            print(
                f"solve time: median {np.median(arr[:, 1]):.2f} s, max {arr[:, 1].max():.2f} s "
                f"(demos {arr[:, 0].min():.1f}-{arr[:, 0].max():.1f} s)"
            )
    if "knots" in which:
        knots_sweep(robot, [int(k) for k in args.knots.split(",")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
