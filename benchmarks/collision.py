"""Collisions: every built-in task x seeds x frames, every method, judged by coal.

For each task (default: every built-in task), seed and frame (``default``: the generated
world; ``moved``: the same world turned 90 deg about z and shifted, replayed with ``--base
auto``), the pipeline runs as a user would: ``tacit simulate`` (writing ``scene.json``, the true
obstacles), ``detect --scene scene.ply``, ``approve`` the task's relevant kinds (the ground
truth's), ``compile``, then ``reconstruct --scene scene.json --baselines all`` twice, with and
without ``--no-collisions``. One row per run and method: the samples in collision of all
judged, the minimum clearance [m], whether every approved constraint is held, and for the
optimiser the solve time [s] with and without the collision rows, their ratio and the rows laid
out. The summary: optimised runs in collision (target: none), the median solve-time ratio
(target: at most 3) and the runs where each baseline collides (reported, not avoided).

    .venv/bin/python benchmarks/collision.py                          # all tasks, 3 seeds, 2 frames
    .venv/bin/python benchmarks/collision.py --tasks carry_glass --seeds 1 --frames default
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TACIT = [sys.executable, "-m", "tacit.cli"]
MOVE = "0.3,-0.2,0,0,0,0.7071068,0.7071068"  # the world turned 90 deg about z and shifted


def run(args: list[str], check: bool = True) -> subprocess.CompletedProcess:
    out = subprocess.run([*TACIT, *args], capture_output=True, text=True)
    if check and out.returncode not in (0, 3):
        raise RuntimeError(f"tacit {' '.join(args)}: exit {out.returncode}: {out.stderr[-400:]}")
    return out


def prepare(folder: Path, task: str, seed: int, frame: str) -> None:
    from tacit.perception.synthetic import RELEVANT

    if (folder / "spec.json").is_file():
        return
    sim = ["simulate", task, "--out", str(folder), "--seed", str(seed), "--rate", "30"]
    run(sim + (["--move", MOVE] if frame == "moved" else []))
    run(["detect", str(folder / "demo.csv"), "--scene", str(folder / "scene.ply"),
         "--out", str(folder / "features.json")])  # fmt: skip
    run(["approve", str(folder / "features.json"), "--accept-kind", *RELEVANT.get(task, ()),
         "--out", str(folder / "approved.json")])  # fmt: skip
    run(["compile", str(folder / "approved.json"), "--out", str(folder / "spec.json")])


def reconstruct(folder: Path, frame: str, rows: bool) -> dict | None:
    out = folder / ("rows" if rows else "none")
    args = ["reconstruct", str(folder / "spec.json"), "--demo", str(folder / "demo.csv"),
            "--scene", str(folder / "scene.json"), "--baselines", "all", "--no-html",
            "--no-plots", "--out", str(out)]  # fmt: skip
    if frame == "moved":
        args += ["--base", "auto"]
    if not rows:
        args.append("--no-collisions")
    result = run(args, check=False)
    if result.returncode not in (0, 3):
        print(f"  {folder.name}: exit {result.returncode}: {result.stderr.strip()[-200:]}")
        return None
    return json.loads((out / "metrics.json").read_text())


def main() -> int:
    from tacit.perception.synthetic import TASKS

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--frames", nargs="+", default=["default", "moved"])
    p.add_argument("--work", type=Path, default=None, help="folder kept for the next run")
    a = p.parse_args()
    work = a.work or Path(tempfile.mkdtemp(prefix="tacit-collision-"))
    header = (f"{'task':<18} {'seed':>4} {'frame':<8} {'method':<10} {'collide':>9} "
              f"{'clear[m]':>9} {'held':>5} {'solve[s]':>9} {'no-rows':>8} {'ratio':>6} "
              f"{'rows':>6}")  # fmt: skip
    print(header)
    print("-" * len(header))
    ratios, colliding, baseline_hits, runs = [], [], {}, 0
    for task in a.tasks:
        for seed in range(a.seeds):
            for frame in a.frames:
                folder = work / f"{task}-{seed}-{frame}"
                try:
                    prepare(folder, task, seed, frame)
                except RuntimeError as err:
                    print(f"  {folder.name}: {err}")
                    continue
                with_rows, without = (
                    reconstruct(folder, frame, True),
                    reconstruct(folder, frame, False),
                )
                if with_rows is None:
                    continue
                runs += 1
                for method in with_rows["methods"]:
                    m = with_rows[method]
                    c = m.get("collisions") or {}
                    clear = c.get("min_clearance")
                    cells = [f"{c.get('samples', 0)}/{c.get('of', 0)}",
                             "n/a" if clear is None else f"{clear:.4f}",
                             f"{m['held']}/{m['total']}"]  # fmt: skip
                    extra = ["", "", "", ""]
                    if method == "optimized":
                        t_rows = m["solve_time"]
                        t_none = None if without is None else without["optimized"]["solve_time"]
                        ratio = t_rows / t_none if t_none else None
                        if ratio is not None:
                            ratios.append(ratio)
                        if c.get("samples"):
                            colliding.append(folder.name)
                        n_rows = (m.get("collision_rows") or {}).get("rows", 0)
                        extra = [f"{t_rows:.3g}", "n/a" if t_none is None else f"{t_none:.3g}",
                                 "n/a" if ratio is None else f"{ratio:.2f}",
                                 str(n_rows)]  # fmt: skip
                    elif c.get("samples"):
                        baseline_hits.setdefault(method, []).append(folder.name)
                    print(f"{task:<18} {seed:>4} {frame:<8} {method:<10} {cells[0]:>9} "
                          f"{cells[1]:>9} {cells[2]:>5} {extra[0]:>9} {extra[1]:>8} "
                          f"{extra[2]:>6} {extra[3]:>6}", flush=True)  # fmt: skip
    print()
    print(f"runs: {runs}; optimised runs in collision: {len(colliding)} (target 0)"
          + (f": {', '.join(colliding)}" if colliding else ""))  # fmt: skip
    if ratios:
        print(f"solve time with / without collision rows: median {statistics.median(ratios):.2f} "
              f"(target <= 3), max {max(ratios):.2f}")  # fmt: skip
    for method, hits in baseline_hits.items():
        print(f"{method} collides in {len(hits)} of {runs} runs")
    print(f"work folder: {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
