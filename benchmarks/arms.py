"""Every arm of the registry on the built-in tasks: held, or refused with the demand that limits.

For each task (default: a few of ``perception.synthetic.TABLE_TASKS``) a demonstration is
simulated (60 Hz, noise ``default``, seed 0), labelled with the ground truth and the kinds that
matter for the task approved (``RELEVANT``, the oracle of ``tacit demo``), compiled into a spec,
then reconstructed on every registered robot (``python -m tacit.robots``) with ``--base auto``
and ``--ends`` (default ``auto``: the full pose at the start and goal where the arm can hold it,
else their position and the attitude the approved holds demand), without baselines, HTML or
plots. A cell is ``held n/m`` (approved constraints held by the independent check, with
``(position)`` when the ends fell back), or ``refused`` and the constraint the refusal names.

Run: ``.venv/bin/python benchmarks/arms.py [--tasks carry_glass,wipe_table] [--robots ...]
[--ends auto|full|position]``. A second table gives each refusal's full one-line reason.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

os.environ.setdefault("TACIT_QUIET", "1")

from tacit.core.errors import InputError, SolverError  # noqa: E402
from tacit.reconstruction.reconstruct import (  # noqa: E402
    ReconstructionConfig,
    reconstruct_spec,
)
from tacit.robots.registry import known_robots  # noqa: E402

DEFAULT_TASKS = ("carry_glass", "wipe_table", "pour")


def format_table(rows: list[list[str]]) -> str:
    """Columns as wide as their widest cell, the first row the header."""
    widths = [max(len(str(r[k])) for r in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths), *lines[1:]])


def _task_spec():
    """``task_spec`` of benchmarks/reconstruction.py (the same demo, labels and spec)."""
    import importlib.util

    path = Path(__file__).resolve().parent / "reconstruction.py"
    spec = importlib.util.spec_from_file_location("benchmark_reconstruction", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.task_spec


def one(task: str, robot: str, ends: str, cache: dict) -> tuple[str, str | None, float]:
    """(cell, refusal reason or None, seconds) for one task on one robot."""
    if task not in cache:
        cache[task] = _task_spec()(task, 0, surfaces=True)
    demo, spec, surfaces = cache[task]
    config = ReconstructionConfig(replay_html=False, plots=False, baselines=())
    start = time.perf_counter()
    try:
        run = reconstruct_spec(spec, robot, demo, config, surfaces=surfaces, base="auto", ends=ends)
    except (InputError, SolverError) as err:
        reason = getattr(err, "reason", str(err))
        owner = re.match(r"constraint (\S+) \((\S+)\)", reason)
        what = f"refused: {owner.group(1)} ({owner.group(2)})" if owner else "refused"
        return what, reason, time.perf_counter() - start
    optimized = run.metrics["optimized"]
    mode = run.metrics["placement"].get("ends", "full")
    cell = f"held {optimized['held']}/{optimized['total']}"
    if mode != "full":
        cell += f" ({mode})"
    return cell, None, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(DEFAULT_TASKS))
    parser.add_argument("--robots", default=",".join(known_robots()))
    parser.add_argument("--ends", default="auto", choices=("auto", "full", "position"))
    args = parser.parse_args(argv)
    tasks, robots = args.tasks.split(","), args.robots.split(",")
    cache: dict = {}
    rows = [["robot", *tasks, "seconds"]]
    reasons = [["robot", "task", "reason"]]
    for robot in robots:
        row, seconds = [robot], 0.0
        for task in tasks:
            cell, reason, spent = one(task, robot, args.ends, cache)
            row.append(cell)
            seconds += spent
            if reason:
                reasons.append([robot, task, reason])
            print(f"{robot} {task}: {cell} ({spent:.1f} s)", file=sys.stderr, flush=True)
        rows.append([*row, f"{seconds:.1f}"])
    print(f"--base auto --ends {args.ends}; one demonstration per task (seed 0, 60 Hz)")
    print(format_table(rows))
    if len(reasons) > 1:
        print()
        print(format_table(reasons))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
