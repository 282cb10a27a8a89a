"""Efforts and export benchmark: the built-in tasks with a payload, the NLP's efforts against the
exported ones, and the time a 1 kHz export takes.

For every built-in task (``perception.synthetic.TASKS``; ``--tasks`` for fewer): simulate a
demonstration (60 Hz, noise ``default``, seed 0), approve the ground-truth labels of the kinds
that matter (``RELEVANT``, the oracle of ``tacit demo``), compile the spec and reconstruct it on
the Panda with a ``--payload`` (default 1 kg) at the object frame, its base at the world origin
(``--base auto`` or ``split``: chosen for every task, or for the tasks off the table,
``TABLE_TASKS``). Per task:

- ``held``: the optimised replay's constraints held by the independent check;
- ``peak effort``: the largest peak |effort| / limit over the joints (``metrics.json``'s
  ``effort``, judged on the one spline through the knots at 100 Hz) and the samples over a limit;
- ``NLP vs export``: the NLP's own efforts at the knots (its CasADi RNEA on the spline's
  derivatives as its rows take them, banded, ``reconstruction.effort``) against the exported
  efforts at the same times
  (``pinocchio.rnea`` on the spline's derivatives, what ``tacit export`` writes), the largest
  difference as a share of each joint's limit (target: within 1 %);
- ``effort rows``: the knots the optimiser had to add effort rows at (``effort_rows="active"``).

Then the export of the longest replay (carry_glass, about 16 s) at 1000 Hz: ``csv`` and ``bag``
(and ``yaml``), in this process after the imports (read the folder, sample, check the limits,
write; best of 3; target under 1 s each) and as a ``tacit export`` subprocess (imports
included).

Run: ``.venv/bin/python benchmarks/export.py [--tasks a,b] [--payload 1.0] [--base origin]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("TACIT_QUIET", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from tasks import approved_spec  # noqa: E402

from tacit.core.errors import InputError, SolverError  # noqa: E402
from tacit.perception.synthetic import TABLE_TASKS, TASKS  # noqa: E402
from tacit.reconstruction import export  # noqa: E402
from tacit.reconstruction.effort import knot_differences  # noqa: E402
from tacit.reconstruction.interpolation import KnotSpline  # noqa: E402
from tacit.reconstruction.placement import PlacementConfig  # noqa: E402
from tacit.reconstruction.problem import OptimizerOptions  # noqa: E402
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct  # noqa: E402
from tacit.robots.dynamics import base_gravity, dynamics_of, payload_site  # noqa: E402
from tacit.robots.registry import load_robot  # noqa: E402


def task_spec(task: str, seed: int = 0):
    """The demonstration and the spec compiled from the approved ground truth."""
    return approved_spec(task, seed)


def nlp_vs_export(robot, t: np.ndarray, q: np.ndarray, payload: float) -> float:
    """Largest |tau_NLP - tau_export| / limit over knots and joints [1]."""
    v, a = knot_differences(t, q)
    _, point = payload_site(robot)
    tau_nlp = dynamics_of(robot).evaluate(q, v, a, base_gravity(robot.base), payload, point)
    s = KnotSpline.through(t, q).at(t)
    tau_export = export.efforts(robot, s.q, s.qd, s.qdd, payload)
    return float(np.max(np.abs(tau_nlp - tau_export) / export.effort_limits(robot)))


def add_base_argument(parser: argparse.ArgumentParser) -> None:
    """``--base``: where the replays' bases stand (this benchmark's and ``edit.py``'s)."""
    parser.add_argument(
        "--base", choices=("origin", "auto", "split"), default="origin",
        help="origin: the world origin, where the generator lays every task out in front of the "
        "arm (default); auto: --base auto for every task; split: auto for the tasks off the "
        "table (TABLE_TASKS)",
    )  # fmt: skip


def placement_for(task: str, base: str) -> PlacementConfig | None:
    """The placement ``--base`` gives ``task``: None (the world origin) or ``--base auto``."""
    auto = base == "auto" or (base == "split" and task not in TABLE_TASKS)
    return PlacementConfig() if auto else None


def task_rows(tasks: list[str], payload: float, keep: Path, base: str) -> list[list[str]]:
    robot = load_robot("panda")
    rows = [["task", "held", "peak effort [share]", "over", "effort rows [knots]",
             "rows vs export [share]", "differences vs export [share]", "duration [s]",
             "wall [s]"]]  # fmt: skip
    for task in tasks:
        demo, spec, surfaces = task_spec(task)
        placement = placement_for(task, base)
        config = ReconstructionConfig(
            optimizer=OptimizerOptions(payload=payload), replay_html=False, plots=False,
            baselines=(), placement=placement, show_progress=False,
        )  # fmt: skip
        start = time.perf_counter()
        try:
            run = reconstruct(spec, robot, demo, config, surfaces=surfaces)
        except (InputError, SolverError) as err:
            rows.append([task, f"failed: {str(err)[:60]}", "", "", "", "", "", "", ""])
            continue
        wall = time.perf_counter() - start
        m = run.metrics["optimized"]
        replay = run.replays()["optimized"]
        diff = nlp_vs_export(run.robot, replay.t, replay.q, payload)
        solver = m["solver"]
        gap = solver.get("effort_rows_gap")
        rows.append([task, f"{m['held']}/{m['total']}", f"{m['effort']['max_share']:.3f}",
                     str(m["effort"]["violations"]), str(solver.get("effort_knots", 0)),
                     "-" if gap is None else f"{gap:.4f}", f"{diff:.4f}",
                     f"{m['duration']:.1f}", f"{wall:.1f}"])  # fmt: skip
        if task == "carry_glass":
            run.save(keep)
        print(f"  {task}: done", file=sys.stderr, flush=True)
    return rows


def export_rows(folder: Path, out: Path) -> list[list[str]]:
    rows = [["format", "samples", "in process [s] (best of 3)", "tacit export [s]", "size [MB]"]]
    for fmt in ("csv", "bag", "yaml"):
        target = out / f"replay.{fmt}"
        best = np.inf
        for _ in range(1 if fmt == "yaml" else 3):
            start = time.perf_counter()
            replay = export.read_folder(folder)
            sampled = export.sample(replay.robot, replay.t, replay.q, 1000.0, replay.payload)
            export.check_limits(sampled, export.robot_limits(replay.robot))
            export.write(target, sampled, fmt)
            best = min(best, time.perf_counter() - start)
        start = time.perf_counter()
        subprocess.run(
            [str(ROOT / ".venv/bin/tacit"), "export", str(folder), "--format", fmt, "--rate",
             "1000", "--out", str(target)], check=True, capture_output=True,
        )  # fmt: skip
        cli = time.perf_counter() - start
        size = sum(p.stat().st_size for p in target.rglob("*")) if target.is_dir() else (
            target.stat().st_size)  # fmt: skip
        rows.append([fmt, str(len(sampled.t)), f"{best:.3f}", f"{cli:.2f}", f"{size / 1e6:.1f}"])
    return rows


def table(rows: list[list[str]]) -> str:
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", help="comma-separated built-in tasks (default all)")
    parser.add_argument("--payload", type=float, default=1.0, help="[kg] (default 1)")
    add_base_argument(parser)
    args = parser.parse_args()
    tasks = args.tasks.split(",") if args.tasks else [t for t in TASKS if t != "mixed"]
    if "carry_glass" not in tasks:
        tasks.append("carry_glass")  # the replay the export is timed on
    with tempfile.TemporaryDirectory() as work:
        keep = Path(work) / "carry_glass"
        print(f"Built-in tasks on the Panda with a {args.payload:g} kg payload")
        print(table(task_rows(tasks, args.payload, keep, args.base)))
        print()
        print("Export of carry_glass's optimised replay at 1000 Hz")
        print(table(export_rows(keep, Path(work))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
