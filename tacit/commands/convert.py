"""``tacit convert``: any supported recording -> the demonstration CSV (docs/formats.md)."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Convert a recording to the demonstration CSV (t,x,y,z,qx,qy,qz,qw; metres, seconds, scalar-last
quaternions). Sources: delimited text with any column names (common spellings are recognised,
--columns maps others), ROS 1 bags and ROS 2 bag folders (sqlite3, mcap) with PoseStamped, Pose,
PoseWithCovarianceStamped, TransformStamped, tf2_msgs/TFMessage (--frame CHILD) or Odometry
messages, HDF5 (robomimic's data/demo_N/obs/robot0_eef_pos and robot0_eef_quat; other files by
dataset path), OptiTrack Motive CSV exports and .npz. Every verb that reads a demonstration
takes the same sources and flags, so converting first is optional.

Times from an absolute clock (ROS stamps, --time-unit epoch, or any first time of at least
1e8 s: UNIX seconds) start at 0 at the first pose; a note gives the clock time of that 0.
Positions are scaled by --units, else by the unit the file states (Motive's Length Units, an
HDF5 units attribute, metres for ROS); positions spanning more than 10 m without a stated unit
are refused. Formats, aliases and examples: docs/formats.md.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    from tacit.commands._args import add_demo_flags

    p = subparsers.add_parser(
        "convert",
        help="a recording (CSV, ROS bag, HDF5, Motive CSV) -> the demonstration CSV",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="SRC", help="recording: file, or a ROS 2 bag folder")
    p.add_argument("--out", required=True, metavar="demo.csv", help="CSV (or .npz) to write")
    add_demo_flags(p, rate_alias=True)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tacit.commands._args import demo_options, print_notes
    from tacit.core.errors import InputError
    from tacit.perception.readers import read_recording

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".npz"):
        raise InputError(f"expected a .csv or .npz output file, got {str(out)!r}", "--out")
    recording = read_recording(args.source, demo_options(args))
    print_notes("convert", list(recording.notes))
    traj = recording.trajectory
    traj.write(out)
    what = f" {recording.description}" if recording.description else ""
    lines = [
        f"read {len(traj)} poses from {args.source} ({recording.reader}{',' if what else ''}"
        f"{what}): {traj.duration:.3f} s at {traj.rate:.4g} Hz, positions in "
        f"{recording.units} (written in m)",
    ]
    lines.append(f"wrote {out}")
    print("\n".join(lines))
    return 0
