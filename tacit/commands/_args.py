"""Argument parsing shared by the verbs."""

from __future__ import annotations

import argparse

from tacit.steps import floats, pose  # noqa: F401 - the verbs' own parsers


# ----- demonstration sources (perception.readers) ------------------------------------------
def add_demo_flags(parser, rate_alias: bool = False) -> None:
    """The flags that say how to read a recording, shared by every verb that reads a demo.

    ``rate_alias``: also accept ``--rate`` for ``--sample-rate`` (``convert``, where the
    contract names it; other verbs use ``--rate`` for their own rate).
    """
    g = parser.add_argument_group(
        "demonstration source",
        "how to read a recording that is not the demonstration CSV: delimited text, ROS 1/2 "
        "bags, HDF5 (robomimic), OptiTrack Motive CSV, .npz (docs/formats.md)",
    )
    g.add_argument(
        "--units",
        choices=("m", "cm", "mm"),
        help="length unit of the positions (default: as the file states, else metres; "
        "positions spanning more than 10 m are refused without it)",
    )
    g.add_argument(
        "--columns",
        metavar="KEY=COL,...",
        help="map contract fields to columns, e.g. t=stamp,x=px,y=py,z=pz,qx=ox,... (names, "
        "or numbers from 1; r11..r33 for a rotation matrix; HDF5: t=PATH,position=PATH,quat=PATH)",
    )
    names = ["--sample-rate", "--rate"] if rate_alias else ["--sample-rate"]
    g.add_argument(
        *names,
        dest="sample_rate",
        action=_Once,
        type=float,
        metavar="HZ",
        help="sample rate of a recording without times (replaces its times if it has some)",
    )
    g.add_argument(
        "--time-unit",
        choices=("s", "ms", "us", "ns", "epoch"),
        help="unit of the time column (default s, or as its name says: time_ms, ...); epoch: "
        "UNIX time in s/ms/us/ns, shifted to start at 0",
    )
    g.add_argument(
        "--quat-order",
        choices=("xyzw", "wxyz"),
        help="quaternion order where the file does not name the components (q0..q3 columns, "
        "headerless files, HDF5 arrays); default xyzw",
    )
    g.add_argument(
        "--up",
        choices=("x", "y", "z", "-x", "-y", "-z"),
        help="the recording's up axis, turned to z (tacit's up); Motive exports are y-up by "
        "default (default z)",
    )
    g.add_argument("--topic", metavar="TOPIC", help="ROS bag: the pose topic")
    g.add_argument("--frame", metavar="CHILD", help="ROS bag tf: the child frame to follow")
    g.add_argument("--demo-key", metavar="KEY", help="HDF5: the demo group (robomimic demo_N)")
    g.add_argument("--rigid-body", metavar="NAME", help="Motive CSV: the rigid body")


class _Once(argparse.Action):
    """A flag whose spellings (``--rate``, ``--sample-rate``) name one value: giving it twice
    with different values contradicts itself, exit 2 (argparse would keep the last)."""

    def __call__(self, parser, namespace, values, option_string=None):
        seen = getattr(namespace, f"_{self.dest}_from", None)
        if seen is not None and getattr(namespace, self.dest) != values:
            raise argparse.ArgumentError(
                self,
                f"{option_string} {values:g} contradicts {seen} "
                f"{getattr(namespace, self.dest):g}: give one",
            )
        setattr(namespace, self.dest, values)
        setattr(namespace, f"_{self.dest}_from", option_string)


def demo_options(args):
    """``perception.readers.ReadOptions`` from the flags of ``add_demo_flags``."""
    from tacit.perception.readers import ReadOptions, parse_columns

    return ReadOptions(
        columns=parse_columns(args.columns) if args.columns else (),
        rate=args.sample_rate,
        time_unit=args.time_unit,
        quat_order=args.quat_order,
        units=args.units,
        topic=args.topic,
        frame=args.frame,
        demo_key=args.demo_key,
        rigid_body=args.rigid_body,
        up=args.up,
    )


def print_notes(verb: str, notes: list[str]) -> None:
    import sys

    for note in notes:
        sys.stderr.write(f"tacit {verb}: note: {note}\n")


def load_demo(args, path, verb: str):
    """The demonstration at ``path`` read with the command's flags; notes go to stderr."""
    from tacit.perception.readers import read_demo

    notes: list[str] = []
    traj = read_demo(path, demo_options(args), notes)
    print_notes(verb, notes)
    return traj
