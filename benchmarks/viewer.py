"""replay.html cost against the replay length: scene build time, page write time, page size.

Both arms (Panda) replay the same number of samples at 30 Hz; no spec, no demo. Prints a table.
With ``--folder DIR`` (a ``tacit demo`` output folder: ``spec.json``, ``demo.csv`` and
``reconstruction/*.csv`` and ``metrics.json``), the outputs of that run instead, as ``tacit
reconstruct`` writes them in a process that has not drawn any yet (the page, then the plots;
meshcat's and matplotlib's imports included): every method's arm, the spec and the demo
(target: carry_glass's page under 3 MB), wall and CPU time of each. With ``--open PAGE ...``
(a ``replay.html`` written already), how long headless Chromium (SwiftShader WebGL, as the
browser test) takes from navigation to the first frame WebGL drew (the page's
``performance.now()`` then; target under 30 s), best and worst of ``--runs``; needs
``selenium``, ``chromium`` and ``chromedriver``.
Run: ``.venv/bin/python benchmarks/viewer.py [--folder out/demo] [--open PAGE ...]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from tacit.robots.registry import load_robot


def folder_page(folder: Path) -> None:
    """The outputs of a ``tacit demo`` folder's reconstruction: the page (build and write
    time, size) and the plots, each timed from its first import."""
    import pinocchio as pin

    import tacit.reconstruction.reconstruct  # noqa: F401 - what the command has imported
    from tacit.core.fileio import read_json
    from tacit.core.trajectory import Trajectory
    from tacit.reconstruction.io import read_joint_csv

    rec = folder / "reconstruction"
    metrics = read_json(rec / "metrics.json") if (rec / "metrics.json").is_file() else None
    robot = load_robot("panda")
    if metrics is not None:
        # [x, y, z, qx, qy, qz, qw] as metrics.json keeps them
        base, grasp = (pin.XYZQUATToSE3(np.asarray(metrics[k], float)) for k in ("base", "grasp"))
        robot = robot.placed(base, grasp)
    robot.collision_model  # noqa: B018 - read before the outputs (the collision judge)
    replays = {}
    for name in ("optimized", "cloned", "dmp", "keyframes"):
        path = rec / f"{name}.csv"
        if path.is_file():
            t, q, _ = read_joint_csv(path)
            replays[name] = (t, q)
    demo = Trajectory.read(folder / "demo.csv")
    with tempfile.TemporaryDirectory() as out:
        wall, cpu = time.perf_counter(), time.process_time()
        from tacit.reconstruction.viewer import write_replay_html

        page = write_replay_html(out, robot, replays, folder / "spec.json", demo)
        page_wall, page_cpu = time.perf_counter() - wall, time.process_time() - cpu
        size = page.stat().st_size / 1e6
        wall, cpu = time.perf_counter(), time.process_time()
        from tacit.reconstruction.plots import plot_reconstruction

        plot_reconstruction(out, robot, replays, folder / "spec.json", demo, metrics)
        plots_wall, plots_cpu = time.perf_counter() - wall, time.process_time() - cpu
    print("| folder | arms | page: build + write [s] wall / CPU | page [MB] | "
          "plots [s] wall / CPU |")  # fmt: skip
    print("|---|---:|---:|---:|---:|")
    print(f"| {folder} | {len(replays)} | {page_wall:.2f} / {page_cpu:.2f} | {size:.2f} | "
          f"{plots_wall:.2f} / {plots_cpu:.2f} |")  # fmt: skip


def browser():
    import shutil

    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or shutil.which("chromium-browser")
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--use-gl=angle",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--window-size=800,600",
    ):
        options.add_argument(arg)  # fmt: skip
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)


_FIRST_FRAME = """return (typeof viewer !== "undefined" && viewer.renderer.info.render.frame > 0)
  ? [performance.now(), viewer.renderer.info.render.triangles] : null;"""


def draw_times(pages: list[Path], runs: int) -> None:
    """[s] navigation -> the first frame drawn, per page: best and worst of ``runs`` loads."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver = browser()
    print("| page | size [MB] | first frame [s] best / worst | triangles |")
    print("|---|---:|---:|---:|")
    try:
        for page in pages:
            times, triangles = [], 0
            for _ in range(runs):
                driver.get("about:blank")
                driver.get(page.resolve().as_uri())
                drawn = WebDriverWait(driver, 120, poll_frequency=0.02).until(
                    lambda d: d.execute_script(_FIRST_FRAME)
                )
                times.append(drawn[0] / 1000)
                triangles = int(drawn[1])
            size = page.stat().st_size / 1e6
            print(f"| {page} | {size:.2f} | {min(times):.2f} / {max(times):.2f} | {triangles} |")
    finally:
        driver.quit()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, help="a tacit demo output folder")
    parser.add_argument("--open", type=Path, nargs="+", help="replay.html pages to draw")
    parser.add_argument("--runs", type=int, default=3, help="loads per page (--open)")
    args = parser.parse_args()
    if args.folder or args.open:
        if args.folder:
            folder_page(args.folder)
        if args.open:
            draw_times(args.open, args.runs)
        return
    from tacit.reconstruction.viewer import build_replay_scene, write_replay_html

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
