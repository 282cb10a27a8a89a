"""``tacit view``: serve a reconstruction folder's replay in a live meshcat viewer."""

from __future__ import annotations

import argparse
import sys

DESCRIPTION = """\
Serve the replay of a reconstruction folder (what `tacit reconstruct --out DIR` wrote) in a live
meshcat viewer: the optimised arm (solid) and the cloned arm (translucent) animated at real
timing, the demonstrated path, the constraint intervals coloured by kind along it, the
waypoints and the surfaces. Prints the viewer's URL and serves until Ctrl-C. The folder's
optimized.csv is required; cloned.csv and metrics.json (robot, ee frame, grasp, base, and the
spec/demo/surfaces paths when it records them) are used when present; otherwise spec.json,
demo.csv and surfaces.json in DIR or its parent (the layout of `tacit demo`). For a page that
needs no server, open DIR/replay.html instead.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "view",
        help="serve a reconstruction's replay in a live meshcat viewer",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("folder", metavar="DIR", help="reconstruction folder (optimized.csv, ...)")
    p.add_argument("--open", action="store_true", help="open the viewer in a web browser")
    p.add_argument(
        "--robot", metavar="NAME|URDF", help="robot (default: the one metrics.json names, or panda)"
    )
    p.add_argument("--spec", metavar="FILE", help="task spec to draw (default: metrics.json's)")
    p.add_argument("--demo", metavar="FILE", help="demonstration CSV to draw as the path")
    p.add_argument("--surfaces", metavar="FILE", help="surfaces.json to draw")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    p.add_argument(
        "--port", type=int, metavar="N", help="HTTP port (default: the first free from 7000)"
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import webbrowser

    from tacit.reconstruction.viewer import LiveServer, scene_from_folder

    scene = scene_from_folder(
        args.folder, robot=args.robot, spec=args.spec, demo=args.demo, surfaces=args.surfaces
    )
    server = LiveServer(scene, host=args.host, port=args.port)
    arms = ", ".join(f"{name} ({n} samples)" for name, n in scene.n_frames.items())
    print(f"tacit view: {arms}, {scene.duration:.2f} s at {scene.fps:.3g} Hz", flush=True)
    print(f"tacit view: open {server.web_url}  (Ctrl-C to stop)", flush=True)
    if args.open:
        webbrowser.open(server.web_url, new=2)
    try:
        server.run()
    except KeyboardInterrupt:
        sys.stderr.write("tacit view: stopped\n")
    finally:
        server.close()
    return 0
