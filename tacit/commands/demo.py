"""tacit demo: the whole pipeline on a built-in task."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="the whole pipeline on a built-in task",
        description="Simulate a demonstration of a built-in task and run the pipeline on it.",
    )
    p.add_argument("--task", default="carry_glass", help="built-in task (default carry_glass)")
    p.add_argument("--robot", default="panda", help="robot name or URDF (default panda)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.commands._pipeline import write_simulation

    print(write_simulation(args.task, args.out, args.seed, 60.0, "default", False))
    return 0
