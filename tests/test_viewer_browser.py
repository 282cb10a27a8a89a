"""replay.html in a real browser: headless Chromium opens it from file:// with no server.

The fixture installs Debian's ``chromium`` package with apt when it is missing (as root; slow
only the first time). One Chromium run takes the screenshot and dumps the DOM, where the page's
probe (``<pre id="tacit-scene">``) lists the scene tree and the renderer's counters. A second
test opens ``tacit view``'s live server and reads the scene tree over the DevTools protocol.
"""

from __future__ import annotations

import asyncio
import html as html_lib
import json
import os
import re
import shutil
import signal
import subprocess

import numpy as np
import pytest
from processes import ctrl_c_stops

from tacit.reconstruction import viewer
from tacit.reconstruction.viewer.meshes import link_mesh
from tacit.robots.registry import load_robot

pytestmark = pytest.mark.browser

WIDTH, HEIGHT = 800, 600  # [px] window
FOV = 75.0  # [deg] vertical field of view of meshcat's default camera


def _install_chromium() -> str | None:
    """Path of chromium, installing the Debian package when missing; None with the reason."""
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found:
        return found
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip("chromium is not installed and apt-get cannot install it here (not root)")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    cmd = ["apt-get", "install", "-y", "-q", "chromium"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    if done.returncode != 0:  # stale package lists: refresh once
        subprocess.run(["apt-get", "update", "-q"], env=env, capture_output=True, timeout=600)
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    found = shutil.which("chromium")
    if not found:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        pytest.skip(f"chromium could not be installed with apt-get: {tail[0]}")
    return found


@pytest.fixture(scope="module")
def chromium() -> str:
    return _install_chromium()


@pytest.fixture(scope="module")
def rendered(chromium, tmp_path_factory):
    """Write a replay page, open it in headless Chromium: (scene, screenshot RGB, probe)."""
    robot = load_robot("panda")
    t = np.arange(0.0, 2.0 + 1e-9, 0.05)
    wave = np.sin(np.pi * t / 2.0)[:, None] * np.array([0.5, 0.2, 0, 0.3, 0, 0.2, 0])
    q_opt, q_cl = robot.q_home + wave, robot.q_home - wave
    spec = {
        "constraints": [
            {"id": "wp1", "kind": "waypoint", "t_start": 0.5, "t_end": 1.0,
             "position": [0.45, 0.1, 0.15], "tolerance": 0.02},
        ]
    }  # fmt: skip
    table = {"id": "table", "normal": [0, 0, 1], "point": [0.5, 0, 0],
             "axes": [[1, 0, 0], [0, 1, 0]], "extent": [[-0.2, 0.2], [-0.3, 0.3]]}  # fmt: skip
    out = tmp_path_factory.mktemp("replay")
    replays = {"optimized": (t, q_opt), "cloned": (t, q_cl)}
    page = viewer.write_replay_html(out, robot, replays, spec=spec, surfaces=[table])
    scene = viewer.build_replay_scene(robot, replays, spec=spec, surfaces=[table])
    shot = out / "shot.png"
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--use-gl=angle",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--mute-audio",
        f"--user-data-dir={out / 'profile'}",
        f"--window-size={WIDTH},{HEIGHT}",
        "--virtual-time-budget=4000",
        f"--screenshot={shot}",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        dom, err = proc.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # our own chromium and its helpers
        proc.communicate()
        pytest.fail("chromium did not finish within 240 s")
    assert shot.is_file(), f"no screenshot; chromium said: {err[-2000:]}"
    from PIL import Image

    rgb = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    found = re.search(r'<pre id="tacit-scene"[^>]*>(.*?)</pre>', dom, re.S)
    assert found, f"the page's probe is not in the DOM; chromium said: {err[-2000:]}"
    probe = json.loads(html_lib.unescape(found.group(1)))
    legend = re.search(r'<div id="tacit-legend">(.*?)</div>', dom, re.S)
    probe["legend"] = html_lib.unescape(re.sub(r"<[^>]+>", " ", legend.group(1))) if legend else ""
    return scene, rgb, probe


def _project(points: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """Pixel (u, v) of world points for meshcat's camera at ``camera`` looking at the origin,
    z up on screen."""
    forward = -camera / np.linalg.norm(camera)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = points - camera
    focal = (HEIGHT / 2) / np.tan(np.radians(FOV / 2))  # [px]
    depth = d @ forward
    return np.column_stack(
        [WIDTH / 2 + focal * (d @ right) / depth, HEIGHT / 2 - focal * (d @ up) / depth]
    )


def _foreground(rgb: np.ndarray) -> np.ndarray:
    """Pixels unlike the background, (H, W) bool. The background is meshcat's vertical
    gradient: per row, the median of the 30 rightmost pixels (nothing is drawn there below
    meshcat's control bar; the page's legend is at the top left)."""
    background = np.median(rgb[:, -30:], axis=1, keepdims=True)
    return np.abs(rgb - background).sum(axis=2) > 60.0


def test_canvas_drew_the_arm_where_it_stands(rendered):
    scene, rgb, probe = rendered
    assert rgb.shape == (HEIGHT, WIDTH, 3)
    mask = _foreground(rgb)
    # the arm's first two links stand on the z axis above the base (world origin), whatever q
    axis = np.column_stack([np.zeros(6), np.zeros(6), np.linspace(0.05, 0.3, 6)])
    uv = np.rint(_project(axis, np.array(viewer.ViewerConfig().camera_position))).astype(int)
    hits = [mask[v - 4 : v + 5, u - 4 : u + 5].mean() for u, v in uv]
    assert min(hits) > 0.5, f"arm pixels along the base axis at {uv.tolist()}: {hits}"
    # far from the arm and the table (bottom-left corner) there is only background
    assert mask[HEIGHT - 120 :, :150].mean() < 0.01
    # the drawing is the scene, not a blank or broken canvas
    assert 0.02 < mask.mean() < 0.6, f"foreground fraction {mask.mean():.3f}"


def test_browser_scene_holds_the_expected_objects(rendered):
    scene, _, probe = rendered
    nodes = {n["path"]: n for n in probe["nodes"]}
    robot = load_robot("panda")
    cell = viewer.ViewerConfig().solid_mesh_cell
    for g in robot.visual_model.geometryObjects:
        mesh = nodes.get(f"/meshcat/optimized/visuals/{g.name}/<object>")
        assert mesh is not None, g.name
        # the browser holds every vertex of the decimated link that the page sent
        sent = link_mesh(g, cell)
        assert mesh["type"] == "Mesh" and mesh["vertices"] == len(sent.vertices) > 30, mesh
    for g in robot.collision_model.geometryObjects:
        mesh = nodes.get(f"/meshcat/cloned/visuals/{g.name}/<object>")
        assert mesh is not None and mesh["type"] == "Mesh" and mesh["vertices"] > 10, g.name
    for path, kind in [
        ("/meshcat/optimized/object/<object>", "Mesh"),
        ("/meshcat/cloned/object/<object>", "Mesh"),
        ("/meshcat/task/optimized_path/<object>", "Line"),
        ("/meshcat/task/cloned_path/<object>", "Line"),
        ("/meshcat/task/constraints/waypoint/wp1/<object>", "Line"),
        ("/meshcat/task/waypoints/wp1/<object>", "Mesh"),
        ("/meshcat/task/surfaces/table/<object>", "Mesh"),
    ]:
        assert nodes.get(path, {}).get("type") == kind, (path, nodes.get(path))
    n_optimized = scene.n_frames["optimized"]
    assert nodes["/meshcat/task/optimized_path/<object>"]["vertices"] == n_optimized
    # WebGL drew triangles, more than once (the animation runs), over the animation's length
    assert probe["frames"] > 1 and probe["triangles"] > 10_000, probe
    assert probe["animation_duration"] == pytest.approx(scene.duration, abs=1e-6)
    # the animation runs at real timing: the held object is where FK puts it at the clip's time
    when = probe["animation_time"]
    assert 0.0 < when <= scene.duration + 1e-6, probe["animation_time"]
    for arm, xyz in scene.object_paths.items():  # world = base frame here (base at the origin)
        times = np.arange(len(xyz)) * 0.05
        expected = [np.interp(when, times, xyz[:, k]) for k in range(3)]
        np.testing.assert_allclose(probe["object_positions"][arm], expected, atol=2e-4)
    for label in ("optimized", "cloned", "waypoint"):
        assert label in probe["legend"], probe["legend"]


_COUNT_MESHES = """(function () {
  var root = viewer.scene_tree.children.meshcat, n = 0;
  if (!root) return [0, viewer.animator.duration];
  function visit(node) {
    if (node.object.type === "Mesh") n++;
    for (var name in node.children) visit(node.children[name]);
  }
  visit(root);
  return [n, viewer.animator.duration];
})()"""


def test_live_viewer_shows_the_scene_in_chromium(chromium, tmp_path):
    """`tacit view` in a real browser: Chromium loads meshcat's page from the live server, gets
    the scene over the websocket; its scene tree, read over the DevTools protocol, holds every
    mesh and the animation."""
    import sys
    import time
    import urllib.request

    from tornado.ioloop import IOLoop
    from tornado.websocket import websocket_connect

    from tacit.core.fileio import write_json
    from tacit.reconstruction.io import write_joint_csv

    robot = load_robot("panda")
    t = np.arange(0.0, 1.5 + 1e-9, 0.05)
    q = robot.q_home + np.sin(np.pi * t)[:, None] * np.array([0.3, 0.1, 0, 0.2, 0, 0, 0])
    write_joint_csv(tmp_path / "optimized.csv", t, q, robot.joint_names)
    write_joint_csv(tmp_path / "cloned.csv", t, q[::-1], robot.joint_names)
    write_json(tmp_path / "metrics.json", {"robot": "panda"})
    scene = viewer.scene_from_folder(tmp_path)
    meshes = sum(
        1
        for c in scene.recorder.commands
        if c["type"] == "set_object"
        and c["object"]["object"]["type"] in ("Mesh", "_meshfile_object")
    )
    view = subprocess.Popen(
        [sys.executable, "-m", "tacit", "view", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ctrl_c_stops,
    )
    browser, log = None, tmp_path / "chromium.log"
    log_file = log.open("w")
    try:
        url = None
        for _ in range(5):
            found = re.search(r"open (http://\S+)", view.stdout.readline())
            if found:
                url = found.group(1)
                break
        assert url, "tacit view printed no URL"
        browser = subprocess.Popen(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=angle",
             "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--remote-debugging-port=0", f"--user-data-dir={tmp_path / 'profile'}",
             f"--window-size={WIDTH},{HEIGHT}", url],
            stdout=subprocess.DEVNULL, stderr=log_file, start_new_session=True,
        )  # fmt: skip
        devtools = None
        for _ in range(300):  # a file, not a pipe: chromium's chatter cannot block it
            found = re.search(r"DevTools listening on (ws://\S+)", log.read_text())
            if found:
                devtools = found.group(1)
                break
            time.sleep(0.1)
        assert devtools, "chromium printed no DevTools address"
        port = re.search(r":(\d+)/", devtools).group(1)
        pages = []
        for _ in range(50):
            listing = urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=5).read()
            pages = [p for p in json.loads(listing) if p.get("type") == "page"]
            if pages:
                break
            time.sleep(0.2)
        assert pages, "chromium opened no page"

        async def poll() -> list:
            ws = await websocket_connect(pages[0]["webSocketDebuggerUrl"], max_message_size=1 << 26)
            result, deadline, ident = [0, 0], time.monotonic() + 90, 0
            while time.monotonic() < deadline:
                ident += 1
                params = {"expression": _COUNT_MESHES, "returnByValue": True}
                request = {"id": ident, "method": "Runtime.evaluate", "params": params}
                await ws.write_message(json.dumps(request))
                while True:
                    reply = json.loads(await ws.read_message())
                    if reply.get("id") == ident:
                        break
                value = reply.get("result", {}).get("result", {}).get("value")
                if value and value[0] >= meshes and value[1] > 0:
                    result = value
                    break
                result = value or result
                await asyncio.sleep(0.5)
            ws.close()
            return result

        count, duration = IOLoop.current().run_sync(poll, timeout=120)
        assert count == meshes, f"the browser shows {count} of {meshes} meshes"
        assert duration == pytest.approx(scene.duration, abs=1e-6)
    finally:
        if browser is not None:
            os.killpg(browser.pid, signal.SIGKILL)  # our chromium and its helpers
            browser.wait()
        log_file.close()
        view.send_signal(signal.SIGINT)
        try:
            assert view.wait(timeout=60) == 0  # on a loaded machine the exit took over 15 s
        except subprocess.TimeoutExpired:
            view.kill()
            raise
