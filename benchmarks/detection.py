"""Feature detection against generator ground truth, beside the paper's figures; and timing.

For every built-in task, tracker rate (30, 60, 120 Hz) and seed, a demonstration is simulated
(``perception.synthetic``), labelled by definition on its noise-free motion (``features.truth``,
with the scene's true planes), detected from the tracker's noisy view with the surfaces extracted
from the scene's point cloud (``perception.surfaces``; ``--true-surfaces`` uses the true planes)
and scored with the contract's matching rule (``features.evaluate``). Counts are summed per noise
level; the table prints precision / recall / F1 per kind beside the paper's (its "accuracy" is
recall). A second table gives surface contact per task, among them the tilted tables
(``wipe_tilted``, 5-50 deg) and the leaning boards and walls (``write_easel``, 50-90 deg). The
timing rows run every detector on one long 120 Hz demo with a scene (after start-up, without
file I/O) for 2.5, 5 and 10 minutes, to show the cost is linear in length.

    .venv/bin/python benchmarks/detection.py            # 132 demos per noise level
    .venv/bin/python benchmarks/detection.py --seeds 1  # quick look
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from tacit.core.progress import progress  # noqa: E402
from tacit.features.config import DetectionConfig  # noqa: E402
from tacit.features.detect import detect, detect_signals  # noqa: E402
from tacit.features.detectors.signals import prepare  # noqa: E402
from tacit.features.evaluate import KindScore, evaluate  # noqa: E402
from tacit.features.io import KINDS, Feature  # noqa: E402
from tacit.features.truth import label  # noqa: E402
from tacit.perception.surfaces import extract_surfaces  # noqa: E402
from tacit.perception.synthetic import TASKS, MotionBuilder, simulate  # noqa: E402
from tacit.perception.synthetic.noise import noise_model, observe  # noqa: E402
from tacit.perception.synthetic.scene import table  # noqa: E402

RATES = (30.0, 60.0, 120.0)
LEVELS = ("none", "default", "high")
# the paper's Tables 1-6: (precision, recall) in %, None where not reported
PAPER = {
    "intermediary_point": (84.3, 79.4),
    "surface_proximity": (None, 90.6),
    "speed_below": (None, 83.3),
    "constant_speed": (None, 63.6),
    "accelerating": (None, 44.4),
    "decelerating": (None, 44.4),
    "constant_angular_velocity": (None, 54.5),
}


def run_level(
    level: str, seeds: int, true_surfaces: bool = False
) -> tuple[dict[str, KindScore], int, list[str], dict[str, list[float]], dict[str, KindScore]]:
    """Summed scores over tasks x rates x seeds at one noise level, the failing cases, the
    detectors' scores of true and false positives, and surface contact per task."""
    total = {k: KindScore(k) for k in KINDS}
    contact = {task: KindScore("surface_proximity") for task in TASKS}
    confidence: dict[str, list[float]] = {"TP": [], "FP": []}
    cases = [(task, rate, seed) for task in TASKS for rate in RATES for seed in range(seeds)]
    misses: list[str] = []
    for task, rate, seed in progress(cases, f"detection {level}"):
        demo = simulate(task, seed=seed, rate=rate, noise=level)
        truth = [Feature.from_dict(f) for f in label(demo.clean, demo.surfaces, demo.segments)]
        surfaces = demo.surfaces if true_surfaces else extract_surfaces(demo.scene_points)
        found = detect(demo.demo, surfaces)
        by_id = {f.id: f.score for f in found}
        for kind, score in evaluate(truth, found).items():
            total[kind].add(score)
            if kind == "surface_proximity":
                contact[task].add(score)
            confidence["TP"] += [by_id[m.detection] for m in score.matches if not m.optional]
            confidence["FP"] += [by_id[i] for i in score.false_positives]
            if score.fp or score.fn:
                misses.append(f"{task} {rate:g} Hz seed {seed}: {kind} FP {score.fp} FN {score.fn}")
    return total, len(cases), misses, confidence, contact


def contact_text(contacts: dict[str, dict[str, KindScore]]) -> str:
    """Surface contact per task with contact (the tilted table and leaning board scenes)."""
    tasks = [t for t in TASKS if any(c[t].truth for c in contacts.values())]
    cell = f"{'TP/FP/FN':>9} {'P':>5} {'R':>5} {'F1':>5}"
    lines = [
        f"{'surface contact':<16}" + "".join(f" | {level:^{len(cell)}}" for level in contacts),
        f"{'task':<16}" + f" | {cell}" * len(contacts),
    ]
    for task in tasks:
        row = f"{task:<16}"
        for scores in contacts.values():
            c = scores[task]
            counts = f"{c.tp}/{c.fp}/{c.fn}"
            row += f" | {counts:>9} {_pct(c.precision)} {_pct(c.recall)} {_pct(c.f1)}"
        lines.append(row)
    return "\n".join(lines)


def _pct(x: float | None) -> str:
    return "  -  " if x is None else f"{100 * x:5.1f}"


def table_text(results: dict[str, tuple[dict[str, KindScore], int]]) -> str:
    head = f"{'kind':<26} {'paper P / R':>13}"
    sub = f"{'':<26} {'[%]':>13}"
    for level, (_, n) in results.items():
        head += f" | {f'{level} ({n} demos)':^30}"
        sub += f" | {'TP/FP/FN':>11} {'P':>5} {'R':>5} {'F1':>5}"
    lines = [head, sub, "-" * len(head)]
    for kind in KINDS:
        p, r = PAPER.get(kind, (None, None))
        paper = f"{'-' if p is None else p:>5} / {'-' if r is None else r:<5}"
        row = f"{kind:<26} {paper:>13}"
        for scores, _ in results.values():
            s = scores[kind]
            counts = f"{s.tp}/{s.fp}/{s.fn}"
            row += f" | {counts:>11} {_pct(s.precision)} {_pct(s.recall)} {_pct(s.f1)}"
        lines.append(row)
    return "\n".join(lines)


def long_demo(minutes: float, seed: int = 0):
    """A ``minutes`` long demo at 120 Hz (default noise): reaches, lines, pauses, rotations,
    shakes and wiping circles in a random order, on the default table."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([0.32, -0.28, 0.08]), np.array([0.68, 0.28, 0.45])
    m = MotionBuilder(rng.uniform(lo, hi))
    m.dwell(1.0)
    while m.time < minutes * 60.0 - 5.0:
        m.reach(rng.uniform(lo, hi), rng.uniform(1.2, 2.0))
        skill = rng.integers(5)
        if skill == 0:
            m.dwell(rng.uniform(1.2, 3.0))
        elif skill == 1:
            target = np.clip(m.position + rng.normal(0, 0.15, 3), lo, hi)
            m.line(target, speed=rng.uniform(0.04, 0.2))
        elif skill == 2:
            m.rotate(rng.normal(size=3), rng.uniform(0.3, 0.9), rng.uniform(2.0, 3.0))
        elif skill == 3:
            m.shake([0, 0, 1], rng.uniform(2.0, 5.0), rng.uniform(0.01, 0.03), 2.0)
        else:
            start = np.array([rng.uniform(0.42, 0.55), rng.uniform(-0.15, 0.05), 0.015])
            m.reach(start, 1.5)
            m.circle(start + [0.0, 0.07, 0.0], speed=0.12, turns=1.5)
    m.dwell(1.0)
    clean = m.build("benchmark")
    return observe(clean, 120.0, noise_model("default"), rng), [table().to_dict(0)]


def timing_rows() -> list[str]:
    config = DetectionConfig()
    demo, surfaces = long_demo(0.2)
    detect_signals(prepare(demo, config), surfaces, config)  # start-up: imports, caches
    rows = []
    for minutes in (2.5, 5.0, 10.0):
        demo, surfaces = long_demo(minutes)
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            found = detect_signals(prepare(demo, config), surfaces, config)
            best = min(best, time.perf_counter() - t0)
        rows.append(
            f"all kinds, {minutes:4.1f} min at 120 Hz ({len(demo)} samples, 1 surface): "
            f"{best:.3f} s ({len(found)} features; best of 3)"
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=4, help="seeds per task and rate (4)")
    parser.add_argument("--levels", default=",".join(LEVELS), help="noise levels")
    parser.add_argument("--misses", action="store_true", help="list the demos with errors")
    parser.add_argument("--no-timing", action="store_true")
    parser.add_argument(
        "--true-surfaces",
        action="store_true",
        help="use the generator's planes instead of extracting them from the scene cloud",
    )
    args = parser.parse_args()
    results, scores_line, contacts = {}, [], {}
    for level in args.levels.split(","):
        scores, n, misses, confidence, contact = run_level(level, args.seeds, args.true_surfaces)
        results[level] = (scores, n)
        contacts[level] = contact
        tp, fp = confidence["TP"], confidence["FP"]
        scores_line.append(
            f"{level}: true positives {np.mean(tp) if tp else float('nan'):.2f} (n={len(tp)}), "
            f"false positives {np.mean(fp) if fp else float('nan'):.2f} (n={len(fp)})"
        )
        if args.misses:
            print(f"-- {level}: {len(misses)} demo/kind pairs with errors")
            print("\n".join(misses))
    print(table_text(results))
    print("\nmean detector score: " + "; ".join(scores_line))
    print()
    print(contact_text(contacts))
    if not args.no_timing:
        print()
        print("\n".join(timing_rows()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
