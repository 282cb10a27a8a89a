"""``tacit export``: a replay at a controller's rate, as CSV, ROS 2 YAML or a ROS 2 bag."""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = """\
Sample one replay of a reconstruction folder (what `tacit reconstruct --out DIR` wrote) at a
controller's rate through the one interpolation the judges use (a quintic spline through the
knots, from rest to rest), with joint velocities, accelerations and efforts (inverse dynamics
with the payload metrics.json records). Every sample is checked against the joint velocity,
acceleration, jerk and effort limits: an excess is exit 2 naming the joint and the time, and
nothing is written. csv: t, <joint>..., <joint>.vel..., <joint>.acc..., <joint>.effort...
(s, rad, rad/s, rad/s^2, N m). yaml: a ROS 2 trajectory_msgs/JointTrajectory (a
FollowJointTrajectory goal is {trajectory: <it>}). bag: a ROS 2 bag folder with that one
message on --topic.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    from tacit.reconstruction.export import DEFAULT_TOPIC, FORMATS

    p = subparsers.add_parser(
        "export",
        help="a replay at a controller's rate (CSV, ROS 2 JointTrajectory YAML or bag)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("folder", metavar="REC_DIR", type=Path, help="reconstruction folder")
    p.add_argument("--format", required=True, choices=FORMATS, help="what to write")
    p.add_argument("--rate", required=True, type=float, metavar="HZ", help="sample rate [Hz]")
    p.add_argument("--out", required=True, type=Path, metavar="PATH", help="file (bag: folder)")
    p.add_argument(
        "--method", default="optimized", help="which replay (<method>.csv; default optimized)"
    )
    p.add_argument("--topic", default=DEFAULT_TOPIC, help=f"bag topic (default {DEFAULT_TOPIC})")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.core.errors import InputError
    from tacit.reconstruction import export

    if args.format != "bag" and args.out.is_dir():
        raise InputError("is a folder; expected a file to write", str(args.out))
    if args.format == "bag" and args.out.exists() and not args.out.is_dir():
        raise InputError("exists and is not a folder; a bag is a folder", str(args.out))
    if not args.topic.startswith("/"):
        raise InputError(f"expected a topic name starting with '/', got {args.topic!r}",
                         "--topic")  # fmt: skip
    replay = export.read_folder(args.folder, args.method)
    sampled = export.sample(replay.robot, replay.t, replay.q, args.rate, replay.payload)
    limits = export.robot_limits(replay.robot)
    export.check_limits(sampled, limits, str(args.folder / f"{args.method}.csv"))
    export.write(args.out, sampled, args.format, args.topic)
    peak = export.peak_shares(sampled, limits)
    print(
        f"wrote {args.out}: {args.method}, {len(sampled.t)} samples at {args.rate:g} Hz over "
        f"{sampled.t[-1]:.3f} s; peak share of the limits: "
        + ", ".join(f"{k} {v:.0%}" for k, v in peak.items())
    )
    return 0
