"""tacit simulate: a synthetic demonstration with ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="synthetic demonstration: demo.csv, scene.ply, labels.json (ground truth)",
        description="Generate a demonstration of a built-in task (or of a JSON/YAML script of "
        "primitives) as an AprilTag tracker would record it, the scene point cloud, and the "
        "ground-truth features labelled by definition from the noise-free motion.",
    )
    p.add_argument("task", help="built-in task name, or a .json/.yaml script of primitives")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--rate", type=float, default=60.0, help="tracker rate [Hz] (default 60)")
    p.add_argument(
        "--noise",
        default="default",
        choices=["none", "low", "default", "high"],
        help="tracker noise level (default: default)",
    )
    p.add_argument("--video", action="store_true", help="also render video + camera.json")
    p.add_argument(
        "--move",
        metavar="x,y,z,qx,qy,qz,qw",
        help="record the demonstration in another frame: the generated world (demo, scene, "
        "labels) moved by this rigid transform, a turn about z and a shift (the default "
        "world's pose in that frame); replay it with reconstruct --base auto",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.commands._pipeline import write_simulation
    from tacit.perception.synthetic import TASKS, load_script

    task = args.task
    if task not in TASKS:
        path = Path(task)
        if path.suffix.lower() not in (".json", ".yaml", ".yml"):
            from tacit.core.errors import InputError

            raise InputError(
                f"unknown task '{task}': expected one of {', '.join(TASKS)} or a script file",
                "TASK",
            )
        task = load_script(path)
    move = None
    if args.move is not None:
        from tacit.commands._args import pose

        move = pose(args.move, "--move")
    summary = write_simulation(
        task, args.out, args.seed, args.rate, args.noise, args.video, move=move
    )
    print(summary)
    return 0
