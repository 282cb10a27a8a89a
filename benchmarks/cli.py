"""The time a user waits: each verb of the command line, as a user runs it, cold and warm.

Every verb runs as a subprocess of ``.venv/bin/tacit`` (imports, reading, the work, the outputs:
what the user waits for). The wall time is the subprocess's, the CPU time its user + system time
(``resource.getrusage`` of the children). ``cold`` is the first run of a verb in this benchmark
(the operating system's file cache may still hold the libraries from an earlier process),
``warm`` the same command run again at once. The ``parts`` column is the wall-time line that
``tacit reconstruct`` ends with (build, solve, metrics, outputs, ...).

Rows:

- simulate, detect (with the scene), approve, compile: the built-in ``carry_glass`` (seed 0, the
  pipeline of ``tacit demo``);
- reconstruct of carry_glass with every output, and with ``--no-html --no-plots``;
- reconstruct after the waypoint moved by 2 cm, ``--warm-start`` from the previous run (its
  solve time is the ``solve`` part);
- with the real data present (``TACIT_DATA``, ``tests/data.py``), a cairo pouring demo replayed
  with ``--base auto --grasp ee``: the median wall time over ``--repeat`` runs.

Targets (issue 26): reconstruct of carry_glass warm under 2 s and cold under 5 s, outputs
included; the warm-started re-solve under 0.2 s; the cairo replay under 3 s (median of 15).

    .venv/bin/python benchmarks/cli.py [--repeat 15] [--skip-real]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
TACIT = ROOT / ".venv" / "bin" / "tacit"
CAIRO_DEMO = "p1_343af90c"


def run(argv: list[str]) -> tuple[float, float, int, str]:
    """(wall [s], CPU [s], exit code, the wall-time line or '') of ``tacit ARGV``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [str(TACIT), *argv], capture_output=True, text=True, env={**os.environ, "TACIT_QUIET": "1"}
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode not in (0, 3):
        sys.stderr.write(f"tacit {' '.join(argv)} exited {done.returncode}: {done.stderr}\n")
    parts = next((x for x in done.stdout.splitlines() if x.startswith("wall time ")), "")
    return wall, cpu, done.returncode, parts.split(": ", 1)[-1] if parts else ""


def row(name: str, argv: list[str], warm: bool = True) -> None:
    """One line per run: cold, then warm (the same command again)."""
    for when in ("cold", "warm") if warm else ("cold",):
        wall, cpu, rc, parts = run(argv)
        print(f"{name:34s} {when:5s} {wall:7.2f} {cpu:7.2f} {rc:3d}  {parts}", flush=True)


def moved_waypoint(spec_path: Path, out: Path, shift: float = 0.02) -> Path:
    """A copy of the spec with its first waypoint moved by ``shift`` [m] along x."""
    spec = json.loads(spec_path.read_text())
    waypoint = next(c for c in spec["constraints"] if c["kind"] == "waypoint")
    waypoint["position"][0] += shift
    out.write_text(json.dumps(spec, indent=1))
    return out


def carry_glass(tmp: Path) -> None:
    d = tmp / "carry_glass"
    spec, demo = d / "spec.json", d / "demo.csv"
    row("simulate carry_glass", ["simulate", "carry_glass", "--out", str(d), "--seed", "0"])
    row("detect (scene)", ["detect", str(demo), "--scene", str(d / "scene.ply"),
                           "--out", str(d / "features.json")])  # fmt: skip
    from tacit.perception.synthetic import RELEVANT

    row("approve (the task's kinds)", ["approve", str(d / "features.json"), "--accept-kind",
                                       *RELEVANT["carry_glass"],
                                       "--out", str(d / "approved.json")])  # fmt: skip
    row("compile", ["compile", str(d / "approved.json"), "--out", str(spec)])
    common = [str(spec), "--demo", str(demo)]
    row("reconstruct, all outputs", ["reconstruct", *common, "--out", str(d / "rec")])
    row("reconstruct --no-html --no-plots",
        ["reconstruct", *common, "--no-html", "--no-plots", "--out", str(d / "bare")])  # fmt: skip
    moved = moved_waypoint(spec, d / "moved.json")
    row("reconstruct, waypoint +2 cm, warm",
        ["reconstruct", str(moved), "--demo", str(demo), "--no-html", "--no-plots",
         "--warm-start", str(d / "bare"), "--out", str(d / "moved")], warm=False)  # fmt: skip


def cairo(tmp: Path, repeat: int) -> None:
    from data import data_path, missing_reason

    reason = missing_reason("real", "cairo_pouring")
    if reason:
        print(f"cairo pouring replay skipped: {reason}")
        return
    demo = data_path("real", "cairo_pouring") / f"{CAIRO_DEMO}.csv"
    d = tmp / "cairo"
    d.mkdir()
    steps = (
        ["detect", str(demo), "--out", str(d / "f.json")],
        ["approve", str(d / "f.json"), "--accept-kind", "speed_below", "axis_hold",
         "--out", str(d / "a.json")],
        ["compile", str(d / "a.json"), "--out", str(d / "s.json")],
    )  # fmt: skip
    for argv in steps:
        if run(argv)[2] != 0:
            print("cairo pouring: detect/approve/compile failed")
            return
    argv = ["reconstruct", str(d / "s.json"), "--base", "auto", "--grasp", "ee", "--no-html",
            "--no-plots", "--out", str(d / "rec")]  # fmt: skip
    walls, cpus = [], []
    for _ in range(repeat):
        wall, cpu, _, parts = run(argv)
        walls.append(wall)
        cpus.append(cpu)
    print(f"{'cairo ' + CAIRO_DEMO + ' --base auto':34s} {'med':5s} {np.median(walls):7.2f} "
          f"{np.median(cpus):7.2f}      median of {repeat}; last: {parts}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=15, help="cairo replays (default 15)")
    parser.add_argument("--skip-real", action="store_true", help="no cairo replay")
    args = parser.parse_args()
    print(f"{'verb':34s} {'run':5s} {'wall s':>7s} {'cpu s':>7s} {'rc':>3s}  parts")
    with tempfile.TemporaryDirectory() as tmp:
        carry_glass(Path(tmp))
        if not args.skip_real:
            cairo(Path(tmp), args.repeat)


if __name__ == "__main__":
    main()
