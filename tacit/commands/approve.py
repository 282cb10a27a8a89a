"""``tacit approve``: the oracle's decisions on detected features."""

from __future__ import annotations

import argparse
import sys

from tacit.commands._args import add_demo_flags

DESCRIPTION = """\
Approve or reject the detected features of a features file (approved: true / false; null means
not judged yet) and write the result to --out, keeping every other field. Decisions apply in
this order, the more specific winning: --all, then --accept-kind/--reject-kind, then
--accept/--reject. --interactive then walks the features still undecided: for each it prints
the kind, interval, key figures and a small speed plot (PNG, in <out>_plots/ beside --out) and
reads one answer per line from standard input:
  y accept   n reject   a accept all of this kind   r reject all of this kind
  t change the tolerance and re-run the detector on that interval
  q quit (the rest stay undecided)   ? help
Only approved features reach the task spec (tacit compile).
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "approve",
        help="accept or reject detected features (flags or interactive)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("features", metavar="FEATURES.json", help="features file from tacit detect")
    p.add_argument("--out", required=True, metavar="APPROVED.json", help="file to write")
    p.add_argument("--all", action="store_true", help="accept every feature")
    p.add_argument("--accept", nargs="+", action="extend", default=[], metavar="ID")
    p.add_argument("--reject", nargs="+", action="extend", default=[], metavar="ID")
    p.add_argument("--accept-kind", nargs="+", action="extend", default=[], metavar="KIND")
    p.add_argument("--reject-kind", nargs="+", action="extend", default=[], metavar="KIND")
    p.add_argument(
        "--interactive", action="store_true", help="ask about each undecided feature on stdin"
    )
    p.add_argument(
        "--demo",
        metavar="DEMO",
        help="demonstration for plots and re-detection, any source detect takes (default: the "
        "file's demo, read as detect read it)",
    )
    p.add_argument("--no-plots", action="store_true", help="interactive mode without PNG plots")
    add_demo_flags(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tacit.commands._args import demo_options, print_notes
    from tacit.core.errors import InputError
    from tacit.core.fileio import read_json, write_json
    from tacit.features.approve import Session, apply_decisions, counts, plots_dir_for
    from tacit.features.compile import read_features_demo

    decided = args.all or args.accept or args.reject or args.accept_kind or args.reject_kind
    if not (decided or args.interactive):
        raise InputError(
            "nothing to do: give --all, --accept ID..., --reject ID..., --accept-kind KIND..., "
            "--reject-kind KIND... or --interactive",
            "approve",
        )
    path = Path(args.features)
    doc = read_json(path)
    doc = apply_decisions(
        doc,
        accept_all=args.all,
        accept=args.accept,
        reject=args.reject,
        accept_kinds=args.accept_kind,
        reject_kinds=args.reject_kind,
        where=str(path),
    )
    if args.interactive:
        demo, notes, options = None, [], demo_options(args)
        try:
            demo = read_features_demo(doc, path, args.demo, options, notes)
            print_notes("approve", notes)
        except InputError as err:
            if args.demo is not None or options.given():
                raise
            sys.stderr.write(f"tacit approve: note: no plots or re-detection ({err})\n")
        plots = None if args.no_plots else plots_dir_for(args.out)
        session = Session(doc, sys.stdin, sys.stdout, demo, plots, where=str(path))
        doc = session.run()
    write_json(args.out, doc)
    approved, rejected, undecided = counts(doc)
    print(f"wrote {args.out}: {approved} approved, {rejected} rejected, {undecided} undecided")
    return 0
