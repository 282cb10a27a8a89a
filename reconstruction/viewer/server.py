"""``tacit view``: a reconstruction folder's replay scene, served live by meshcat's bridge.

:func:`scene_from_folder` rebuilds the scene of what ``tacit reconstruct`` wrote (the joint CSVs
of every method, ``metrics.json``'s robot, ee frame, base and grasp, and the spec, demo and
surfaces it names); :class:`LiveServer` hands that scene tree to meshcat's tornado/ZMQ bridge
in this process, every socket bound to the host it was given (default loopback).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import pinocchio as pin

from tacit.core.errors import InputError
from tacit.reconstruction.methods import Replay
from tacit.reconstruction.viewer.scene import ReplayScene, ViewerConfig, build_replay_scene
from tacit.reconstruction.viewer.shapes import pose_matrix


# ----- a reconstruction folder, served live --------------------------------------------------
def _resolve(folder: Path, name: Any) -> Path | None:
    """A path recorded in metrics.json: absolute, or relative to the folder, or to the cwd."""
    if not name:
        return None
    path = Path(str(name)).expanduser()
    if path.is_absolute():
        return path
    return folder / path if (folder / path).exists() else path


def _beside(folder: Path, name: str) -> Path | None:
    for where in (folder, folder.parent):
        if (where / name).is_file():
            return where / name
    return None


def scene_from_folder(
    folder: str | os.PathLike,
    robot: str | None = None,
    spec: str | os.PathLike | None = None,
    demo: str | os.PathLike | None = None,
    surfaces: str | os.PathLike | None = None,
    config: ViewerConfig | None = None,
) -> ReplayScene:
    """The replay scene of a ``reconstruct`` output folder (docs/formats.md).

    Reads ``optimized.csv`` and every other method's ``<method>.csv`` (``metrics.json``'s
    ``methods``; else ``cloned.csv`` when present) and ``metrics.json`` (robot, ee frame, grasp,
    base; and ``spec``, ``demo``, ``surfaces`` paths when it records them; else
    ``spec.json``, ``demo.csv``, ``surfaces.json`` (or the surfaces listed in ``features.json``)
    in the folder or its parent, as ``tacit demo`` lays them out). ``robot``, ``spec``, ``demo``
    and ``surfaces`` override all that.
    """
    from tacit.core.fileio import read_json
    from tacit.reconstruction.io import read_joint_csv
    from tacit.robots.registry import load_robot

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(
            "expected a reconstruction folder (from `tacit reconstruct --out`)", str(folder)
        )
    optimized = folder / "optimized.csv"
    if not optimized.is_file():
        raise InputError("no optimized.csv here: not a reconstruction folder", str(folder))
    metrics = read_json(folder / "metrics.json") if (folder / "metrics.json").is_file() else {}
    name = robot or metrics.get("robot") or "panda"
    loaded = load_robot(name, ee_frame=None if robot else metrics.get("ee_frame"))
    if not robot:  # the placement the replay was computed for
        placement = {
            key: pin.SE3(pose_matrix(metrics[key], f"metrics.json: {key}"))
            for key in ("base", "grasp")
            if metrics.get(key) is not None
        }
        loaded = loaded.placed(**placement)
    names = loaded.joint_names
    # every method's joint CSV, in the order metrics.json lists them (optimized first)
    methods = [m for m in metrics.get("methods", []) if (folder / f"{m}.csv").is_file()]
    methods = methods or [m for m in ("optimized", "cloned") if (folder / f"{m}.csv").is_file()]
    replays = {}
    for method in methods:
        t, q, _ = read_joint_csv(folder / f"{method}.csv", names)
        replays[method] = Replay(t, q)
    spec_path = Path(spec) if spec else _resolve(folder, metrics.get("spec"))
    demo_path = Path(demo) if demo else _resolve(folder, metrics.get("demo"))
    recorded_reader = None if demo else metrics.get("demo_reader")  # how reconstruct read it
    surfaces_path = Path(surfaces) if surfaces else _resolve(folder, metrics.get("surfaces"))
    # not recorded: the files of `tacit demo`'s layout, in the folder or the one above it
    spec_path = spec_path or _beside(folder, "spec.json")
    demo_path = demo_path or _beside(folder, "demo.csv")
    surfaces_path = (
        surfaces_path or _beside(folder, "surfaces.json") or _beside(folder, "features.json")
    )
    return build_replay_scene(
        loaded,
        replays,
        spec=spec_path,
        demo=None if demo_path is None else _read_demo(demo_path, recorded_reader),
        surfaces=surfaces_path,
        config=config,
    )


def _bound_bridge_class() -> type:
    """Meshcat's ``ZMQWebSocketBridge`` with every socket on the bridge's own ``host``.

    meshcat 0.3.2 binds its ZMQ socket to ``tcp://host:port`` but starts the HTTP/websocket
    server with ``app.listen(port)``, i.e. on every interface (0.0.0.0 and [::]); the subclass
    passes ``address=host`` to tornado's ``listen``, and gives an IPv6 host the brackets and the
    socket option that ZMQ needs."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import zmq
        from meshcat.servers.zmqserver import ZMQWebSocketBridge
        from zmq.eventloop.zmqstream import ZMQStream

    class BoundBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_on_host(port: int, **kwargs: Any):
                self.http_server = listen(port, address=self.host, **kwargs)
                return self.http_server

            app.listen = listen_on_host
            return app

        def setup_zmq(self, url: str):
            zmq_socket = self.context.socket(zmq.REP)
            if ":" in self.host:  # IPv6: meshcat wrote tcp://::1:6000
                zmq_socket.setsockopt(zmq.IPV6, 1)
                url = f"tcp://[{self.host}]:{url.rsplit(':', 1)[1]}"
            try:
                zmq_socket.bind(url)
            except zmq.ZMQError:
                zmq_socket.close(linger=0)
                raise
            zmq_stream = ZMQStream(zmq_socket)
            zmq_stream.on_recv(self.handle_zmq)
            return zmq_socket, zmq_stream, url

    return BoundBridge


class LiveServer:
    """Meshcat's tornado + ZMQ bridge in this process, holding a built scene: every browser
    that connects gets the whole scene (the ZMQ socket also accepts further meshcat commands).
    Both the HTTP/websocket server and the ZMQ socket listen on ``host`` only."""

    def __init__(self, scene: ReplayScene, host: str = "127.0.0.1", port: int | None = None):
        import socket

        try:  # an address that is not this machine's would make meshcat try 1000 ports
            family = socket.AF_INET6 if ":" in host else socket.AF_INET
            with socket.socket(family, socket.SOCK_STREAM) as probe:
                probe.bind((host, 0))
        except OSError as err:
            raise InputError(f"cannot listen on {host} ({err.strerror or err})", "--host") from err
        try:
            self.bridge = _bound_bridge_class()(host=host, port=port)
        except OSError as err:
            raise InputError(f"cannot listen on {host}:{port} ({err.strerror})", "--port") from err
        self.bridge.tree = scene.recorder.tree
        self.web_url: str = self.bridge.web_url
        if ":" in host:  # meshcat writes http://::1:7000/static/
            self.web_url = f"http://[{host}]:{self.bridge.fileserver_port}/static/"

    def run(self) -> None:
        """Serve until the loop is stopped (``stop``) or interrupted (Ctrl-C)."""
        self.bridge.run()

    def stop(self) -> None:
        """Stop ``run`` (safe from another thread or a signal handler)."""
        self.bridge.ioloop.add_callback(self.bridge.ioloop.stop)

    def close(self) -> None:
        """Close the ZMQ socket and the HTTP/websocket server."""
        self.bridge.zmq_stream.close()
        self.bridge.zmq_socket.close(linger=0)
        self.bridge.http_server.stop()


def _read_demo(path: Path, reader: dict | None):
    """The demonstration at ``path``, with the reader options reconstruct recorded."""
    from tacit.perception.readers import ReadOptions, read_demo

    return read_demo(path, ReadOptions.from_parameters(reader, "metrics.json: demo_reader"))
