"""``replay.html`` written: the replay scene built (``viewer.scene``) and laid out as the
self-contained page (``viewer.page``)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tacit.core.fileio import atomic_open
from tacit.reconstruction.methods import Replay
from tacit.reconstruction.viewer.page import static_html
from tacit.reconstruction.viewer.scene import ViewerConfig, build_replay_scene

if TYPE_CHECKING:
    from tacit.robots.registry import Robot


def write_replay_html(
    out_dir: str | os.PathLike,
    robot: Robot,
    replays: Mapping[str, Replay | tuple],
    spec: Any = None,
    demo: Any = None,
    surfaces: Any = None,
    config: ViewerConfig | None = None,
    obstacles: list[dict] | None = None,
    collisions: Mapping[str, dict] | None = None,
) -> Path:
    """Write ``<out_dir>/replay.html``: every method's replay, the demo path, the constraints'
    drawings and the surfaces, animated at real timing, in one self-contained page.

    Arguments as in :func:`reconstruction.viewer.scene.build_replay_scene`. Returns the path of
    the page. Starts no server and no process.
    """
    scene = build_replay_scene(robot, replays, spec, demo, surfaces, config, obstacles, collisions)
    out = Path(out_dir) / "replay.html"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(out, "w", encoding="utf-8") as f:  # the page says charset utf-8
        f.write(static_html(scene.recorder))
    return out
