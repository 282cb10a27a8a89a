"""Feature detection on real demonstrations recorded by others: every set in the data folder's
``real/`` (found through ``tests/data.py``: ``$TACIT_DATA``, else beside the project); skipped,
saying why, when absent.

A set is a folder of demonstration CSVs, each with ``<demo>.labels.json``: the phases the
demonstrator declared (``phases``: ``t_start``, ``t_end``, ``applied``: the ids of the
constraints applied then). A constraint's declared span runs from the first to the last phase
that applies it. Per demo the table prints the candidates ``detect`` proposes (all kinds), how
many of them are phases (no ``parent``) and how many details (``--features`` lists each phase
with its details under it), and
per declared constraint the features that lie in its span (more than half of their duration
inside) and the best single feature's time IoU with the span (its kind in brackets).

For ``cairo_pouring`` (constraint 1: keep the cup upright, a 15 deg cone about one hand axis;
2: over the target cup, where the pour happens; 3: below a height limit) two checks of the
upright phase. ``one``: the best single phase has IoU >= 0.5 with the declared upright span.
``past``: how far past the pour the holds of the cup's upright axis reach [s] (0 when none
does): the upright axis is the object axis that points up (world +z) on average over the first
half of the declared upright span, its direction its mean there (from the data, not from the
button presses); the pour begins when that axis first tilts more than 30 deg from that
direction after the span's start; the holds are the orientation holds and the axis holds whose
axis lies within their cone (15 deg) of the upright axis, that start before the pour. (An axis
hold of the pour's own tilt axis during the pour is the pour, not a hold swallowing it.)

    .venv/bin/python benchmarks/real.py            # every set
    .venv/bin/python benchmarks/real.py --set cairo_pouring --features   # list each demo's
    .venv/bin/python benchmarks/real.py --config ramps.toml   # other detection settings

The summary also counts the candidates without the kinds that compile to no constraint
(``accelerating``, ``decelerating``, ``movement``: the rest is what the oracle's approval can put
in a spec).

``--replay [DEMO ...]`` (cairo_pouring, recorded in a Sawyer's base frame with the end effector's
own pose): each demo's pauses (``speed_below``) and upright holds (``axis_hold``) approved,
compiled and replayed on the Panda with ``--base auto --grasp ee``, as a user would from the
command line; per demo the constraints held by the independent check, IPOPT's wall time and
iterations, the base search's time and the whole reconstruct's wall time (default: p1_343af90c,
p3_1ba34737, p4_9f7dc47c; ``all``: every demo of the set).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from tacit.core.errors import InputError  # noqa: E402
from tacit.core.trajectory import Trajectory  # noqa: E402
from tacit.features.compile import FEATURE_TO_CONSTRAINT  # noqa: E402
from tacit.features.config import DetectionConfig  # noqa: E402
from tacit.features.detect import detect  # noqa: E402
from tacit.features.detectors.common import interval_iou  # noqa: E402
from tacit.features.io import KINDS as FEATURE_KINDS  # noqa: E402

from data import data_path, missing_reason, real_sets  # noqa: E402

NAMES = {"cairo_pouring": {1: "upright", 2: "over target", 3: "below height"}}
UPRIGHT = {"cairo_pouring": 1}  # the constraint that keeps the cup upright
UP = (0.0, 0.0, 1.0)  # the sets' world up (cairo: the Sawyer's base frame, the table below)
POUR_TILT = math.radians(30.0)  # [rad] the cup has begun to pour
MARGIN = 1.0  # [s]


def declared_spans(labels: dict) -> dict[int, tuple[float, float]]:
    """Constraint id -> (first start, last end) [s] of the phases that apply it."""
    spans: dict[int, tuple[float, float]] = {}
    for phase in labels["phases"]:
        for c in phase["applied"]:
            t0, t1 = spans.get(c, (phase["t_start"], phase["t_end"]))
            spans[c] = (min(t0, phase["t_start"]), max(t1, phase["t_end"]))
    return dict(sorted(spans.items()))


def pour_moment(traj: Trajectory, span: tuple[float, float]) -> tuple[float | None, np.ndarray]:
    """([s] when the cup's upright axis first tilts more than POUR_TILT from its direction over
    the first half of the declared upright span (None: never), that axis (3,), object frame)."""
    rot = traj.rotation
    half = (traj.t >= span[0]) & (traj.t <= 0.5 * (span[0] + span[1]))
    mean = rot[half].as_matrix().mean(axis=0)
    axis = mean.T @ np.asarray(UP, float)  # the object axis that points up there
    axis /= np.linalg.norm(axis)
    direction = mean @ axis
    direction /= np.linalg.norm(direction)
    tilt = np.arccos(np.clip(rot.apply(axis) @ direction, -1.0, 1.0))
    after = np.flatnonzero((traj.t >= span[0]) & (tilt > POUR_TILT))
    return (float(traj.t[after[0]]) if len(after) else None), axis


def upright_holds(features, axis: np.ndarray) -> list:
    """Orientation holds, and the axis holds of ``axis``: whose axis lies within their cone
    (``tolerance``) of it (a hold of another object axis keeps the cup at a tilt)."""
    return [
        f
        for f in features
        if f.kind == "orientation_hold"
        or (f.kind == "axis_hold" and abs(np.dot(f["axis"], axis)) >= math.cos(f["tolerance"]))
    ]


def inside(features, span) -> list:
    """Features more than half of whose duration lies in ``span``."""
    out = []
    for f in features:
        overlap = max(0.0, min(f.t_end, span[1]) - max(f.t_start, span[0]))
        if overlap > 0.5 * max(f.t_end - f.t_start, 1e-9):
            out.append(f)
    return out


def best(features, span) -> tuple[float, str]:
    if not features:
        return 0.0, "-"
    iou = interval_iou(np.array([[f.t_start, f.t_end] for f in features]), np.array([span]))[:, 0]
    k = int(np.argmax(iou))
    return float(iou[k]), features[k].kind


# the feature kinds that compile to no constraint (accelerating, decelerating, movement)
UNCOMPILED = tuple(k for k in FEATURE_KINDS if k not in FEATURE_TO_CONSTRAINT)


def run_set(folder: Path, show: bool, config: DetectionConfig | None = None) -> list[str]:
    name = folder.name
    names = NAMES.get(name, {})
    upright = UPRIGHT.get(name)
    demos = sorted(p for p in folder.glob("*.csv") if p.with_suffix(".labels.json").is_file())
    rows, counts, ones, swallowed, worst, kinds = [], [], 0, 0, 0.0, Counter()
    n_phases, n_details, phase_kinds = [], [], Counter()
    compiled = []  # candidates per demo whose kind compiles to a constraint
    spans_all = [
        declared_spans(json.loads(p.with_suffix(".labels.json").read_text())) for p in demos
    ]
    constraints = sorted({c for spans in spans_all for c in spans})
    head = f"{'demo':<14} {'s':>5} {'cand':>4} {'phase':>5} {'detail':>6}"
    for c in constraints:
        head += f" | {names.get(c, f'constraint {c}'):>12}: in  best IoU (kind)      "
    if upright is not None:
        head += " | one past[s]"
    rows.append(head)
    rows.append("-" * len(head))
    for path, spans in zip(demos, spans_all, strict=True):
        traj = Trajectory.read(path)
        found = detect(traj, config=config)
        counts.append(len(found))
        compiled.append(sum(f.kind not in UNCOMPILED for f in found))
        kinds.update(f.kind for f in found)
        phases = [f for f in found if f.parent is None]
        n_phases.append(len(phases))
        n_details.append(len(found) - len(phases))
        phase_kinds.update(f.kind for f in phases)
        row = f"{path.stem:<14} {traj.duration:5.1f} {len(found):>4} {len(phases):>5}"
        row += f" {len(found) - len(phases):>6}"
        for c in constraints:
            if c not in spans:
                row += f" | {'':>12}  {'':>2}  {'':<20}"
                continue
            iou, kind = best(found, spans[c])
            row += f" | {'':>12}  {len(inside(found, spans[c])):>2}  {iou:4.2f} ({kind:<17})"
        if upright is not None and upright in spans:
            span = spans[upright]
            iou, _ = best(phases, span)  # the upright phase as one phase
            ones += iou >= 0.5
            t_pour, axis = pour_moment(traj, span)
            past = 0.0
            if t_pour is not None:
                holds = [f for f in upright_holds(found, axis) if f.t_start < t_pour]
                past = max([0.0] + [f.t_end - t_pour for f in holds])
            swallowed += past > MARGIN
            worst = max(worst, past)
            row += f" | {'yes' if iou >= 0.5 else 'no':>3} {past:7.2f}"
        rows.append(row)
        if show:
            for f in phases:
                rows.append(f"    {f.id:<26} {f.t_start:7.2f} {f.t_end:7.2f}  {f.score:.2f}")
                for d in (g for g in found if g.parent == f.id):
                    rows.append(f"      {d.id:<24} {d.t_start:7.2f} {d.t_end:7.2f}  {d.score:.2f}")
    rows.append("")
    rows.append(
        f"{name}: {len(demos)} demos, candidates per demo median {np.median(counts):g} "
        f"(min {min(counts)}, max {max(counts)}); per kind, mean per demo: "
        + ", ".join(f"{k} {v / len(demos):.1f}" for k, v in kinds.most_common())
    )
    rows.append(
        f"{name}: without {' and '.join(UNCOMPILED)} (no constraint kind): candidates per demo "
        f"median {np.median(compiled):g} (min {min(compiled)}, max {max(compiled)})"
    )
    rows.append(
        f"{name}: phases per demo median {np.median(n_phases):g} (min {min(n_phases)}, max "
        f"{max(n_phases)}), details per demo median {np.median(n_details):g}; phases per kind, "
        "mean per demo: "
        + ", ".join(f"{k} {v / len(demos):.1f}" for k, v in phase_kinds.most_common())
    )
    if upright is not None:
        rows.append(
            f"{name}: upright phase as one phase (IoU >= 0.5) in {ones} of {len(demos)} "
            f"demos; demos whose upright hold reaches more than {MARGIN:g} s past the pour: "
            f"{swallowed} (furthest {worst:.2f} s)"
        )
    return rows


REPLAYED = ("p1_343af90c", "p3_1ba34737", "p4_9f7dc47c")


def replay_set(folder: Path, names: list[str]) -> list[str]:
    """Replay each named demo of ``folder`` on the Panda with the base chosen (see the module
    docstring), printing one table row per demo as it is done; returns the summary line."""
    import contextlib
    import io
    import tempfile
    import time

    from tacit.cli import main as cli

    def tacit(argv: list[str]) -> int:  # the command, its printed tables kept out of this one
        with contextlib.redirect_stdout(io.StringIO()):
            return cli(argv)

    names = [p.stem for p in sorted(folder.glob("*.csv"))] if names == ["all"] else names
    print(f"{'demo':14s} {'rc':>3s} {'held':>6s} {'solve s':>8s} {'iters':>6s} "
          f"{'search s':>9s} {'wall s':>7s}  base x, y, z [m], yaw [deg]", flush=True)  # fmt: skip
    solves = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            demo, out = folder / f"{name}.csv", Path(tmp) / name
            out.mkdir()
            features, approved, spec = out / "f.json", out / "a.json", out / "s.json"
            steps = (
                ["detect", str(demo), "--out", str(features)],
                ["approve", str(features), "--accept-kind", "speed_below", "axis_hold",
                 "--out", str(approved)],
                ["compile", str(approved), "--out", str(spec)],
            )  # fmt: skip
            if any(tacit(argv) != 0 for argv in steps):
                print(f"{name:14s} detect/approve/compile failed", flush=True)
                continue
            start = time.perf_counter()
            rc = tacit(["reconstruct", str(spec), "--base", "auto", "--grasp", "ee",
                        "--no-html", "--no-plots", "--out", str(out / "rec")])  # fmt: skip
            wall = time.perf_counter() - start
            if not (out / "rec" / "metrics.json").exists():
                print(f"{name:14s} {rc:3d} {'-':>6s} {'-':>8s} {'-':>6s} {'-':>9s} {wall:7.1f}",
                      flush=True)  # fmt: skip
                continue
            m = json.loads((out / "rec" / "metrics.json").read_text())
            o, base = m["optimized"], m["base"]
            yaw = math.degrees(2.0 * math.atan2(base[5], base[6]))
            solves.append(o["solve_time"])
            print(
                f"{name:14s} {rc:3d} {o['held']:>3d}/{o['total']:<2d} {o['solve_time']:8.2f} "
                f"{o['solver']['iterations']:6d} {m['placement']['search_time']:9.2f} "
                f"{wall:7.1f}  {base[0]:.3f}, {base[1]:.3f}, {base[2]:.3f}, {yaw:.1f}",
                flush=True,
            )
    if not solves:
        return ["no demo replayed"]
    return [f"solve time: median {np.median(solves):.2f} s, max {max(solves):.2f} s over "
            f"{len(solves)} of {len(names)} demos replayed"]  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", help="only this set (a folder name under real/)")
    parser.add_argument("--features", action="store_true", help="list each demo's features")
    parser.add_argument(
        "--config",
        help="detection settings for the detection table, TOML or YAML, as `tacit detect "
        "--config` reads (--replay runs tacit detect with its defaults)",
    )
    parser.add_argument(
        "--replay",
        nargs="*",
        metavar="DEMO",
        help="replay cairo_pouring demos on the Panda with --base auto --grasp ee (default: "
        f"{', '.join(REPLAYED)}; all: every demo) instead of the detection table",
    )
    args = parser.parse_args()
    reason = missing_reason("real")
    if reason:
        print(f"skipped: {reason}")
        return 0
    sets = [p for p in real_sets() if args.set in (None, p.name)]
    if not sets:
        print(f"skipped: no set {args.set!r} under {data_path('real')}")
        return 0
    if args.replay is not None:
        reason = missing_reason("real", "cairo_pouring")
        if reason:
            print(f"skipped: {reason}")
            return 0
        folder = data_path("real", "cairo_pouring")
        print("## cairo_pouring replayed on the Panda, --base auto --grasp ee")
        print("\n".join(replay_set(folder, args.replay or list(REPLAYED))))
        return 0
    try:
        config = DetectionConfig.load(args.config) if args.config else None
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for folder in sets:
        print(f"## {folder.name}")
        print("\n".join(run_set(folder, args.features, config)))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
