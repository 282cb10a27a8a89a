"""``tacit evaluate``: detected features against ground truth, per kind."""

from __future__ import annotations

import argparse
import json

DESCRIPTION = """\
Score a features file against ground-truth labels (same format, e.g. the labels.json of
`tacit simulate`). Per kind, a detection matches a true feature when their time
intersection-over-union is at least 0.5 (intermediary points: also within 5 cm); matching is
one-to-one. Optional truth (near a threshold) costs nothing when missed, and a detection that
matches it or lies mostly inside it counts neither way. Prints a confusion table per kind (like
the paper's Tables 1-6) and a summary of TP, FP, FN, precision, recall (the paper's "accuracy")
and F1; --json prints the same as JSON. Labels in clock time (UNIX seconds) are shifted by the
clock time the features file records for its t = 0 (parameters.reader.time_origin).
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="precision / recall / F1 per kind of features.json against ground truth",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("features", metavar="features.json", help="detected features")
    p.add_argument("--truth", required=True, metavar="labels.json", help="ground-truth features")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.features.evaluate import align_truth, evaluate, report, time_origin, to_json
    from tacit.features.io import read_features

    truth = read_features(args.truth)
    detected = read_features(args.features)
    scores = evaluate(align_truth(truth, time_origin(detected)), detected.features)
    if args.json:
        print(json.dumps(to_json(scores), indent=2))
    else:
        print(report(scores))
    return 0
