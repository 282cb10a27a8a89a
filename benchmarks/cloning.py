"""Naive cloning speed: damped least-squares IK over every built-in table task's raw demo.

Target (issue 5): a 20 s, 30 Hz demonstration cloned in well under 2 s on the Panda. Prints a
table; run with `.venv/bin/python benchmarks/cloning.py [ROBOT]`.
"""

from __future__ import annotations

import sys

import numpy as np

from tacit.perception.synthetic import TABLE_TASKS, simulate
from tacit.reconstruction.cloning import clone
from tacit.robots.registry import load_robot


def main() -> int:
    robot = load_robot(sys.argv[1] if len(sys.argv) > 1 else "panda")
    rows = []
    for task in TABLE_TASKS:
        demo = simulate(task, seed=0, rate=30.0).demo
        result = clone(robot, demo)
        per_20s = result.solve_time * 20.0 / demo.duration
        rows.append(
            (
                task,
                len(demo),
                f"{demo.duration:.1f}",
                f"{result.solve_time:.3f}",
                f"{per_20s:.3f}",
                f"{1e3 * np.median(result.position_error):.3f}",
                f"{1e3 * result.position_error.max():.3f}",
                f"{result.iterations[1:].mean():.2f}",
                str(bool(robot.within_limits(result.q).all())),
            )
        )
    header = ("task", "samples", "demo [s]", "clone [s]", "per 20 s [s]", "median err [mm]",
              "max err [mm]", "iters/sample", "in limits")  # fmt: skip
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
    print(f"robot {robot.name}, raw demos at 30 Hz, default tracker noise")
    for r in [header, tuple("-" * w for w in widths), *rows]:
        print("  ".join(str(v).rjust(w) for v, w in zip(r, widths, strict=True)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
