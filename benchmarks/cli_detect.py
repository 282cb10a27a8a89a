"""`tacit detect` on a 10-minute 120 Hz demonstration (72,000 poses) with a point-cloud scene.

Target (issue 26): under 1.5 s CPU for the whole command (imports, reading the demo and the
PLY, detection, writing features.json). The demo is ``tacit simulate``'s wiping task at 120 Hz
played forwards and backwards in turn until it lasts 10 minutes (so it stays continuous), with
the simulated scene. Each run is a fresh process; the table gives its wall and CPU time (user +
system, the command and its children), median of ``--repeat`` runs, and the CPU of the command's
imports alone (``tacit detect --help``).

    .venv/bin/python benchmarks/cli_detect.py [--repeat 3] [--task wipe_table]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tacit.core.trajectory import Trajectory
from tacit.perception.synthetic import simulate
from tacit.perception.synthetic.scene import write_ply

DURATION = 600.0  # [s]
RATE = 120.0  # [Hz]
TARGET_CPU = 1.5  # [s]


def long_demo(task: str, folder: Path) -> tuple[Path, Path, int]:
    """(demo.csv, scene.ply, poses): the task forwards, backwards, forwards ... for 10 min."""
    sim = simulate(task, seed=0, rate=RATE, noise="default")
    demo = sim.demo
    t, pos, quat = demo.t - demo.t[0], demo.position, demo.quat
    step = float(np.median(np.diff(t)))
    pieces_t, pieces_p, pieces_q, offset, forward = [], [], [], 0.0, True
    while offset < DURATION:
        p, q = (pos, quat) if forward else (pos[::-1], quat[::-1])
        pieces_t.append(offset + t)
        pieces_p.append(p)
        pieces_q.append(q)
        offset += t[-1] + step
        forward = not forward
    tt = np.concatenate(pieces_t)
    keep = tt < DURATION
    traj = Trajectory(tt[keep], np.concatenate(pieces_p)[keep], np.concatenate(pieces_q)[keep])
    demo_path = folder / "demo.csv"
    traj.write(demo_path)
    scene = folder / "scene.ply"
    write_ply(scene, sim.scene_points)
    return demo_path, scene, int(keep.sum())


def timed(argv: list[str]) -> tuple[float, float]:
    """(wall [s], CPU [s]) of one fresh process running ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}): {done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--task", default="wipe_table")
    args = parser.parse_args()
    tacit = str(Path(sys.executable).with_name("tacit"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        demo, scene, n = long_demo(args.task, folder)
        detect = [tacit, "detect", str(demo), "--scene", str(scene)]
        detect += ["--out", str(folder / "features.json")]
        runs = [timed(detect) for _ in range(args.repeat)]
        imports = [timed([tacit, "detect", "--help"]) for _ in range(args.repeat)]
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    imp = statistics.median(r[1] for r in imports)
    print(f"tacit detect: {args.task} at {RATE:g} Hz for {DURATION:g} s ({n} poses) with its "
          f"scene, median of {args.repeat} (load {os.getloadavg()[0]:.1f})")  # fmt: skip
    print(f"{'what':<34}{'wall [s]':>10}{'CPU [s]':>10}{'target':>10}")
    print(f"{'tacit detect, whole command':<34}{wall:>10.2f}{cpu:>10.2f}{TARGET_CPU:>10.1f}")
    print(f"{'tacit detect --help (imports)':<34}{'':>10}{imp:>10.2f}{'':>10}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
