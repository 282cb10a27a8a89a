"""``tacit surfaces``: planar surfaces of a scene, written as ``surfaces.json``."""

from __future__ import annotations

import argparse
import sys

from tacit.commands._args import floats
from tacit.core.errors import InputError

DESCRIPTION = """\
Find the planar surfaces of a scene and write them as surfaces.json (largest first; the first is
the primary surface). SCENE is a point cloud in the world frame (PLY, PCD, XYZ: anything Open3D
reads) or a surfaces.json / features.json to re-read. With --rgbd COLOR DEPTH --intrinsics FILE,
the cloud is back-projected from an RGB-D pair instead (--camera-pose puts it in the world).
Normals point to the free side: towards the sensor when known (--viewpoint, the RGB-D camera, an
organised PCD's VIEWPOINT), else +z for horizontal planes, else towards the rest of the scene.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "surfaces",
        help="planar surfaces of a point cloud or RGB-D pair -> surfaces.json",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", nargs="?", metavar="SCENE", help="point cloud or surfaces JSON")
    p.add_argument("--out", required=True, metavar="FILE", help="surfaces.json to write")
    rgbd = p.add_argument_group("RGB-D input (instead of SCENE)")
    rgbd.add_argument("--rgbd", nargs=2, metavar=("COLOR", "DEPTH"), help="colour and depth image")
    rgbd.add_argument(
        "--intrinsics",
        metavar="FILE",
        help="Open3D camera JSON (width, height, intrinsic_matrix) or tacit camera.json",
    )
    rgbd.add_argument(
        "--depth-scale",
        type=float,
        default=1000.0,
        metavar="UNITS",
        help="depth units per metre (default 1000; TUM RGB-D uses 5000)",
    )
    rgbd.add_argument(
        "--depth-trunc", type=float, default=5.0, metavar="M", help="ignore depth beyond (5 m)"
    )
    rgbd.add_argument(
        "--camera-pose",
        metavar="x,y,z,qx,qy,qz,qw",
        help="camera2world pose (OpenCV camera axes); default: the camera frame is the world",
    )
    cfg = p.add_argument_group("extraction (defaults in brackets)")
    cfg.add_argument("--voxel", type=float, metavar="M", help="voxel downsampling [0.01 m]")
    cfg.add_argument(
        "--threshold", type=float, metavar="M", help="RANSAC inlier distance [adaptive]"
    )
    cfg.add_argument("--min-points", type=int, metavar="N", help="fewest inliers [100]")
    cfg.add_argument("--min-area", type=float, metavar="M2", help="smallest area [0.01 m^2]")
    cfg.add_argument("--max-planes", type=int, metavar="N", help="most surfaces [8]")
    cfg.add_argument(
        "--cluster-gap", type=float, metavar="M", help="gap that separates patches [0.04 m]"
    )
    cfg.add_argument(
        "--axes",
        choices=("svd", "min-area"),
        help="in-plane axes: principal directions (svd, the paper) or the edges of the tightest "
        "rectangle (min-area) [svd]",
    )
    cfg.add_argument("--viewpoint", metavar="x,y,z", help="sensor position in the cloud's frame")
    cfg.add_argument("--seed", type=int, metavar="N", help="RANSAC seed [0]")
    p.set_defaults(run=run)


def _config(args: argparse.Namespace):
    from dataclasses import replace

    from tacit.perception.surfaces import SurfaceConfig

    overrides = {
        "voxel_size": args.voxel,
        "distance_threshold": args.threshold,
        "min_points": args.min_points,
        "min_area": args.min_area,
        "max_planes": args.max_planes,
        "cluster_gap": args.cluster_gap,
        "seed": args.seed,
        "axes": None if args.axes is None else args.axes.replace("-", "_"),
    }
    if args.viewpoint is not None:
        overrides["viewpoint"] = tuple(floats(args.viewpoint, 3, "--viewpoint"))
    return replace(SurfaceConfig(), **{k: v for k, v in overrides.items() if v is not None})


def format_table(surfaces) -> str:
    """A fixed-width table: id, points, normal, point, size, area."""
    header = f"{'id':<11} {'points':>8}  {'normal':<22} {'point [m]':<24} {'size [m]':<13} area"
    lines = [header]
    for s in surfaces:
        normal = " ".join(f"{v:+.3f}" for v in s.normal)
        point = " ".join(f"{v:+.3f}" for v in s.point)
        size = "x".join(f"{v:.3f}" for v in s.size)
        lines.append(f"{s.id:<11} {s.points:>8}  {normal:<22} {point:<24} {size:<13} {s.area:.3f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:

    from tacit.perception.surfaces import load_rgbd_scene, load_scene, write_surfaces

    config = _config(args)
    if args.rgbd:
        if args.scene is not None:
            raise InputError("give either SCENE or --rgbd COLOR DEPTH, not both", "surfaces")
        if not args.intrinsics:
            raise InputError("--rgbd needs --intrinsics FILE", "--intrinsics")
        camera2world = None
        if args.camera_pose:
            from tacit.core.pose import Pose, check_pose7

            position, quat = check_pose7(
                floats(args.camera_pose, 7, "--camera-pose"), "--camera-pose"
            )
            camera2world = Pose.from_pq(position[None], quat[None]).as_matrix()[0]
        surfaces = load_rgbd_scene(
            args.rgbd[0],
            args.rgbd[1],
            args.intrinsics,
            depth_scale=args.depth_scale,
            camera2world=camera2world,
            config=config,
            depth_trunc=args.depth_trunc,
        )
        source = f"{args.rgbd[0]} + {args.rgbd[1]}"
    else:
        if args.scene is None:
            raise InputError(
                "give a SCENE file, or --rgbd COLOR DEPTH --intrinsics FILE", "surfaces"
            )
        surfaces = load_scene(args.scene, config)
        source = args.scene
    write_surfaces(args.out, surfaces, source=source, config=config)
    print(format_table(surfaces))
    if not surfaces:
        sys.stderr.write("tacit surfaces: no plane large enough was found\n")
    print(f"wrote {len(surfaces)} surface(s) to {args.out}")
    return 0
