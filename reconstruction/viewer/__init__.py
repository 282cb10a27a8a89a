"""Meshcat replays of a reconstruction: the one package that imports meshcat.

- ``scene``: the replay scene (one arm per method, the object, the demonstrated and replayed
  paths, each constraint's drawing, the surfaces), recorded in this process;
- ``page``: the self-contained page of a recorded scene (no server, no network);
- ``replay``: ``replay.html`` written, the scene built and laid out as the page;
- ``server``: ``tacit view``, a reconstruction folder's scene served live by meshcat's bridge.
"""

from tacit.reconstruction.viewer.page import MESHCAT_BUNDLE, static_html
from tacit.reconstruction.viewer.replay import write_replay_html
from tacit.reconstruction.viewer.scene import (
    KIND_COLORS,
    ReplayScene,
    SceneRecorder,
    ViewerConfig,
    build_replay_scene,
)
from tacit.reconstruction.viewer.server import LiveServer, scene_from_folder
from tacit.reconstruction.viewer.shapes import _hex, pose_matrix

__all__ = [
    "KIND_COLORS",
    "MESHCAT_BUNDLE",
    "LiveServer",
    "ReplayScene",
    "SceneRecorder",
    "ViewerConfig",
    "_hex",
    "build_replay_scene",
    "pose_matrix",
    "scene_from_folder",
    "static_html",
    "write_replay_html",
]
