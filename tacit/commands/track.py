"""``tacit track``: AprilTag video or image folder -> demonstration CSV (docs/formats.md)."""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help="track an AprilTag through a video into a demonstration CSV",
        description=(
            "Track the object's AprilTag through a video file or an image folder (name order) "
            "and write its pose trajectory (t,x,y,z,qx,qy,qz,qw). With a world tag, poses are in "
            "the world tag's frame, or in the world when --world-pose places that tag; without "
            "one, in the camera frame. Frames without the object tag are left out (gaps)."
        ),
    )
    p.add_argument("source", metavar="VIDEO_OR_FOLDER", help="video file or folder of images")
    p.add_argument(
        "--camera",
        required=True,
        help="camera.json, OpenCV YAML/XML, ROS camera_info YAML or Kalibr camchain "
        "(camchain.yaml#cam1 picks a camera); scaled to the frames when made at another size "
        "of the same aspect ratio",
    )
    p.add_argument(
        "--tag-size",
        required=True,
        type=float,
        metavar="M",
        help="object tag black square edge [m]",
    )
    p.add_argument("--object-tag", required=True, type=int, metavar="ID", help="object tag id")
    p.add_argument("--world-tag", type=int, metavar="ID", help="id of a tag fixed in the world")
    p.add_argument(
        "--world-tag-size",
        type=float,
        metavar="M",
        help="world tag black square edge [m] (default: --tag-size)",
    )
    p.add_argument(
        "--world-pose",
        metavar="x,y,z,qx,qy,qz,qw",
        help="pose of the world tag in the world (default: the world is its frame)",
    )
    p.add_argument(
        "--fps",
        type=float,
        metavar="F",
        help="frame rate [Hz]: needed for an image folder; overrides video timestamps",
    )
    p.add_argument(
        "--family",
        default="tag36h11",
        choices=["tag36h11", "tag36h10", "tag25h9", "tag16h5"],
        help="tag family",
    )
    p.add_argument(
        "--refine",
        default="ecc",
        choices=["ecc", "apriltag", "subpix", "contour", "none"],
        help="corner refinement (default: ecc, the AprilTag quad fit then whole-tag alignment)",
    )
    p.add_argument(
        "--tool-offset", metavar="x,y,z", help="reference point in the object (tag) frame [m]"
    )
    p.add_argument("--out", required=True, metavar="demo.csv", help="output CSV (or .npz)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.commands._args import floats, print_notes
    from tacit.perception.camera import load_camera
    from tacit.perception.tags import DetectorConfig
    from tacit.perception.track import TrackConfig, frame_size, track

    config = TrackConfig(
        tag_size=args.tag_size,
        object_tag=args.object_tag,
        world_tag=args.world_tag,
        world_tag_size=args.world_tag_size,
        world_pose=floats(args.world_pose, 7, "--world-pose") if args.world_pose else None,
        fps=args.fps,
        tool_offset=floats(args.tool_offset, 3, "--tool-offset") if args.tool_offset else None,
        detector=DetectorConfig(family=args.family, refine=args.refine),
    )
    notes: list[str] = []
    camera = load_camera(args.camera, frame_size(args.source, args.fps), notes)
    print_notes("track", notes)
    result = track(args.source, camera, config)
    result.trajectory.write(args.out)
    sys.stdout.write(result.summary() + f"\nwrote {args.out}\n")
    return 0
