"""Pixels to features: every built-in task filmed by the virtual camera, tracked, then detected.

For each task: ``tacit simulate TASK --video`` (the demonstration rendered at 640x480, 30 fps,
default nuisances), the ``tacit track`` command it prints, ``tacit detect`` on the tracked
trajectory and on the noise-free truth (``truth.csv``), and ``tacit evaluate`` of both against
the ground-truth labels. The commands run as subprocesses (nothing imports the CLI package).

Run: ``.venv/bin/python benchmarks/tracking_features.py [--tasks a,b] [--seed N]`` (about three
minutes for all nine tasks on the shared machine).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

TASKS = (
    "checkout_scan",
    "carry_glass",
    "wipe_table",
    "write_board",
    "pour",
    "shake_bottle",
    "turn_knob",
    "open_door",
    "mixed",
)


def tacit(*args: str) -> str:
    """Run ``tacit ARGS`` (this interpreter's package) and return its stdout; fail loudly."""
    env = {**os.environ, "TACIT_QUIET": "1"}
    done = subprocess.run(
        [sys.executable, "-m", "tacit", *args], capture_output=True, text=True, env=env
    )
    if done.returncode != 0:
        raise SystemExit(f"tacit {' '.join(args)} failed:\n{done.stderr}")
    return done.stdout


def scores(labels: Path, features: Path) -> tuple[int, int, int, str]:
    total = json.loads(tacit("evaluate", "--truth", str(labels), str(features), "--json"))
    t = total["total"]
    f1 = "-" if t["f1"] is None else f"{100.0 * t['f1']:.1f}"
    return t["tp"], t["fp"], t["fn"], f1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="tacit-pixels-"))
    print("features from tracked video vs from the true trajectory (TP FP FN F1 over all kinds)")
    head = ("task", "frames with tag", "tracked TP FP FN F1", "truth TP FP FN F1")
    print(f"{head[0]:14s} {head[1]:>16s} {head[2]:>22s} {head[3]:>20s}")
    for task in args.tasks.split(","):
        out = root / task
        sim = tacit("simulate", task, "--out", str(out), "--video", "--seed", str(args.seed))
        command = next(line for line in sim.splitlines() if "track it:" in line)
        track_args = shlex.split(command.split("track it:", 1)[1])[1:]  # drop "tacit"
        summary = tacit(*track_args)
        seen = next(line for line in summary.splitlines() if line.startswith("object tag:"))
        seen = seen.split("(", 1)[1].split(")", 1)[0]
        rows = []
        for name in ("tracked", "truth"):
            features = out / f"features_{name}.json"
            tacit(
                "detect",
                str(out / f"{name}.csv"),
                "--scene",
                str(out / "scene.ply"),
                "--out",
                str(features),
            )
            tp, fp, fn, f1 = scores(out / "labels.json", features)
            rows.append(f"{tp:3d} {fp:3d} {fn:3d} {f1:>6s}")
        print(f"{task:14s} {seen:>16s} {rows[0]:>22s} {rows[1]:>20s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
