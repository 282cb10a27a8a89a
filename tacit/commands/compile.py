"""``tacit compile``: approved features + the demonstration -> the task spec."""

from __future__ import annotations

import argparse
import sys

from tacit.commands._args import add_demo_flags
from tacit.core import defaults

DESCRIPTION = """\
Compile the approved features of a features file into the task spec: waypoints, surface
contacts, speed limits, constant speeds, directions, orientation holds, angular velocities and
shaking, plus start, goal and duration from the demonstration. Only features with
"approved": true are used; overlapping constraints of one kind are merged and contradictions are
reported with both feature ids. The demonstration is the file's "demo" field (relative to the
features file) unless --demo is given. The spec is validated against its JSON Schema and written
as JSON, or YAML when --out ends in .yaml/.yml.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "compile",
        help="approved features -> task spec (JSON or YAML)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("features", metavar="APPROVED.json", help="features file with decisions")
    p.add_argument(
        "--out", required=True, metavar="SPEC", help="spec to write (.json, or .yaml/.yml)"
    )
    p.add_argument(
        "--demo",
        metavar="DEMO",
        help="demonstration, any source detect takes (default: the file's demo, read as "
        "detect read it)",
    )
    p.add_argument(
        "--waypoint-tolerance",
        type=float,
        metavar="M",
        help=f"how close to a waypoint counts as there [{defaults.WAYPOINT_TOLERANCE:g} m]",
    )
    p.add_argument(
        "--path-rate", type=float, metavar="HZ", help="surface-contact path samples [10 Hz]"
    )
    add_demo_flags(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tacit.commands._args import demo_options, print_notes
    from tacit.core.errors import InputError
    from tacit.features.compile import CompileConfig, compile_file
    from tacit.features.spec import save_spec

    config = CompileConfig()
    for flag, name in (
        ("--waypoint-tolerance", "waypoint_tolerance"),
        ("--path-rate", "path_rate"),
    ):
        value = getattr(args, name)
        if value is not None:
            if not value > 0:
                raise InputError(f"expected a positive number, got {value!r}", flag)
            config = replace(config, **{name: value})
    read_notes: list[str] = []
    spec, notes = compile_file(args.features, args.demo, config, demo_options(args), read_notes)
    print_notes("compile", read_notes)
    save_spec(spec, args.out)
    for note in notes:
        sys.stderr.write(f"tacit compile: note: {note}\n")
    counts: dict[str, int] = {}
    for c in spec.constraints:
        counts[c.kind] = counts.get(c.kind, 0) + 1
    summary = ", ".join(f"{n} {kind}" for kind, n in counts.items()) or "no constraints"
    print(f"wrote {args.out}: {summary}; duration {spec.duration:.2f} s")
    return 0
