"""replay.html cost against the replay length: scene build time, page write time, page size.

Both arms (Panda) replay the same number of samples at 30 Hz; no spec, no demo. Prints a table.
With ``--folder DIR`` (a ``tacit demo`` output folder: ``spec.json``, ``demo.csv`` and
``reconstruction/*.csv``), the page of that run instead: every method's arm, the spec and the
demo, as ``tacit reconstruct`` writes it (target: carry_glass's under 3 MB).
Run: ``.venv/bin/python benchmarks/viewer.py [--folder out/demo]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from tacit.reconstruction.viewer import build_replay_scene, write_replay_html
from tacit.robots.registry import load_robot


def folder_page(folder: Path) -> None:
    """The page of a ``tacit demo`` folder's reconstruction: build and write time, size."""
    from tacit.reconstruction.io import read_joint_csv

    robot = load_robot("panda")
    replays = {}
    for name in ("optimized", "cloned", "dmp", "keyframes"):
        path = folder / "reconstruction" / f"{name}.csv"
        if path.is_file():
            t, q, _ = read_joint_csv(path)
            replays[name] = (t, q)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        page = write_replay_html(out, robot, replays, folder / "spec.json", folder / "demo.csv")
        write = time.perf_counter() - start
        size = page.stat().st_size / 1e6
    print("| folder | arms | build + write [s] | page [MB] |")
    print("|---|---:|---:|---:|")
    print(f"| {folder} | {len(replays)} | {write:.2f} | {size:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, help="a tacit demo output folder")
    args = parser.parse_args()
    if args.folder:
        folder_page(args.folder)
        return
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
