"""Time to extract planar surfaces from each real cloud (real data ``pointclouds/``, found through
``tests/data.py``: ``$TACIT_DATA``) and from a generated table scene; prints a table (median of
``--repeat`` runs after one warm-up run). Without the real data only the generated scene runs.

    .venv/bin/python benchmarks/surfaces.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from tacit.perception.surfaces import (
    SurfaceConfig,
    cloud_from_rgbd,
    extract,
    read_cloud,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from data import data_path, missing_reason  # noqa: E402


def generated(seed: int = 0) -> np.ndarray:
    """A 0.7 x 0.9 m table at z = 0 and a 0.6 x 0.55 m board, 20000 points / m^2, 2 mm noise."""
    rng = np.random.default_rng(seed)
    table = np.column_stack(
        [rng.uniform(0.2, 0.9, 12600), rng.uniform(-0.45, 0.45, 12600), rng.normal(0, 0.002, 12600)]
    )
    board = np.column_stack(
        [
            0.8 + rng.normal(0, 0.002, 6600),
            rng.uniform(-0.3, 0.3, 6600),
            rng.uniform(0.05, 0.6, 6600),
        ]
    )
    return np.concatenate([table, board])


def clouds() -> list[tuple[str, np.ndarray, tuple[float, float, float] | None]]:
    out = [("generated table + board", generated(), None)]
    if reason := missing_reason("pointclouds", "pcl"):
        print(f"skipped the PCL clouds: {reason}")
    for path in sorted(data_path("pointclouds", "pcl").glob("*.pcd")):
        points, viewpoint = read_cloud(path)
        out.append((f"pcl/{path.name}", points, viewpoint))
    if reason := missing_reason("pointclouds", "open3d"):
        print(f"skipped the TUM desk: {reason}")
        return out
    tum = data_path("pointclouds", "open3d")
    cloud = cloud_from_rgbd(
        tum / "TUM_color.png", tum / "TUM_depth.png", tum / "camera_primesense.json", 5000.0
    )
    out.append(("open3d/TUM desk (RGB-D)", np.asarray(cloud.points), (0.0, 0.0, 0.0)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    header = (
        f"{'cloud':<48} {'points':>8} {'planes':>6} {'largest':>8} {'thr [mm]':>8} {'time [s]':>8}"
    )
    scenes = clouds()  # prints what it skipped, before the table
    print(header)
    print("-" * len(header))
    for name, points, viewpoint in scenes:
        config = SurfaceConfig(viewpoint=viewpoint)
        extract(points, config)  # warm-up
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            state = extract(points, config)
            times.append(time.perf_counter() - start)
        largest = state.surfaces[0].points / len(points) if state.surfaces else 0.0
        print(
            f"{name:<48} {len(points):>8} {len(state.surfaces):>6} {largest:>8.1%} "
            f"{state.threshold * 1e3:>8.1f} {np.median(times):>8.3f}"
        )


if __name__ == "__main__":
    main()
