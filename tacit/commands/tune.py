"""``tacit tune``: fit the detector settings to a labelled dataset -> config.toml."""

from __future__ import annotations

import argparse
import sys

DESCRIPTION = """\
Fit the detector settings a config file can set (thresholds, tolerances, minimum durations of
the feature kinds; not motion.v_rest, which every kind shares) to a labelled dataset, maximising
each kind's F1 against the demos' labels.json, and write them as a TOML file that
`tacit detect --config` and `tacit batch --config` read.

DATASET as for `tacit batch` (demos without labels.json are left out). The demos are split once
(--seed) into training demos and --holdout held-out demos; the search sees only the training
demos. Search: coordinate search over a grid (each setting's current value times 0.5, 0.7,
0.85, 1, 1.2, 1.4, 2; integers +-1, +-2), each kind's settings scored on that kind's F1
(accelerating and decelerating together); --rounds passes, each centred on the values so far; a
tie keeps the current value. The evaluations run as Dask tasks (--workers / --scheduler as for
`tacit batch`). Prints every setting that moved and the F1 per kind before and after, on the
training and on the held-out demos. The settings tuned per kind and the file written:
docs/formats.md. A demo that fails (cannot be read, a broken labels.json) is left out with one
line on stderr (`tacit tune: NAME: ERROR`); the tuning goes on with the others, writes its file
and exits 4, as `tacit batch` does.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    from tacit.commands._args import add_demo_flags
    from tacit.commands.batch import add_cluster_flags

    p = subparsers.add_parser(
        "tune",
        help="fit detector settings to a labelled dataset -> config.toml",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dataset", metavar="DATASET", help="folder of demo folders, or a list file")
    p.add_argument("--out", required=True, metavar="config.toml", help="TOML file to write")
    p.add_argument(
        "--kinds",
        nargs="+",
        metavar="KIND",
        help="kinds to tune (default: every kind the labels have)",
    )
    p.add_argument("--config", metavar="FILE", help="starting settings (default the contract's)")
    p.add_argument(
        "--scene-name", metavar="NAME", help="scene file in each demo folder (as for batch)"
    )
    add_cluster_flags(p)
    p.add_argument(
        "--holdout", type=float, default=0.3, metavar="F", help="share of demos held out (0.3)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the split (0)")
    p.add_argument("--rounds", type=int, default=3, help="passes over the settings (3)")
    add_demo_flags(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tacit.batch import EXIT_FAILED, find_demos
    from tacit.cluster import check_flags, dask_client
    from tacit.commands._args import demo_options
    from tacit.commands.batch import load_config
    from tacit.core.errors import InputError
    from tacit.features.io import KINDS, read_features
    from tacit.tune import config_toml, table, tune, write_config

    check_flags(args.workers, args.scheduler)
    out = Path(args.out)
    if out.suffix.lower() != ".toml":
        raise InputError(f"expected a .toml output file, got {str(out)!r}", "--out")
    if args.rounds < 1:
        raise InputError(f"expected at least 1 round, got {args.rounds}", "--rounds")
    if not 0.0 <= args.holdout < 1.0:
        raise InputError(f"expected a fraction in [0, 1), got {args.holdout!r}", "--holdout")
    unknown = [k for k in args.kinds or () if k not in KINDS]
    if unknown:
        raise InputError(
            f"unknown kind '{unknown[0]}': expected any of {', '.join(KINDS)}", "--kinds"
        )
    start = load_config(args.config).to_dict()
    source = demo_options(args).to_parameters()
    demos = [d for d in find_demos(args.dataset, args.scene_name) if d.labels]
    if not demos:
        raise InputError("no demo has a labels.json to tune against", str(args.dataset))
    kinds = args.kinds
    if not kinds:
        present = set()
        for d in demos:
            present |= {f.kind for f in read_features(d.labels).features}
        kinds = [k for k in KINDS if k in present]
    with dask_client(args.workers, args.scheduler) as client:
        where = "this process" if client is None else "Dask"
        print(
            f"tacit tune: {', '.join(kinds)} on {len(demos)} labelled demo(s) ({where})",
            flush=True,
        )
        result = tune(
            demos, start, kinds, client, args.holdout, args.seed, args.rounds, print, source
        )
    print(
        f"{len(result.train)} training demo(s), {len(result.held_out)} held out (seed "
        f"{args.seed}); {result.evaluations} detections"
    )
    for name, start_value, value in result.changed():
        print(f"  {name}: {start_value:g} -> {value:g}")
    if not result.changed():
        print("  no setting moved: the starting settings are as good on the training demos")
    print(table(result))
    write_config(out, config_toml(result, str(args.dataset), args.seed))
    print(f"wrote {out}")
    for name, error in result.left_out.items():  # as tacit batch: one line each, exit 4
        sys.stderr.write(f"tacit tune: {name}: {error}\n")
    return EXIT_FAILED if result.left_out else 0
