"""Load, validate and preprocess a 10-minute 120 Hz demonstration (72,000 poses).

Target (issue 2): under 0.5 s and under 200 MB. Prints a table; run with `make bench` or
`.venv/bin/python benchmarks/trajectory.py`.
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.trajectory import Trajectory


def make_demo(path: Path, n: int = 72_000, rate: float = 120.0) -> None:
    rng = np.random.default_rng(0)
    t = np.arange(n) / rate + rng.uniform(-0.1, 0.1, n) / rate
    pos = np.column_stack(
        [0.5 + 0.1 * np.sin(0.3 * t), 0.2 * np.cos(0.2 * t), 0.2 + 0.05 * np.sin(t)]
    )
    pos += rng.normal(0, 0.0015, pos.shape)
    quat = Rotation.from_rotvec(np.outer(np.sin(0.1 * t), [0.3, 0.2, 1.0])).as_quat()
    keep = rng.random(n) > 0.02  # dropped frames
    Trajectory(t[keep], pos[keep], quat[keep]).write(path)


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demo.csv"
        make_demo(path)
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t0 = time.perf_counter()
        traj = Trajectory.read(path)
        t1 = time.perf_counter()
        clean = traj.reject_glitches()
        t2 = time.perf_counter()
        uniform = clean.resample(120.0)
        t3 = time.perf_counter()
        uniform.kinematics()
        t4 = time.perf_counter()
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        tracemalloc.start()  # a second, traced pass for the allocation peak (tracing is slow)
        Trajectory.read(path).preprocess(120.0).kinematics()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rows = [
            ("read + validate CSV", t1 - t0),
            ("glitch rejection", t2 - t1),
            ("resample 120 Hz", t3 - t2),
            ("velocities (Savitzky-Golay)", t4 - t3),
            ("total", t4 - t0),
        ]
        print(f"trajectory benchmark: {len(traj)} poses over {traj.duration / 60:.1f} min\n")
        print(f"| {'step':<28} | {'time [s]':>9} |")
        print(f"|{'-' * 30}|{'-' * 11}|")
        for name, sec in rows:
            print(f"| {name:<28} | {sec:9.3f} |")
        print(
            f"\npeak allocations {peak / 2**20:.0f} MB; process max RSS {rss:.0f} MB "
            f"({rss - rss0:+.0f} MB over the imports)"
        )
        print(
            f"target: total < 0.5 s -> {'met' if rows[-1][1] < 0.5 else 'NOT met'}; "
            f"allocations < 200 MB -> {'met' if peak < 200 * 2**20 else 'NOT met'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
