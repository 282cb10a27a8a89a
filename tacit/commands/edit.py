"""``tacit edit``: the task moved rigidly, one constraint moved, or the task retimed."""

from __future__ import annotations

import argparse
from pathlib import Path

from tacit.commands._args import add_demo_flags

DESCRIPTION = """\
Edit a task spec without re-recording it. --move ID dx,dy,dz shifts one constraint and the path
that belongs to it (a surface contact's plane and its in-plane path); --transform
x,y,z,qx,qy,qz,qw moves the whole task rigidly (every position, plane, direction and
orientation, the start and the goal: "the table moved"), refused when it turns the vertical
unless --tilt (gravity does not move with the task); --time-scale S multiplies the duration and
every time by S and divides every rate (constant speed, angular velocity, shaking frequency) by
S, limits and tolerances unchanged. Applied in that order. With --demo and --demo-out the
demonstration is moved or retimed alike (the clone and the optimiser's reference follow the
task). The edited spec is validated and checked for conflicts before anything is written
(exit 2 naming both constraints).
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "edit",
        help="move or retime a task spec (and its demonstration)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", type=Path, metavar="SPEC", help="task spec (.json or .yaml)")
    p.add_argument("--out", required=True, type=Path, metavar="SPEC2", help="edited spec")
    p.add_argument(
        "--transform", metavar="x,y,z,qx,qy,qz,qw", help="move the whole task rigidly (world)"
    )
    p.add_argument("--tilt", action="store_true", help="allow a --transform that turns z")
    p.add_argument(
        "--move",
        nargs=2,
        action="append",
        default=[],
        metavar=("ID", "dx,dy,dz"),
        help="shift one constraint [m] (repeatable)",
    )
    p.add_argument("--time-scale", type=float, metavar="S", help="times x S, rates / S")
    p.add_argument("--demo", type=Path, metavar="DEMO", help="demonstration to edit alike")
    p.add_argument("--demo-out", type=Path, metavar="DEMO2", help="edited demonstration CSV")
    add_demo_flags(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.commands._args import floats, load_demo
    from tacit.core.errors import InputError
    from tacit.core.trajectory import write_csv
    from tacit.features.edit import Edit, edit_demo
    from tacit.features.moves import RigidMove
    from tacit.features.spec import load_spec, save_spec
    from tacit.reconstruction.edit import edit_task

    if (args.demo is None) != (args.demo_out is None):
        raise InputError("give --demo and --demo-out together", "--demo")
    if not (args.transform or args.move or args.time_scale is not None):
        raise InputError("nothing to do: give --transform, --move or --time-scale", "edit")
    if args.tilt and not args.transform:
        raise InputError("--tilt only applies to a --transform", "--tilt")
    transform = None
    if args.transform:
        values = floats(args.transform, 7, "--transform")
        if not 0.5 < sum(v * v for v in values[3:]) ** 0.5 < 2.0:
            raise InputError(f"expected a unit quaternion, got {values[3:]}", "--transform")
        transform = RigidMove.from_pose7(values)
    moves = tuple((cid, floats(delta, 3, f"--move {cid}")) for cid, delta in args.move)
    edit = Edit(moves, transform, args.tilt, args.time_scale)
    spec = load_spec(args.spec)
    edited = edit_task(spec, edit)
    demo = None
    if args.demo is not None:
        demo = edit_demo(load_demo(args, args.demo, "edit"), spec, edit)
    save_spec(edited, args.out)
    if demo is not None:
        write_csv(demo, args.demo_out)
    done = [f"moved {cid} by {d}" for cid, d in moves]
    if transform is not None:
        done.append("moved the task rigidly")
    if args.time_scale is not None:
        done.append(f"retimed it x{args.time_scale:g} ({edited.duration:.3g} s)")
    wrote = f"{args.out}" + (f" and {args.demo_out}" if demo is not None else "")
    print(f"wrote {wrote}: " + ", ".join(done))
    return 0
