"""tacit reconstruct: replay a task spec on a simulated arm, optimised and beside its baselines
(naive cloning with a demo by default; a DMP and keyframes on request)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tacit.commands._args import add_demo_flags
from tacit.core import defaults
from tacit.steps import parse_placement

MIN_RATE = 20.0  # [Hz] docs/formats.md: replays at their own rate, at least 20 Hz
EXIT_MISSED = 3  # docs/formats.md, exit codes: ran, but the independent check misses one


def register(sub) -> None:
    p = sub.add_parser(
        "reconstruct",
        help="replay a task spec on a simulated arm (trajectory optimiser vs its baselines)",
        description=(
            "Optimise a joint trajectory that keeps every constraint of SPEC (CasADi + IPOPT, "
            "smooth, pulled weakly toward the demonstration where nothing was approved); with "
            "--demo also clone the raw demonstration by IK, and replay any other --baselines. "
            "Writes optimized.csv and <method>.csv per baseline (cloned.csv, ...), "
            "metrics.json, replay.html, speed.png and errors.png into --out and prints the "
            "comparison table. Exit codes: 0 every approved constraint held by the independent "
            "check; 3 the replay was written but the check finds an approved constraint missed "
            "(metrics.json says which, stderr names them); 2 bad input or a spec that cannot "
            "be held (naming the constraint, nothing written); 1 internal failure. "
            "See docs/formats.md."
        ),
    )
    p.add_argument("spec", type=Path, help="task spec (spec.json or .yaml, from tacit compile)")
    p.add_argument(
        "--demo",
        type=Path,
        help="demonstration to clone: the CSV (t,x,y,z,qx,qy,qz,qw) or any source detect takes",
    )
    p.add_argument(
        "--robot", default="panda", help="registered robot name or a URDF path (default panda)"
    )
    p.add_argument(
        "--ee-frame", help="end-effector frame (default: the registry's, or the URDF's last frame)"
    )
    p.add_argument(
        "--base",
        metavar="x,y,z,qx,qy,qz,qw|auto",
        help="robot base pose in the world (default: the world origin); auto: chosen for the "
        "task, upright, on the lowest support surface known (a table of the spec or --scene) "
        "or at or below the demonstration's lowest point, clear of the demonstrated path, the "
        "whole task within 90 %% of the arm's reach (docs/formats.md, Base placement)",
    )
    p.add_argument(
        "--grasp",
        metavar="x,y,z,qx,qy,qz,qw|ee",
        help="object pose in the ee frame. Default: a top grasp, the ee z along the object's "
        "-z: for a tracked object whose z is up (a tagged glass, sponge or bottle). ee: the "
        "demonstration is the end effector's own pose (kinesthetic teaching, a robot's logged "
        "TCP), its z the approach axis; for a tracked object it points the gripper up, under "
        "the object (a warning says so)",
    )
    p.add_argument(
        "--ends",
        choices=("auto", "full", "position"),
        default="auto",
        help="what the start and goal demand: full, the whole demonstrated pose; position, "
        "the position and the attitude the approved holds there demand (an arm of fewer than "
        "6 joints, a small arm); auto (default): full where the arm can hold it, else "
        "position, with a note",
    )
    _add_world_flags(p)
    knots = p.add_mutually_exclusive_group()
    knots.add_argument("--knots", type=int, help="number of knots K (default: from --rate)")
    knots.add_argument(
        "--rate",
        type=float,
        default=defaults.KNOT_RATE,
        help=f"knot rate [Hz] (default {defaults.KNOT_RATE:g}, at least {MIN_RATE:g})",
    )
    p.add_argument(
        "--baselines",
        metavar="LIST",
        help="methods to compare the optimiser with, comma-separated: cloned (naive cloning), "
        "dmp (a Cartesian dynamic movement primitive of the demonstration, to the spec's start "
        "and goal), keyframes (minimum-jerk through start, waypoints and goal), or all, or "
        "none; each is written as <method>.csv and judged alike (default: cloned with --demo; "
        "cloned and dmp need --demo)",
    )
    _add_output_flags(p)
    add_demo_flags(p)
    p.set_defaults(run=run)


def _add_world_flags(p: argparse.ArgumentParser) -> None:
    """The scene, the carried object and the margins kept from them (docs/formats.md,
    Collisions)."""
    p.add_argument(
        "--scene",
        metavar="SCENE",
        action="append",
        help="point cloud (PLY/PCD/XYZ), surfaces.json, features.json or a tacit.scene file of "
        "primitives; repeatable: its surfaces are drawn in replay.html, --base auto stands on "
        "the lowest table in it, and its obstacles (each surface a slab, a cloud's clusters "
        "boxes, the primitives) are kept clear of and judged (docs/formats.md, Collisions)",
    )
    p.add_argument(
        "--object",
        metavar="box:sx,sy,sz|cylinder:r,l",
        help="the carried object [m], hanging below the object frame (the tag on top): "
        "carried as part of the arm, kept clear and judged",
    )
    p.add_argument(
        "--clearance",
        type=float,
        default=0.01,
        help="distance [m] every link keeps from obstacles and from the other links (default 0.01)",
    )
    p.add_argument(
        "--contact-clearance",
        type=float,
        default=0.0,
        help="distance [m] the gripper keeps from an approved contact's surface (default 0)",
    )
    p.add_argument(
        "--no-collisions",
        action="store_true",
        help="no collision rows in the optimiser (the judge still reports collisions)",
    )


def _add_output_flags(p: argparse.ArgumentParser) -> None:
    """Where the replay goes, what is written beside it and what it starts from."""
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--no-html", action="store_true", help="do not write replay.html")
    p.add_argument("--no-plots", action="store_true", help="do not write speed.png, errors.png")
    p.add_argument("--verbose", action="store_true", help="show IPOPT's own output")
    p.add_argument(
        "--payload",
        type=float,
        default=0.0,
        metavar="KG",
        help="mass of the carried object [kg], a point mass at the object frame: the joint "
        "efforts stay within 90 %% of the URDF's limits with it (default 0)",
    )
    p.add_argument(
        "--warm-start",
        type=Path,
        metavar="PREVIOUS_DIR",
        help="start IPOPT from the solution and multipliers a previous run wrote into its --out "
        "folder (solver_state.npz), when the problem's structure is the same (a moved "
        "waypoint, a changed tolerance); otherwise a one-line note and the usual start",
    )


def run(args: argparse.Namespace) -> int:
    from tacit.reconstruction.timing import process_age

    started = process_age()
    begin = time.perf_counter()
    code, run = _run(args)
    total = time.perf_counter() - begin + (started or 0.0)
    print(run.timings.line(total, started))
    return code


def _run(args: argparse.Namespace):
    from tacit.commands._args import demo_options, load_demo
    from tacit.core.errors import InputError
    from tacit.reconstruction.problem import OptimizerOptions
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct_files

    baselines = None
    if args.baselines is not None:
        from tacit.reconstruction.baselines import check_inputs, parse_baselines

        baselines = parse_baselines(args.baselines)
        check_inputs(baselines, args.demo is not None)
    if args.knots is None and args.rate < MIN_RATE:
        raise InputError(f"the replay rate must be at least 20 Hz, got {args.rate:g}", "--rate")
    import math

    if not (math.isfinite(args.payload) and args.payload >= 0):
        raise InputError(f"expected a mass of 0 kg or more, got {args.payload:g}", "--payload")
    options = OptimizerOptions(
        rate=args.rate, knots=args.knots, verbose=args.verbose, payload=args.payload
    )
    config = ReconstructionConfig(
        optimizer=options,
        replay_html=not args.no_html,
        plots=not args.no_plots,
        baselines=baselines,
        collisions=collision_settings(args),
        carried=None if args.object is None else parse_object(args.object),
        warm_start_from=args.warm_start,
    )
    options = demo_options(args)
    if args.demo is None and options.given():
        raise InputError("reader flags apply to --demo, and no --demo was given", "--demo")
    demo = None if args.demo is None else load_demo(args, args.demo, "reconstruct")
    base = parse_placement(args.base, "auto", "--base")
    grasp = parse_placement(args.grasp, "ee", "--grasp")
    if isinstance(grasp, str):
        warning = ee_grasp_warning(args.spec, demo)
        if warning:
            sys.stderr.write(f"tacit reconstruct: warning: {warning}\n")
    surfaces, world = None, None
    if args.scene:
        positions = None if demo is None else demo.position[demo.valid]
        from tacit.api import load_scenes

        surfaces, world = load_scenes(args.scene, positions)
    run = reconstruct_files(
        args.spec,
        args.out,
        args.demo,
        args.robot,
        config,
        min_rate=MIN_RATE,
        ee_frame=args.ee_frame,
        demo=demo,
        demo_reader=options.to_parameters(),
        base=base,
        grasp=grasp,
        surfaces=surfaces,
        world=world,
        ends=args.ends,
    )
    note = run.metrics.get("placement", {}).get("ends_note")
    if note:
        sys.stderr.write(f"tacit reconstruct: note: {note}\n")
    if run.placed is not None:
        print(run.placed)
    print(run.table())
    print(f"wrote {', '.join(sorted(run.files))} to {args.out}/")
    for note in run.notes:
        sys.stderr.write(f"tacit reconstruct: {note}\n")
    missed = run.missed()
    if missed:
        sys.stderr.write(
            f"tacit reconstruct: the optimised replay misses {len(missed)} approved "
            f"constraint(s) by the independent check: {'; '.join(missed)} "
            f"(see {args.out}/metrics.json)\n"
        )
    rows = run.metrics.get("optimized", {}).get("collision_rows") or {}
    if rows.get("held") is False:
        sys.stderr.write(
            f"tacit reconstruct: note: the task cannot be held clear of the scene (IPOPT: "
            f"{rows['status']} with {rows['rows']} collision rows); solved without them\n"
        )
    collides = run.collides()
    if collides:
        sys.stderr.write(
            f"tacit reconstruct: the optimised replay collides by the independent check: "
            f"{collides} (see {args.out}/metrics.json)\n"
        )
    if missed or collides:
        return EXIT_MISSED, run
    return 0, run


def collision_settings(args: argparse.Namespace):
    from tacit.core.errors import InputError
    from tacit.reconstruction.collision.rows import CollisionSettings

    for flag, value in (("--clearance", args.clearance),
                        ("--contact-clearance", args.contact_clearance)):  # fmt: skip
        if not value >= 0:
            raise InputError(f"expected a distance >= 0 [m], got {value:g}", flag)
    return CollisionSettings(
        clearance=args.clearance,
        contact_clearance=args.contact_clearance,
        rows=not args.no_collisions,
    )


def parse_object(text: str):
    from tacit.reconstruction.collision.arm import parse_object as parse

    return parse(text)


def ee_grasp_warning(spec_path: str, demo=None, share: float = 0.5) -> str | None:
    """One line when ``--grasp ee`` turns the gripper's approach axis (the ee z, then the
    demonstration's own z) upward for more than ``share`` of the demo: a tracked object whose
    z is up, which takes the default top grasp. Without ``demo``, the spec's start, goal and
    held orientations are counted instead."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    if demo is not None:
        quats, what = demo.quat[demo.valid], "of the demonstration"
    else:
        from tacit.features.spec import load_spec

        spec = load_spec(spec_path)
        quats = [spec.start.orientation, spec.goal.orientation]
        quats += [
            c.orientation for c in spec.constraints if getattr(c, "orientation", None) is not None
        ]
        quats, what = np.asarray(quats, float), "of the spec's poses"
    if not len(quats):
        return None
    up = Rotation.from_quat(quats).as_matrix()[:, 2, 2] > 0.0  # the z axis' world z component
    if up.mean() <= share:
        return None
    return (
        f"--grasp ee points the gripper's approach axis (ee z) upward for {up.mean():.0%} "
        f"{what}: ee is for a recording of the end effector's own pose (kinesthetic teaching, "
        "a robot's logged TCP); a tracked object whose z is up takes the default top grasp"
    )
