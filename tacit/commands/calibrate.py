"""``tacit calibrate``: chessboard photos -> camera.json (docs/formats.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="camera intrinsics from chessboard photos",
        description=(
            "Estimate the camera intrinsics (fx, fy, cx, cy and the distortion k1 k2 p1 p2 k3) "
            "from photos of a printed chessboard seen from different angles, and write "
            "camera.json for tacit track."
        ),
    )
    p.add_argument("images", nargs="+", metavar="IMAGE_OR_FOLDER", help="photos or folders")
    p.add_argument(
        "--pattern",
        required=True,
        metavar="COLSxROWS",
        help="inner corners of the chessboard, e.g. 9x6",
    )
    p.add_argument(
        "--square", required=True, type=float, metavar="M", help="edge of one square [m]"
    )
    p.add_argument("--k3", action="store_true", help="also estimate k3 (wide-angle lenses)")
    p.add_argument("--out", required=True, metavar="camera.json", help="output file")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tacit.core.errors import InputError
    from tacit.perception.camera import calibrate

    try:
        cols, rows = (int(v) for v in args.pattern.lower().split("x"))
    except ValueError as err:
        raise InputError(
            f"--pattern: expected COLSxROWS such as 9x6, got {args.pattern!r}"
        ) from err
    paths = []
    for item in args.images:
        path = Path(item)
        if path.is_dir():
            paths += sorted(p for p in path.iterdir() if p.suffix.lower() in SUFFIXES)
        elif path.exists():
            paths.append(path)
        else:
            raise InputError("image or folder not found", str(path))
    result = calibrate(paths, (cols, rows), args.square, fix_k3=not args.k3)
    result.camera.write(args.out)
    cam = result.camera
    sys.stdout.write(
        f"chessboard found in {len(result.used)} of {len(paths)} images; "
        f"RMS reprojection error {result.rms:.3f} px\n"
        f"fx {cam.fx:.2f} fy {cam.fy:.2f} cx {cam.cx:.2f} cy {cam.cy:.2f} "
        f"dist {' '.join(f'{d:.4f}' for d in cam.dist)}\nwrote {args.out}\n"
    )
    return 0
