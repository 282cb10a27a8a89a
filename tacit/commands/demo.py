"""tacit demo: the whole pipeline on a built-in task, through the same verbs a user runs.

simulate -> detect (with the scene) -> approve (the ground truth as the oracle) -> compile ->
reconstruct (optimised, cloned and a DMP by default, metrics, replay.html). Every intermediate
file stays in ``--out`` so each step can be rerun or inspected by hand.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

DEMO_BASELINES = "cloned,dmp"  # the optimiser beside naive cloning and a movement primitive


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="the whole pipeline on a built-in task",
        description="Simulate a demonstration of a built-in task (or of a script of "
        "primitives), detect its features, approve those that match the ground truth and matter "
        "for the task (the oracle), compile the task spec, and reconstruct it on a simulated arm "
        "beside its baselines (naive cloning and a dynamic movement primitive by default).",
    )
    p.add_argument(
        "--task",
        default="carry_glass",
        help="built-in task (default carry_glass), or a .json/.yaml script of primitives as "
        "tacit simulate takes",
    )
    p.add_argument(
        "--kinds",
        nargs="+",
        metavar="KIND",
        help="feature kinds the oracle approves (default: those that matter for the built-in "
        "task; for a script, every kind that compiles to a constraint)",
    )
    p.add_argument("--robot", default="panda", help="robot name or URDF (default panda)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument(
        "--baselines",
        default=DEMO_BASELINES,
        metavar="LIST",
        help=f"methods the optimiser is compared with, as tacit reconstruct --baselines takes "
        f"(cloned, dmp, keyframes, all, none; default {DEMO_BASELINES})",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--rate", type=float, default=60.0, help="tracker rate [Hz] (default 60)")
    p.add_argument(
        "--noise", default="default", choices=["none", "low", "default", "high"], help="noise"
    )
    p.add_argument(
        "--move",
        metavar="x,y,z,qx,qy,qz,qw",
        help="a demonstration recorded elsewhere: the generated world moved by this rigid "
        "transform (a turn about z and a shift), replayed with --base auto unless --base says "
        "otherwise; e.g. 0.8,0.5,-0.2,0,0,0.7071,0.7071",
    )
    p.add_argument(
        "--base",
        metavar="x,y,z,qx,qy,qz,qw|auto",
        help="robot base pose, as tacit reconstruct takes it (default: the world origin; auto "
        "with --move)",
    )
    p.add_argument(
        "--grasp",
        metavar="x,y,z,qx,qy,qz,qw|ee",
        help="object pose in the ee frame, as tacit reconstruct takes it (default: a top "
        "grasp, for a tracked object whose z is up, as the built-in tasks are; ee: the "
        "demonstration is the end effector's own pose, which these are not)",
    )
    p.add_argument(
        "--ends",
        choices=("auto", "full", "position"),
        help="what the start and goal demand, as tacit reconstruct takes it (default auto: "
        "the full pose where the arm can hold it)",
    )
    p.set_defaults(run=run)


def oracle(features_path: Path, labels_path: Path, relevant: tuple[str, ...]) -> tuple[list, list]:
    """The user's answers, played by the ground truth: accept a detection when it matches a true
    feature (contract matching rule) of a kind that matters for the task; reject the rest."""
    from tacit.features.evaluate import truth_oracle
    from tacit.features.io import read_features

    truth = read_features(labels_path)
    return truth_oracle(truth.features, read_features(features_path).features, relevant)


class _StepFailed(Exception):
    """A verb of the pipeline failed; it has printed its own one-line reason."""

    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


def _step(title: str, argv: list[str], watch) -> None:
    from tacit.cli import main
    from tacit.reconstruction.timing import inside_another_verb

    print(f"\n== {title}: tacit {' '.join(argv)}", flush=True)
    with watch.part(title), inside_another_verb():
        code = main(argv)
    if code:
        raise _StepFailed(code)


def run(args: argparse.Namespace) -> int:
    from tacit.commands._pipeline import write_simulation
    from tacit.core.errors import InputError
    from tacit.features.compile import FEATURE_TO_CONSTRAINT
    from tacit.perception.synthetic import RELEVANT, TASKS, load_script

    task = args.task
    if task in TASKS:
        relevant = RELEVANT[task]
    elif Path(task).suffix.lower() in (".json", ".yaml", ".yml"):
        task = load_script(task)
        relevant = tuple(FEATURE_TO_CONSTRAINT)
    else:
        raise InputError(
            f"unknown task '{task}': expected one of {', '.join(TASKS)} or a script file",
            "--task",
        )
    if args.kinds:
        unknown = [k for k in args.kinds if k not in FEATURE_TO_CONSTRAINT]
        if unknown:
            raise InputError(
                f"unknown or unconstrained kind '{unknown[0]}': expected some of "
                f"{', '.join(FEATURE_TO_CONSTRAINT)}",
                "--kinds",
            )
        relevant = tuple(args.kinds)
    from tacit.reconstruction.baselines import parse_baselines
    from tacit.robots.registry import load_robot

    parse_baselines(args.baselines)  # a bad list is refused before any work

    # an unknown robot, a bad URDF or a mesh that cannot be found: refused before any work
    load_robot(args.robot).require_meshes()
    move = None
    if args.move is not None:
        from tacit.commands._args import pose

        move = pose(args.move, "--move")
    base = args.base or ("auto" if move is not None else None)
    placing = []
    if base is not None:
        from tacit.steps import parse_placement

        parse_placement(base, "auto", "--base")  # refused before any work
        placing += ["--base", base]
    if args.grasp is not None:
        from tacit.steps import parse_placement

        parse_placement(args.grasp, "ee", "--grasp")
        placing += ["--grasp", args.grasp]
    if args.ends is not None:
        placing += ["--ends", args.ends]
    from tacit.reconstruction.timing import Stopwatch, process_age

    started = process_age()
    watch = Stopwatch()
    out = Path(args.out)
    start = time.perf_counter()
    print(f"== simulate {args.task}", flush=True)
    with watch.part("simulate"):
        print(write_simulation(task, out, args.seed, args.rate, args.noise, False, move=move))
    demo, labels = str(out / "demo.csv"), out / "labels.json"
    features, approved, spec = out / "features.json", out / "approved.json", out / "spec.json"
    try:
        _step("detect", ["detect", demo, "--scene", str(out / "scene.ply"), "--out",
                         str(features), "--plot", str(out / "features.png")], watch)  # fmt: skip
        accept, reject = oracle(features, labels, relevant)
        print(
            f"\n== oracle: the ground truth approves {len(accept)} feature(s) of kinds "
            f"{', '.join(relevant)}; rejects {len(reject)}"
        )
        argv = ["approve", str(features), "--out", str(approved), "--no-plots"]
        if accept:
            argv += ["--accept", *accept]
        if reject:
            argv += ["--reject", *reject]
        _step("approve", argv, watch)
        _step("compile", ["compile", str(approved), "--out", str(spec)], watch)
        _step("reconstruct", ["reconstruct", str(spec), "--demo", demo, "--robot", args.robot,
                              "--scene", str(features), *placing,
                              "--baselines", args.baselines,
                              "--out", str(out / "reconstruction")], watch)  # fmt: skip
    except _StepFailed as failed:
        return failed.code
    print(
        f"\ntacit demo: done in {time.perf_counter() - start:.1f} s; results in {out}/",
        file=sys.stderr,
    )
    print(watch.line(time.perf_counter() - start + (started or 0.0), started))
    return 0
