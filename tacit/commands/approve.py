"""``tacit approve``: the oracle's decisions on detected features."""

from __future__ import annotations

import argparse
import sys

from tacit.commands._args import add_demo_flags

DESCRIPTION = """\
Approve or reject the detected features of a features file (approved: true / false; null means
not judged yet) and write the result to --out, keeping every other field. Decisions apply in
this order, the more specific winning: --all, then --accept-kind/--reject-kind, then
--accept/--reject. Features nest: a feature without a parent is a phase (a movement, a halt,
a contact, a hold, a shake, a turn), the others are its details (ramps, straight pieces, speed
bands, orientation holds); approving a phase approves none of its details.
--interactive then walks the phases still undecided (or with undecided details): for each it
prints the kind, interval, key figures and a small plot of what its definition measures (PNG,
in <out>_plots/ beside --out) and reads one answer per line from standard input:
  y accept   n reject   a accept all of this kind   r reject all of this kind
  o open the phase's details (asked about in turn; b goes back to the phases)
  t change the tolerance and re-run the detector on that interval
  q quit (the rest stay undecided)   ? help
--web serves the same as a page (the demo's 3D path and surfaces, a timeline of phases that
unfold into their details, each feature's plot, accept/reject, tolerances, Save) on --host
(default 127.0.0.1 only) and --port (default: a free one), at a URL with a random token
printed on standard output; Save writes --out (atomically) as the flags would, Done or Ctrl-C
stops the server.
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
    p.add_argument("--web", action="store_true", help="serve the oracle as a page in a browser")
    p.add_argument(
        "--host", default="127.0.0.1", help="--web: the one address to listen on (127.0.0.1)"
    )
    p.add_argument("--port", type=int, default=0, help="--web: the port (default: a free one)")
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
    if not (decided or args.interactive or args.web):
        raise InputError(
            "nothing to do: give --all, --accept ID..., --reject ID..., --accept-kind KIND..., "
            "--reject-kind KIND..., --interactive or --web",
            "approve",
        )
    if args.interactive and args.web:
        raise InputError("give --interactive or --web, not both", "--web")
    if not 0 <= args.port <= 65535:
        raise InputError(f"expected a port in 0-65535, got {args.port}", "--port")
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
    if args.interactive or args.web:
        demo, notes, options, missing = None, [], demo_options(args), None
        try:
            demo = read_features_demo(doc, path, args.demo, options, notes)
            print_notes("approve", notes)
        except InputError as err:
            if args.demo is not None or options.given():
                raise
            missing = str(err)
            sys.stderr.write(f"tacit approve: note: no plots or re-detection ({err})\n")
    if args.web:
        return _serve(args, doc, demo, missing)
    if args.interactive:
        plots = None if args.no_plots else plots_dir_for(args.out)
        session = Session(doc, sys.stdin, sys.stdout, demo, plots, where=str(path))
        doc = session.run()
    write_json(args.out, doc)
    approved, rejected, undecided = counts(doc)
    print(f"wrote {args.out}: {approved} approved, {rejected} rejected, {undecided} undecided")
    return 0


def _serve(args: argparse.Namespace, doc: dict, demo, missing: str | None) -> int:
    from tacit.features.approve import counts
    from tacit.features.oracle.server import Oracle, serve

    oracle = Oracle(doc, args.out, demo, missing)

    def announce(url: str) -> None:
        print(f"tacit approve: the oracle page is at {url}", flush=True)
        print("tacit approve: Save writes --out; Done on the page or Ctrl-C stops", flush=True)

    saved = serve(oracle, args.host, args.port, announce)
    if not saved:
        print(f"tacit approve: nothing saved; {args.out} not written")
        return 0
    approved, rejected, undecided = counts(oracle.doc)
    print(f"wrote {args.out}: {approved} approved, {rejected} rejected, {undecided} undecided")
    return 0
