"""``tacit batch``: detect, evaluate (and reconstruct) a whole dataset of demonstrations."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tacit.commands._args import add_demo_flags

DESCRIPTION = """\
Run what `tacit detect` does on every demonstration of a dataset, on Dask, and score each one
against its labels.json like `tacit evaluate` where it has one. DATASET is a folder of demo
folders (the layout `tacit simulate` writes: demo.csv or demo.npz, optional scene.ply or
surfaces.json, optional labels.json) or a list file of demo folders or demonstration files, one
per line (relative to the list file, # comments). Every demonstration is read with the
demonstration-source flags below, as `tacit detect` reads it with them.

Writes OUT/<demo>/features.json (byte for byte what `tacit detect DEMO --scene SCENE --config
FILE [READER FLAGS]` writes), OUT/<demo>/evaluation.json (what `tacit evaluate --json` prints),
the record OUT/<demo>/result.json, and over the set OUT/summary.json (per-kind precision,
recall, F1 and TP/FP/FN, per-demo rows, every failed demo with its error), OUT/results.csv and
OUT/f1.png.
With --reconstruct, the detections that match the ground truth are approved, compiled
(OUT/<demo>/spec.json) and reconstructed (OUT/<demo>/reconstruction/) as `tacit compile` and
`tacit reconstruct` do.

Where the tasks run: by default a local Dask cluster of one worker process per core (on
127.0.0.1 only); --workers N for N processes, --workers 0 for this process alone; --scheduler
tcp://HOST:PORT for a cluster started with `dask scheduler` and `dask worker` from the same
environment (with PYTHONPATH set to the tacit checkout when it is not installed).

Resumable: a rerun reuses every demo whose outputs are complete and current (same input files,
options and tacit code) and runs the rest (--force: all). A bad demo never
stops the others. Exit code 0 when every demo succeeded, 4 when any failed (each on one line on
stderr, all in summary.json), 3 when none failed but a reconstruction missed an approved
constraint, 2 for bad arguments or dataset, 1 for an internal failure.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "batch",
        help="detect and evaluate (and reconstruct) a dataset of demonstrations on Dask",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dataset", metavar="DATASET", help="folder of demo folders, or a list file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--scene-name",
        metavar="NAME",
        help="scene file in each demo folder, used where present (default scene.ply, else "
        "surfaces.json)",
    )
    add_cluster_flags(p)
    p.add_argument("--config", metavar="FILE", help="detector settings (TOML or YAML)")
    p.add_argument(
        "--infer-surfaces",
        action="store_true",
        help="also propose the planes each object slides on as surfaces (as tacit detect)",
    )
    p.add_argument(
        "--reconstruct",
        action="store_true",
        help="also approve by the ground truth, compile and reconstruct each labelled demo",
    )
    p.add_argument("--robot", metavar="NAME", help="robot for --reconstruct (default panda)")
    p.add_argument(
        "--approve-kinds",
        nargs="+",
        metavar="KIND",
        help="with --reconstruct: only these kinds may be approved (default every kind)",
    )
    p.add_argument(
        "--accept-kind",
        nargs="+",
        action="extend",
        metavar="KIND",
        help="with --reconstruct: approve by rule, as tacit approve: every detection of these "
        "kinds (no labels needed; the others stay unapproved)",
    )
    p.add_argument(
        "--reject-kind",
        nargs="+",
        action="extend",
        metavar="KIND",
        help="with --reconstruct: reject every detection of these kinds, as tacit approve",
    )
    p.add_argument(
        "--base",
        metavar="x,y,z,qx,qy,qz,qw|auto",
        help="with --reconstruct: the robot base, as tacit reconstruct takes it",
    )
    p.add_argument(
        "--grasp",
        metavar="x,y,z,qx,qy,qz,qw|ee",
        help="with --reconstruct: the object pose in the ee frame, as tacit reconstruct takes it",
    )
    p.add_argument("--force", action="store_true", help="run every demo, even current ones")
    add_demo_flags(p)
    p.set_defaults(run=run)


def add_cluster_flags(p: argparse.ArgumentParser) -> None:
    """--workers N | --scheduler ADDRESS (shared with tacit tune)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes of the local Dask cluster (default: one per core; 0: none, run "
        "in this process)",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786",
    )


def load_config(path: str | None):
    from tacit.features.config import DetectionConfig

    return DetectionConfig.load(path) if path else DetectionConfig()


def run(args: argparse.Namespace) -> int:
    from tacit.batch import BatchOptions, find_demos, pooled_scores, run_batch
    from tacit.cluster import check_flags, dask_client
    from tacit.commands._args import demo_options
    from tacit.core.errors import InputError
    from tacit.features.evaluate import summary_table
    from tacit.features.io import KINDS

    check_flags(args.workers, args.scheduler)
    for flag in ("robot", "approve_kinds", "accept_kind", "reject_kind", "base", "grasp"):
        if getattr(args, flag) and not args.reconstruct:
            name = "--" + flag.replace("_", "-")
            raise InputError(f"{name} only applies with --reconstruct", name)
    for flag in ("approve_kinds", "accept_kind", "reject_kind"):
        unknown = [k for k in getattr(args, flag) or () if k not in KINDS]
        if unknown:
            raise InputError(
                f"unknown kind '{unknown[0]}': expected any of {', '.join(KINDS)}",
                "--" + flag.replace("_", "-"),
            )
    both = set(args.accept_kind or ()) & set(args.reject_kind or ())
    if both:
        raise InputError(f"kind {sorted(both)[0]!r} is both accepted and rejected", "--reject-kind")
    if args.approve_kinds and (args.accept_kind or args.reject_kind):
        raise InputError(
            "--approve-kinds limits the truth's approval; --accept-kind/--reject-kind approve "
            "by rule instead: give one or the other",
            "--approve-kinds",
        )
    from tacit.steps import parse_placement

    parse_placement(args.base, "auto", "--base")  # refused before any work
    parse_placement(args.grasp, "ee", "--grasp")
    robot = args.robot or "panda"
    if args.reconstruct:
        from tacit.robots.registry import known_robots

        if robot not in known_robots() and not (robot.endswith(".urdf") and Path(robot).is_file()):
            raise InputError(
                f"unknown robot '{robot}': expected one of {', '.join(known_robots())} "
                "or a .urdf file",
                "--robot",
            )
        if robot.endswith(".urdf"):
            robot = str(Path(robot).resolve())
    config = load_config(args.config)
    demos = find_demos(args.dataset, args.scene_name)
    options = BatchOptions(
        source=demo_options(args).to_parameters(),
        config=config.to_dict(),
        reconstruct=args.reconstruct,
        robot=robot,
        approve_kinds=tuple(args.approve_kinds) if args.approve_kinds else None,
        infer_surfaces=args.infer_surfaces,
        accept_kinds=tuple(args.accept_kind) if args.accept_kind else None,
        reject_kinds=tuple(args.reject_kind) if args.reject_kind else None,
        base=args.base,
        grasp=args.grasp,
    )
    result = run_batch(
        demos,
        args.out,
        options,
        dataset=str(args.dataset),
        force=args.force,
        connect=lambda: dask_client(args.workers, args.scheduler),
        log=lambda line: print(f"tacit batch: {line}", flush=True),
    )
    summary = result.summary
    d = summary["demos"]
    if d["scored"]:
        print(summary_table(pooled_scores(r for r in result.records if r["status"] == "ok")))
    rec = summary.get("reconstruction")
    if rec:
        print(
            f"reconstruction: {rec['held']}/{rec['total']} approved constraints held; "
            f"{rec['all_held']}/{rec['demos']} demos held all"
        )
    print(
        f"{d['total']} demo(s): {d['ok']} ok ({d['reused']} reused, current), {d['failed']} "
        f"failed, {d['scored']} scored; {result.seconds:.1f} s"
    )
    out = Path(args.out)
    print(f"wrote {out / 'summary.json'}, {out / 'results.csv'}, {out / 'f1.png'}")
    for r in result.failed:
        sys.stderr.write(f"tacit batch: {r['demo']}: {r['error']}\n")
    for r in result.records:
        missed = (r.get("reconstruction") or {}).get("missed")
        if missed:
            sys.stderr.write(f"tacit batch: {r['demo']}: missed {', '.join(missed)}\n")
    return result.exit_code
