"""``tacit detect``: every feature kind of a demonstration -> features.json."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from tacit.commands._args import add_demo_flags, floats
from tacit.core import defaults
from tacit.core.errors import InputError
from tacit.features.kind import registry
from tacit.steps import detect_demo

DESCRIPTION = """\
Detect the implicit task features of one demonstration: intermediary points, surface proximity
(with --scene or --infer-surfaces), speed below a threshold, constant speed, accelerating /
decelerating, constant angular velocity, constant direction, shaking, orientation holds and axis
holds ("keep it upright") (definitions: docs/formats.md, Feature kinds). The trajectory is cleaned
(glitches, gaps) and resampled; smoothing windows and noise margins adapt to the tracker noise
estimated on the demo itself. Every feature gets a score in [0, 1] and approved: null; judge them
with `tacit approve`.

Thresholds: the defaults of docs/formats.md, overridden by --config FILE (TOML or YAML, tables
named after the detectors, e.g. [speed_below] threshold = 0.05) and then by flags.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "detect",
        help="detect task features in a demonstration -> features.json",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "demo",
        metavar="DEMO",
        help="demonstration: CSV, .npz, ROS bag, HDF5 or Motive CSV (docs/formats.md)",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="features.json to write")
    p.add_argument(
        "--scene", metavar="SCENE", help="point cloud (PLY/PCD/XYZ) or surfaces.json of the scene"
    )
    p.add_argument(
        "--infer-surfaces",
        action="store_true",
        help="also propose contact on planes the object slides on (no scan needed; such "
        "surfaces are marked inferred, see docs/formats.md)",
    )
    p.add_argument("--config", metavar="FILE", help="detector settings (TOML or YAML)")
    p.add_argument(
        "--speed-below",
        type=float,
        metavar="V",
        help=f"speed_below threshold [m/s] ({defaults.SPEED_BELOW:g})",
    )
    p.add_argument(
        "--v-rest", type=float, metavar="V", help=f"'moving' threshold [m/s] ({defaults.V_REST:g})"
    )
    p.add_argument(
        "--rate", type=float, metavar="HZ", help="resampling rate (default: the demo's own)"
    )
    p.add_argument(
        "--tool-offset",
        metavar="x,y,z",
        help="reference point in the object frame [m], e.g. a glass rim (default 0,0,0)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="also draw the profiles and the 3D path")
    add_demo_flags(p)
    p.set_defaults(run=run)


def _positive(value: float | None, flag: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"expected a positive number, got {value!r}", flag)


def run(args: argparse.Namespace) -> int:
    from tacit.commands._args import demo_options, print_notes
    from tacit.features.config import DetectionConfig

    _positive(args.speed_below, "--speed-below")
    _positive(args.v_rest, "--v-rest")
    _positive(args.rate, "--rate")
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise InputError(f"expected a .json output file, got {str(out)!r}", "--out")
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise InputError(f"expected a .png file, got {args.plot!r}", "--plot")
    config = DetectionConfig.load(args.config) if args.config else DetectionConfig()
    config = config.with_overrides(
        speed_below__threshold=args.speed_below, motion__v_rest=args.v_rest
    )
    offset = floats(args.tool_offset, 3, "--tool-offset") if args.tool_offset else None
    result = detect_demo(
        args.demo,
        out,
        args.scene,
        config,
        args.rate,
        offset,
        demo_options(args),
        note=lambda text: print_notes("detect", [text]),
        infer_surfaces=args.infer_surfaces,
    )
    print(summary(result.features, result.signals, len(result.surfaces), result.gaps))
    if args.plot:
        from tacit.features.plot import plot_features

        plot_features(args.plot, result.signals, result.features, result.surfaces)
        print(f"wrote the plot to {args.plot}")
    print(f"wrote {len(result.features)} feature(s) to {out}")
    return 0


def summary(features, signals, n_surfaces: int, gaps=None) -> str:
    """The demo (duration, rate, noise, smoothing, surfaces, tracking gaps), then one line per
    feature: id, interval, score and its defining figure. ``gaps`` (M, 2) [s]: the demo's
    tracking gaps (``Trajectory.gaps``). Columns are as wide as their widest entry (epoch
    timestamps are 13 characters)."""
    import numpy as np

    from tacit.features.detectors.signals import MAX_GAP

    gaps = np.empty((0, 2)) if gaps is None else np.asarray(gaps, dtype=float).reshape(-1, 2)
    if len(gaps):
        lengths = gaps[:, 1] - gaps[:, 0]
        k = int(np.argmax(lengths))
        split = int(np.count_nonzero(lengths > MAX_GAP))
        gap_text = (
            f"{len(gaps)} tracking gap(s), longest {lengths[k]:.2f} s at t = {gaps[k, 0]:.2f} s"
            + (f" ({split} over {MAX_GAP:g} s: features split there)" if split else "")
        )
    else:
        gap_text = "no tracking gaps"
    starts = [f"{f.t_start:.2f}" for f in features]
    ends = [f"{f.t_end:.2f}" for f in features]
    w_id = max([30] + [len(f.id) for f in features])
    w_t = max([8] + [len(x) for x in starts + ends])
    lines = [
        f"demo: {signals.t[-1] - signals.t[0]:.1f} s at {signals.rate:.0f} Hz, position noise "
        f"{1000 * signals.sigma_p:.2f} mm, orientation noise "
        f"{math.degrees(signals.sigma_r):.2f} deg, smoothing {signals.window_v:.2f} s; "
        f"{n_surfaces} surface(s); {gap_text}",
        f"{'id':<{w_id}} {'t_start':>{w_t}} {'t_end':>{w_t}} {'score':>6}  figure",
    ]
    kinds = registry()  # each kind's summary figure, (field, unit)
    for f, start, end in zip(features, starts, ends, strict=True):
        key, unit = kinds[f.kind].SUMMARY
        value = f.get(key)
        if isinstance(value, list):
            text = "[" + ", ".join(f"{v:+.3f}" for v in value) + "]"
        else:
            text = f"{value:.3f}"
        lines.append(
            f"{f.id:<{w_id}} {start:>{w_t}} {end:>{w_t}} {f.score:>6.2f}  {key} {text} {unit}"
            + ("" if f.parent is None else f"  (detail of {f.parent})")
        )
    return "\n".join(lines)
