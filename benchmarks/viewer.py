"""replay.html cost against the replay length: scene build time, page write time, page size.

Both arms (Panda) replay the same number of samples at 30 Hz; no spec, no demo. Prints a table.
Run: ``.venv/bin/python benchmarks/viewer.py``.
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from tacit.reconstruction.viewer import build_replay_scene, write_replay_html
from tacit.robots.registry import load_robot


def main() -> None:
    robot = load_robot("panda")
    print("| samples per arm | duration [s] | build [s] | write [s] | page [MB] |")
    print("|---:|---:|---:|---:|---:|")
    for n in (50, 200, 800, 3200):
        t = np.arange(n) / 30.0
        wave = np.sin(2 * np.pi * t / 5.0)[:, None] * np.array([0.4, 0.2, 0, 0.3, 0, 0.2, 0])
        q_opt, q_cl = robot.q_home + wave, robot.q_home - wave
        start = time.perf_counter()
        replays = {"optimized": (t, q_opt), "cloned": (t, q_cl)}
        build_replay_scene(robot, replays)
        build = time.perf_counter() - start
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            page = write_replay_html(out, robot, replays)
            write = time.perf_counter() - start
            size = page.stat().st_size / 1e6
        print(f"| {n} | {t[-1]:.1f} | {build:.2f} | {write:.2f} | {size:.1f} |")


if __name__ == "__main__":
    main()
