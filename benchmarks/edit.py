"""Edited tasks benchmark: a spec moved by ``--transform`` and one retimed by ``--time-scale 1.5``
are held by the optimiser as the original is.

For every built-in task (``perception.synthetic.TASKS``; ``--tasks`` for fewer): simulate a
demonstration (60 Hz, noise ``default``, seed 0), approve the ground-truth labels of the kinds
that matter (``RELEVANT``), compile the spec and reconstruct it on the Panda, its base at the
world origin (``--base auto`` or ``split``: chosen for every task, or for the tasks off the table,
``TABLE_TASKS``). Then edit spec and demonstration
with ``features.edit`` (what ``tacit edit`` runs) and reconstruct again:

- ``moved``: ``--transform`` a turn of ``--yaw`` (default 20 deg) about z and a shift of
  ``--shift`` (default 3 cm, -2 cm, 1 cm): "the table moved";
- ``x1.5``: ``--time-scale 1.5``: 1.5 times slower, every constant speed and angular velocity
  divided by 1.5.

Per task and case: constraints held by the independent check (``held``) and whether the verdict
of every constraint equals the original's (``same``); for the retimed case also the measured mean
speed of each constant-speed constraint against the scaled one. Target: every case holds what
the original holds.

Run: ``.venv/bin/python benchmarks/edit.py [--tasks a,b] [--yaw 20] [--shift 0.03,-0.02,0.01]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

os.environ.setdefault("TACIT_QUIET", "1")

from tacit.core.errors import InputError, SolverError  # noqa: E402
from tacit.features.edit import Edit, edit_demo  # noqa: E402
from tacit.features.moves import RigidMove  # noqa: E402
from tacit.perception.synthetic import TASKS  # noqa: E402
from tacit.reconstruction.edit import edit_task  # noqa: E402
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct  # noqa: E402
from tacit.robots.registry import load_robot  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from export import add_base_argument, placement_for, table, task_spec  # noqa: E402


def moved_surfaces(surfaces, move: RigidMove):
    """The scene's surfaces moved with the task (where a chosen base may stand)."""
    out = []
    for s in surfaces or []:
        s = dict(s)
        if "normal" in s and "point" in s:
            s["normal"] = list(move.vector(s["normal"]))
            s["point"] = list(move.point(s["point"]))
        if s.get("axes") is not None:
            s["axes"] = [list(move.vector(a)) for a in s["axes"]]
        out.append(s)
    return out


def run(spec, robot, demo, surfaces, placement):
    config = ReconstructionConfig(replay_html=False, plots=False, baselines=(),
                                  placement=placement, show_progress=False)  # fmt: skip
    try:
        return reconstruct(spec, robot, demo, config, surfaces=surfaces).metrics["optimized"]
    except (InputError, SolverError) as err:
        return {"error": str(err)}


def speeds(metrics: dict, spec) -> str:
    """Measured mean speed / spec speed of every constant-speed constraint."""
    out = []
    for c, entry in zip(spec.constraints, metrics.get("constraints", []), strict=False):
        if c.kind == "constant_speed":
            out.append(f"{entry.get('mean_speed', float('nan')):.4f}/{c.speed:.4f}")
    return " ".join(out) or "-"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", help="comma-separated built-in tasks (default all)")
    parser.add_argument("--yaw", type=float, default=20.0, help="[deg] turn about z")
    parser.add_argument("--shift", default="0.03,-0.02,0.01", help="[m] x,y,z")
    add_base_argument(parser)
    args = parser.parse_args()
    tasks = args.tasks.split(",") if args.tasks else [t for t in TASKS if t != "mixed"]
    half = math.radians(args.yaw) / 2
    shift = [float(v) for v in args.shift.split(",")]
    move = RigidMove.from_pose7([*shift, 0.0, 0.0, math.sin(half), math.cos(half)])
    robot = load_robot("panda")
    rows = [["task", "case", "held", "same verdicts", "constant speeds (measured/spec) [m/s]",
             "wall [s]"]]  # fmt: skip
    base = args.base
    for task in tasks:
        demo, spec, surfaces = task_spec(task)
        placement = placement_for(task, base)
        cases = {
            "original": (spec, demo, surfaces),
            "moved": (edit_task(spec, Edit(transform=move)),
                      edit_demo(demo, spec, Edit(transform=move)),
                      moved_surfaces(surfaces, move)),
            "x1.5": (edit_task(spec, Edit(time_scale=1.5)),
                     edit_demo(demo, spec, Edit(time_scale=1.5)), surfaces),
        }  # fmt: skip
        reference = None
        for name, (s, d, surf) in cases.items():
            start = time.perf_counter()
            m = run(s, robot, d, surf, placement)
            wall = time.perf_counter() - start
            if "error" in m:
                rows.append([task, name, f"failed: {m['error'][:50]}", "", "", f"{wall:.1f}"])
                continue
            verdicts = [c["held"] for c in m["constraints"]]
            reference = verdicts if name == "original" else reference
            same = "" if name == "original" else str(verdicts == reference)
            rows.append([task, name, f"{m['held']}/{m['total']}", same, speeds(m, s),
                         f"{wall:.1f}"])  # fmt: skip
        print(f"  {task}: done", file=sys.stderr, flush=True)
    print(f"Edited built-in tasks on the Panda: --transform yaw {args.yaw:g} deg, shift "
          f"{args.shift} m; --time-scale 1.5")  # fmt: skip
    print(table(rows))
    return 0 if np.all([r[3] in ("", "True") for r in rows[1:]]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
