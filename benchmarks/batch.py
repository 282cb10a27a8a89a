"""``tacit batch`` against a shell loop of ``tacit detect`` on the same generated demos.

Generates N demo folders (``tacit simulate``'s layout: the built-in tasks in turn, seeds counting
up, 30 Hz, default noise; kept in ``--work`` for the next run), then times, as subprocesses:

- the shell loop ``for d in DATASET/*/; do tacit detect $d/demo.csv --scene $d/scene.ply
  --out ...; done`` (one process per demo: every demo pays the imports);
- ``tacit batch DATASET --out DIR --workers 1`` and ``--workers 2`` (one Dask worker process
  per core; the time includes starting the cluster);
- the rerun of the last one (every demo current: nothing to do but hash the inputs);
- ``--workers 2`` on the first 25, 50, 100, ... demos: how wall time grows with the dataset.

Peak memory: the largest ``tacit detect`` process of the loop (``getrusage`` of the children),
and each Dask worker's peak as ``summary.json`` records it. The detections of the loop and of
batch are compared (same features in every demo).

    .venv/bin/python benchmarks/batch.py                 # 200 demos
    .venv/bin/python benchmarks/batch.py --demos 40      # quick look
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from tacit.commands._pipeline import write_simulation  # noqa: E402
from tacit.core.progress import progress  # noqa: E402
from tacit.perception.synthetic import TASKS  # noqa: E402


def generate(dataset: Path, n: int, rate: float) -> list[Path]:
    """``n`` demo folders in ``dataset`` (reused when already there)."""
    folders = []
    todo = []
    for i in range(n):
        task = list(TASKS)[i % len(TASKS)]
        folder = dataset / f"{i:03d}_{task}"
        folders.append(folder)
        if not (folder / "labels.json").is_file():
            todo.append((task, folder, i // len(TASKS)))
    for task, folder, seed in progress(todo, "simulate"):
        write_simulation(task, folder, seed, rate, "default", False)
    return folders


def env() -> dict[str, str]:
    old = os.environ.get("PYTHONPATH")
    path = os.pathsep.join([str(ROOT)] + ([old] if old else []))
    return {**os.environ, "PYTHONPATH": path, "TACIT_QUIET": "1"}


def shell_loop(folders: list[Path], out: Path) -> tuple[float, float]:
    """Wall time [s] and the largest child's peak memory [MB] of the ``tacit detect`` loop."""
    listing = out.parent / "loop.txt"
    listing.write_text("\n".join(str(f) for f in folders) + "\n")
    script = (
        f'while read -r d; do "{sys.executable}" -m tacit detect "$d/demo.csv" '
        f'--scene "$d/scene.ply" --out "{out}/$(basename "$d")/features.json" >/dev/null '
        f'|| exit 1; done < "{listing}"'
    )
    start = time.perf_counter()
    subprocess.run(["bash", "-c", script], env=env(), check=True)
    seconds = time.perf_counter() - start
    return seconds, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0


def batch(dataset: Path, out: Path, workers: int) -> tuple[float, dict]:
    """Wall time [s] of ``tacit batch`` and its summary."""
    start = time.perf_counter()
    argv = [sys.executable, "-m", "tacit", "batch", str(dataset), "--out", str(out)]
    done = subprocess.run(
        argv + ["--workers", str(workers)], env=env(), capture_output=True, text=True
    )
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"tacit batch failed ({done.returncode}): {done.stderr.strip()}")
    return seconds, json.loads((out / "summary.json").read_text())


def same_features(folders: list[Path], a: Path, b: Path) -> int:
    """How many demos have the same detections in both output folders."""
    same = 0
    for f in folders:
        x = json.loads((a / f.name / "features.json").read_text())
        y = json.loads((b / f.name / "features.json").read_text())
        same += x["features"] == y["features"] and x["parameters"] == y["parameters"]
    return same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demos", type=int, default=200, help="number of demos (200)")
    parser.add_argument("--rate", type=float, default=30.0, help="tracker rate [Hz] (30)")
    parser.add_argument(
        "--work", type=Path, help="folder for the dataset and outputs (default: a temp folder)"
    )
    parser.add_argument("--no-loop", action="store_true", help="skip the shell loop")
    args = parser.parse_args()
    work = args.work or Path(tempfile.gettempdir()) / "tacit-bench-batch"
    dataset = work / f"dataset_{args.demos}_{args.rate:g}hz"
    folders = generate(dataset, args.demos, args.rate)
    runs = work / "runs"
    shutil.rmtree(runs, ignore_errors=True)
    runs.mkdir(parents=True)
    n = len(folders)
    print(f"{n} demos ({', '.join(TASKS)} in turn; {args.rate:g} Hz, noise default, scene.ply)")
    print(f"machine: {os.cpu_count()} cores, shared with other work: timings are noisy\n")

    rows = []
    loop_out = runs / "loop"
    if not args.no_loop:
        seconds, memory = shell_loop(folders, loop_out)
        rows.append(("shell loop of tacit detect", seconds, f"{memory:.0f} (largest process)"))
    results = {}
    for workers in (1, 2):
        seconds, summary = batch(dataset, runs / f"batch{workers}", workers)
        peaks = summary["workers"]["peak_memory_mb"].values()
        results[workers] = (seconds, summary)
        text = ", ".join(f"{m:.0f}" for m in peaks)
        rows.append((f"tacit batch --workers {workers}", seconds, text))
    seconds, summary = batch(dataset, runs / "batch2", 2)
    assert summary["demos"]["reused"] == n, summary["demos"]
    rows.append(("rerun, every demo current", seconds, "- (starts no cluster)"))

    head = f"{'run':<36}{'wall [s]':>10}{'demos/s':>10}{'vs loop':>9}  peak memory per worker [MB]"
    print(head)
    print("-" * len(head))
    loop = rows[0][1] if not args.no_loop else None
    for name, seconds, memory in rows:
        speedup = f"{loop / seconds:8.2f}x" if loop and name.startswith(("shell", "tacit")) else "-"
        print(f"{name:<36}{seconds:>10.1f}{n / seconds:>10.2f}{speedup:>9}  {memory}")
    print("(tacit batch: wall time of the whole command, cluster start and summary included)")
    if not args.no_loop:
        same = same_features(folders, loop_out, runs / "batch2")
        print(f"\nsame detections as the loop: {same}/{n} demos")
    total = results[2][1]["total"]
    print(
        f"over the set: TP {total['tp']} FP {total['fp']} FN {total['fn']}, F1 "
        f"{100 * total['f1']:.1f} %; failed demos: {results[2][1]['demos']['failed']}"
    )

    print("\nwall time against the number of demos (tacit batch --workers 2, fresh output)")
    print(f"{'demos':>6}{'wall [s]':>10}{'demos/s':>10}{'s/demo':>9}")
    sizes = sorted({s for s in (25, 50, 100, n) if s <= n})
    for size in sizes:
        listing = runs / f"first{size}.txt"
        listing.write_text("\n".join(str(f) for f in folders[:size]) + "\n")
        seconds, _ = batch(listing, runs / f"scale{size}", 2)
        print(f"{size:>6}{seconds:>10.1f}{size / seconds:>10.2f}{seconds / size:>9.3f}")


if __name__ == "__main__":
    main()
