"""The replay scene without a browser: what was sent to meshcat, and the self-contained page."""

from __future__ import annotations

import base64
import json
import os
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from processes import ctrl_c_stops

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.reconstruction import viewer
from tacit.robots.registry import load_robot

RATE = 20.0  # [Hz] optimised replay
DURATION = 3.0  # [s]


@pytest.fixture(scope="module")
def robot():
    base = pin.SE3(pin.utils.rotate("z", 0.3), np.array([0.1, -0.05, 0.02]))
    return load_robot("panda", base=base)


def joint_paths(robot):
    """Optimised replay at 20 Hz and a cloned replay at irregular ~30 Hz times."""
    t = np.arange(0.0, DURATION + 1e-9, 1.0 / RATE)
    wave = np.sin(2 * np.pi * t / DURATION)[:, None] * np.array([0.4, 0.2, 0, 0.3, 0, 0.2, 0])
    q_opt = robot.q_home + wave
    rng = np.random.default_rng(3)
    t_cl = np.cumsum(np.full(80, 1 / 30) + rng.uniform(-0.005, 0.005, 80))
    t_cl -= t_cl[0]
    q_cl = robot.q_home - 0.5 * np.sin(2 * np.pi * t_cl / t_cl[-1])[:, None] * np.array(
        [0.4, 0.1, 0, 0.2, 0, 0.1, 0]
    )
    return t, q_opt, t_cl, q_cl


def task(robot, t, q_opt):
    """A demo (the optimised object path plus noise, starting at t=10 s), a surface and a spec."""
    rng = np.random.default_rng(7)
    object2world = robot.object_placements(q_opt)
    xyz = object2world[:, :3, 3] + rng.normal(0, 0.002, (len(t), 3))
    quat = pin.Quaternion(object2world[0, :3, :3]).coeffs()  # scalar last
    demo = Trajectory(t + 10.0, xyz, np.tile(quat, (len(t), 1)))
    table = {
        "id": "table",
        "normal": [0, 0, 1],
        "point": [0.5, 0.0, 0.0],
        "axes": [[1, 0, 0], [0, 1, 0]],
        "extent": [[-0.3, 0.2], [-0.4, 0.4]],
        "points": 5000,
    }
    wall = {"normal": [1, 0, 0], "point": [0.9, 0.1, 0.2], "axes": [[0, 1, 0], [0, 0, 1]]}
    wall["extent"] = [[-0.1, 0.1], [-0.05, 0.15]]
    spec = {
        "format": "tacit.spec",
        "version": 1,
        "duration": DURATION,
        "start": {"position": list(xyz[0]), "orientation": list(quat)},
        "goal": {"position": list(xyz[-1]), "orientation": list(quat)},
        "constraints": [
            {"id": "wp1", "kind": "waypoint", "t_start": 1.0, "t_end": 1.6,
             "position": [0.45, 0.05, 0.2], "tolerance": 0.02, "source": ["f1"]},
            {"id": "slide", "kind": "surface_contact", "t_start": 0.5, "t_end": 2.0,
             "plane": {"normal": [0, 0, 1], "point": [0.5, 0, 0]}, "offset": 0.02,
             "path": [[0.5, 0.4, 0.0, 0.02], [2.0, 0.6, 0.1, 0.02]], "source": ["f2"]},
            {"id": "wallc", "kind": "surface_contact", "t_start": 2.0, "t_end": 2.5,
             "plane": wall, "offset": 0.01, "source": ["f3"],
             "path": [[2.0, 0.91, 0.1, 0.25], [2.5, 0.91, 0.12, 0.25]]},
            {"id": "slow", "kind": "speed_limit", "t_start": 0.2, "t_end": 2.9,
             "max_speed": 0.1, "source": ["f4"]},
            {"id": "up", "kind": "axis_hold", "t_start": 0.5, "t_end": 2.5, "axis": [0, 0, 1],
             "direction": [0.0, 0.6, 0.8], "tolerance": 0.26, "source": ["f5"]},
        ],
    }  # fmt: skip
    return demo, [table], spec


def unpack_page(html: str) -> list[dict]:
    """The meshcat messages inlined in a page, decoded, each shared array (``tacitShared``) put
    back where the page's script puts it."""
    found = re.search(r"var tacitCommands = (\[.*?\]);\n", html, re.S)
    assert found, "the page holds no inlined scene"
    table = re.search(r"var tacitShared = (\[.*?\]);\n", html, re.S)
    assert table, "the page holds no table of shared arrays"
    shared = [umsgpack.Ext(k, base64.b64decode(data)) for k, data in json.loads(table.group(1))]

    def resolve(value):
        if isinstance(value, dict):
            if set(value) == {"tacit_shared"}:
                return shared[value["tacit_shared"]]
            return {k: resolve(v) for k, v in value.items()}
        if isinstance(value, list):
            return [resolve(v) for v in value]
        return value

    return [resolve(umsgpack.unpackb(base64.b64decode(m))) for m in json.loads(found.group(1))]


def plain_values(value):
    """A decoded message with its arrays as (extension type, bytes) and no uuids (each build
    draws its own), for comparing messages."""
    if isinstance(value, dict):
        return {k: plain_values(v) for k, v in value.items() if k != "uuid"}
    if isinstance(value, list):
        return [plain_values(v) for v in value]
    if isinstance(value, umsgpack.Ext):
        return (value.type, value.data)
    if isinstance(value, str) and re.fullmatch(r"[0-9a-f-]{36}", value):
        return "uuid"
    return value


def objects(scene) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in scene.recorder.commands if c["type"] == "set_object"}


def vertices(obj: dict) -> np.ndarray:
    array = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(getattr(array, "data", array), dtype=np.float32).reshape(-1, 3)


def floats(ext) -> np.ndarray:
    """A Float32Array on the wire (msgpack extension 0x17) as numpy."""
    assert ext.type == 0x17
    return np.frombuffer(ext.data, dtype="<f4").astype(float)


def object_matrix(scene, path: str) -> np.ndarray:
    last = [
        c for c in scene.recorder.commands if c["type"] == "set_transform" and c["path"] == path
    ]
    return np.asarray(last[-1]["matrix"]).reshape(4, 4).T


@pytest.fixture(scope="module")
def scene(robot):
    t, q_opt, t_cl, q_cl = joint_paths(robot)
    demo, surfaces, spec = task(robot, t, q_opt)
    return viewer.build_replay_scene(
        robot, {"optimized": (t, q_opt), "cloned": (t_cl, q_cl)}, spec=spec, demo=demo,
        surfaces=surfaces,
    )  # fmt: skip


def test_scene_holds_both_arms_the_object_and_the_task(robot, scene):
    paths = set(objects(scene))
    for g in robot.visual_model.geometryObjects:
        assert f"/meshcat/optimized/visuals/{g.name}" in paths, g.name
    for g in robot.collision_model.geometryObjects:  # the ghost uses the coarse meshes
        assert f"/meshcat/cloned/visuals/{g.name}" in paths, g.name
    expected = [
        "/meshcat/optimized/object",
        "/meshcat/cloned/object",
        "/meshcat/task/demo_path",
        "/meshcat/task/optimized_path",
        "/meshcat/task/cloned_path",
        "/meshcat/task/constraints/waypoint/wp1",
        "/meshcat/task/constraints/surface_contact/slide",
        "/meshcat/task/constraints/surface_contact/wallc",
        "/meshcat/task/constraints/speed_limit/slow",
        "/meshcat/task/waypoints/wp1",
        "/meshcat/task/surfaces/table",
        "/meshcat/task/surfaces/wallc",
        "/meshcat/task/start",
        "/meshcat/task/goal",
    ]
    for path in expected:
        assert path in paths, path
    # the table surface already shows the plane of "slide": no second box
    assert "/meshcat/task/surfaces/slide" not in paths
    # surfaces in contact are drawn in the surface_contact colour, the others neutral
    blue = viewer._hex(viewer.KIND_COLORS["surface_contact"])
    assert objects(scene)["/meshcat/task/surfaces/table"]["materials"][0]["color"] == blue
    assert objects(scene)["/meshcat/task/surfaces/wallc"]["materials"][0]["color"] == blue
    t, q_opt, _, _ = joint_paths(robot)
    _, surfaces, _ = task(robot, t, q_opt)
    plain = viewer.build_replay_scene(robot, {"optimized": (t, q_opt)}, surfaces=surfaces)
    neutral = viewer._hex(viewer.ViewerConfig().surface_color)
    assert objects(plain)["/meshcat/task/surfaces/table"]["materials"][0]["color"] == neutral
    # the cloned arm is translucent, the optimised one solid in its links' colours
    ghost = objects(scene)["/meshcat/cloned/visuals/panda_link3_0"]
    assert ghost["materials"][0]["transparent"] is True
    assert ghost["materials"][0]["opacity"] == pytest.approx(0.35, abs=1e-12)
    solid = objects(scene)["/meshcat/optimized/visuals/panda_link3_0"]
    assert solid["object"]["type"] == "Mesh"
    assert solid["geometries"][0]["type"] == "BufferGeometry"
    assert not solid["materials"][0].get("transparent", False)


def test_without_surfaces_the_support_is_a_slab_under_the_base(robot, scene):
    t, q_opt, _, _ = joint_paths(robot)
    config = viewer.ViewerConfig()
    plain = viewer.build_replay_scene(robot, {"optimized": (t, q_opt)})
    box = objects(plain)["/meshcat/task/support"]["geometries"][0]
    transforms = {
        c["path"]: np.asarray(c["matrix"], float).reshape(4, 4).T
        for c in plain.recorder.commands
        if c["type"] == "set_transform"
    }
    centre = transforms["/meshcat/task/support"][:3, 3]
    base = robot.base.translation
    # the slab's top face is at the base's height (z = 0.02 m), the base inside it
    assert centre[2] + box["depth"] / 2 == pytest.approx(base[2], abs=1e-9)
    assert box["depth"] == pytest.approx(config.support_thickness, abs=1e-12)
    half = np.array([box["width"], box["height"]]) / 2
    assert np.all(np.abs(base[:2] - centre[:2]) <= half - config.support_margin + 1e-9)
    # and it reaches under the whole object path
    xyz = plain.object_paths["optimized"]
    assert np.all(np.abs(xyz[:, :2] - centre[:2]) <= half - config.support_margin + 1e-9)
    labels = [label for label, _ in plain.recorder.legend]
    assert "support (under the base)" in labels
    # with the scene's surfaces, those are drawn instead
    assert "/meshcat/task/support" not in objects(scene)


def test_paths_waypoints_and_surfaces_are_where_the_task_says(robot, scene):
    t, q_opt, t_cl, q_cl = joint_paths(robot)
    demo, surfaces, spec = task(robot, t, q_opt)
    objs = objects(scene)
    # object paths from Pinocchio FK, in the world (base and grasp applied), float32 on the wire
    for name, (q, n) in {"optimized": (q_opt, len(t)), "cloned": (q_cl, len(t_cl))}.items():
        xyz = vertices(objs[f"/meshcat/task/{name}_path"])
        assert xyz.shape == (n, 3)
        np.testing.assert_allclose(xyz, robot.object_placements(q)[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(vertices(objs["/meshcat/task/demo_path"]), demo.position, atol=1e-6)
    # each constraint colours the demo samples inside its interval (spec time = demo t - t0)
    for c in spec["constraints"]:
        inside = (t >= c["t_start"] - 1e-6) & (t <= c["t_end"] + 1e-6)
        line = objs[f"/meshcat/task/constraints/{c['kind']}/{c['id']}"]
        np.testing.assert_allclose(vertices(line), demo.position[inside], atol=1e-6)
        assert line["materials"][0]["color"] == viewer._hex(viewer.KIND_COLORS[c["kind"]])
    # the waypoint: a sphere of radius its tolerance at its position
    sphere = objs["/meshcat/task/waypoints/wp1"]["geometries"][0]
    assert sphere["type"] == "SphereGeometry" and sphere["radius"] == pytest.approx(0.02)
    np.testing.assert_allclose(
        object_matrix(scene, "/meshcat/task/waypoints/wp1")[:3, 3], [0.45, 0.05, 0.2], atol=1e-12
    )
    # the table: a thin box with its extent, its top face in the plane z = 0
    box = objs["/meshcat/task/surfaces/table"]["geometries"][0]
    assert box["type"] == "BoxGeometry"
    np.testing.assert_allclose([box["width"], box["height"]], [0.5, 0.8], atol=1e-12)
    matrix = object_matrix(scene, "/meshcat/task/surfaces/table")
    np.testing.assert_allclose(matrix[:3, 3], [0.45, 0.0, -box["depth"] / 2], atol=1e-12)
    np.testing.assert_allclose(matrix[:3, :3], np.eye(3), atol=1e-12)
    # the wall from the plane's own extent: centre 0.1 m up v = z, normal along x
    matrix = object_matrix(scene, "/meshcat/task/surfaces/wallc")
    np.testing.assert_allclose(matrix[:3, 2], [1, 0, 0], atol=1e-12)
    wall_box = objs["/meshcat/task/surfaces/wallc"]["geometries"][0]
    np.testing.assert_allclose([wall_box["width"], wall_box["height"]], [0.2, 0.2], atol=1e-12)
    np.testing.assert_allclose(matrix[:3, 3] + matrix[:3, 2] * box["depth"] / 2, [0.9, 0.1, 0.25])
    # the axis hold: a cone of half-angle its tolerance about its direction, apex on the demo
    # path at the middle of its interval (1.5 s), and an arrow along the direction
    cone = objs["/meshcat/task/cones/up/cone"]["geometries"][0]
    assert cone["type"] == "CylinderGeometry" and cone["radiusTop"] == 0.0
    assert cone["radiusBottom"] == pytest.approx(cone["height"] * np.tan(0.26), rel=1e-9)
    matrix = object_matrix(scene, "/meshcat/task/cones/up/cone")
    direction = np.array([0.0, 0.6, 0.8])
    np.testing.assert_allclose(matrix[:3, 1], -direction, atol=1e-12)  # apex (+y) first
    apex = matrix[:3, 3] - direction * cone["height"] / 2
    np.testing.assert_allclose(apex, demo.position[np.argmin(abs(t - 1.5))], atol=1e-9)
    arrow = object_matrix(scene, "/meshcat/task/cones/up/arrow")
    np.testing.assert_allclose(arrow[:3, 1], direction, atol=1e-12)


def test_animation_replays_every_sample_at_its_own_time(robot, scene):
    t, q_opt, t_cl, q_cl = joint_paths(robot)
    anims = [c for c in scene.recorder.commands if c["type"] == "set_animation"]
    assert len(anims) == 1
    assert anims[0]["options"]["play"] is True
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    fps = clips["/meshcat/optimized/object"]["fps"]
    assert fps == pytest.approx(RATE, rel=1e-9)
    assert scene.fps == pytest.approx(RATE, rel=1e-9)
    duration = max(t[-1], t_cl[-1])
    assert scene.duration == pytest.approx(duration, abs=1e-12)
    # every link that moves has a clip; link0, fixed to the base, keeps its placement
    n_visual, n_ghost = robot.visual_model.ngeoms, robot.collision_model.ngeoms
    for name, times in {"optimized": t, "cloned": t_cl}.items():
        arm_clips = {p: c for p, c in clips.items() if p.startswith(f"/meshcat/{name}/")}
        assert f"/meshcat/{name}/visuals/panda_link0_0" not in arm_clips
        assert f"/meshcat/{name}/visuals/panda_link1_0" in arm_clips
        assert len(arm_clips) == (n_visual if name == "optimized" else n_ghost) + 1 - 1
        for path, clip in arm_clips.items():
            assert [tr["name"] for tr in clip["tracks"]] == [".position", ".quaternion"]
            for track in clip["tracks"]:
                keys = floats(track["times"]) / fps
                # one key per sample, at the sample's time, and a hold until the common end
                assert len(keys) == len(times) + 1, path
                np.testing.assert_allclose(keys[:-1], times, atol=1e-5, err_msg=path)
                assert keys[-1] == pytest.approx(duration, abs=1e-5)
                width = 3 if track["type"] == "vector3" else 4
                assert floats(track["values"]).shape == (width * len(keys),), path
    assert scene.n_frames == {"optimized": len(t), "cloned": len(t_cl)}
    # the object is carried at the grasp: its keyed positions in the base frame are the FK ones
    position, _ = clips["/meshcat/optimized/object"]["tracks"]
    keyed = floats(position["values"]).reshape(-1, 3)[:-1]
    object2base = np.linalg.inv(robot.base.homogeneous) @ robot.object_placements(q_opt)
    np.testing.assert_allclose(keyed, object2base[:, :3, 3], atol=1e-6)
    # the link poses: the keyed quaternions of link 4 match Pinocchio's (q and -q alike)
    geom = robot.visual_model.getGeometryId("panda_link4_0")
    _, quaternion = clips["/meshcat/optimized/visuals/panda_link4_0"]["tracks"]
    keyed = floats(quaternion["values"]).reshape(-1, 4)
    assert np.all(np.sum(keyed[1:] * keyed[:-1], axis=1) > 0), "a key flips hemisphere"
    model, data = robot.model, robot.model.createData()
    gdata = robot.visual_model.createData()
    for i in range(len(t)):
        pin.forwardKinematics(model, data, q_opt[i])
        pin.updateGeometryPlacements(model, data, robot.visual_model, gdata)
        expected = pin.Quaternion(gdata.oMg[geom].rotation).coeffs()  # x, y, z, w
        dot = abs(np.dot(keyed[i], expected))
        assert dot == pytest.approx(1.0, abs=1e-6), f"sample {i}"


def child_pids() -> set[int]:
    me, out = os.getpid(), set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == me:
                out.add(int(entry.name))
    return out


def test_page_is_self_contained_and_leaves_no_server(robot, tmp_path):
    t, q_opt, t_cl, q_cl = joint_paths(robot)
    demo, surfaces, spec = task(robot, t, q_opt)
    before = child_pids()
    replays = {"optimized": (t, q_opt), "cloned": (t_cl, q_cl)}
    page = viewer.write_replay_html(
        tmp_path, robot, replays, spec=spec, demo=demo, surfaces=surfaces
    )
    assert child_pids() == before, "writing the page started a process"
    assert page == tmp_path / "replay.html"
    html = page.read_text(encoding="utf-8")
    bundle = viewer.MESHCAT_BUNDLE.read_text(encoding="utf-8")
    assert bundle in html, "the meshcat bundle is not inlined"
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.I)
    assert not re.search(r"<link\b", html, re.I)
    assert not re.search(r"\bwebsocket\b|new WebSocket|viewer\.connect\(", html.replace(bundle, ""))
    # every URL in the page is one of the bundle's own (an XML namespace), none comes from us
    assert html.count("http://") == bundle.count("http://")
    assert html.count("https://") == bundle.count("https://")
    # the inlined scene is the recorded one: meshes, animation and all
    messages = unpack_page(html)
    scene = viewer.build_replay_scene(robot, replays, spec=spec, demo=demo, surfaces=surfaces)
    assert len(messages) == len(scene.recorder.packed())
    # the arrays the page holds once are the recorded ones: every message as it was sent
    sent = [umsgpack.unpackb(m) for m in scene.recorder.packed()]
    assert [plain_values(m) for m in messages] == [plain_values(m) for m in sent]
    table = re.search(r"var tacitShared = (\[.*?\]);\n", html, re.S).group(1)
    inlined = re.search(r"var tacitCommands = (\[.*?\]);\n", html, re.S).group(1)
    assert len(json.loads(table)) >= 2  # each arm's key times at least
    plain = json.dumps([base64.b64encode(m).decode("ascii") for m in scene.recorder.packed()])
    assert len(inlined) + len(table) < 0.97 * len(plain), (len(inlined), len(table), len(plain))
    kinds = [m["type"] for m in messages]
    assert kinds.count("set_animation") == 1
    meshes = [m for m in messages if m["type"] == "set_object" and "optimized/visuals" in m["path"]]
    assert len(meshes) == robot.visual_model.ngeoms
    # the links' own triangles, decimated (viewer.meshes): within a grid cell of the mesh file
    geometry = meshes[1]["object"]["geometries"][0]["data"]
    vertices = np.frombuffer(geometry["attributes"]["position"]["array"].data, "<f4")
    vertices = vertices.reshape(-1, 3)
    original = np.asarray(robot.visual_model.geometryObjects[1].geometry.vertices())
    cell = viewer.ViewerConfig().solid_mesh_cell
    assert len(vertices) < len(original) / 2
    nearest = np.min(np.linalg.norm(original[:, None] - vertices[None, ::7], axis=2), axis=0)
    assert nearest.max() < 2 * cell
    assert np.all(vertices.min(axis=0) >= original.min(axis=0) - 1e-6)
    assert np.all(vertices.max(axis=0) <= original.max(axis=0) + 1e-6)


def test_bad_replays_are_input_errors(robot, tmp_path):
    t, q_opt, _, _ = joint_paths(robot)
    with pytest.raises(InputError, match=r"shape \(N, 7\)"):
        viewer.write_replay_html(tmp_path, robot, {"optimized": (t, q_opt[:, :5])})
    with pytest.raises(InputError, match="strictly increasing"):
        viewer.write_replay_html(tmp_path, robot, {"optimized": (t[::-1], q_opt)})
    with pytest.raises(InputError, match="3 times but"):
        viewer.write_replay_html(tmp_path, robot, {"optimized": (t[:3], q_opt)})
    bad = q_opt.copy()
    bad[4, 2] = np.nan
    with pytest.raises(InputError, match="not finite at sample 4"):
        viewer.write_replay_html(tmp_path, robot, {"optimized": (t, bad)})
    assert not (tmp_path / "replay.html").exists()


def test_pose_matrix_reads_the_metrics_layout():
    matrix = viewer.pose_matrix([0.1, 0.2, 0.3, 0.0, 0.0, np.sin(0.25), np.cos(0.25)])
    np.testing.assert_allclose(matrix[:3, 3], [0.1, 0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(matrix[:3, :3], pin.utils.rotate("z", 0.5), atol=1e-12)
    with pytest.raises(InputError, match="7 numbers"):
        viewer.pose_matrix([1, 2, 3])


@pytest.fixture(scope="module")
def folder(robot, tmp_path_factory):
    """A reconstruction folder as `tacit reconstruct` writes it, plus the spec and demo files."""
    from tacit.core.fileio import write_json
    from tacit.reconstruction.io import write_joint_csv
    from tacit.reconstruction.metrics import pose7

    out = tmp_path_factory.mktemp("reconstruction")
    t, q_opt, t_cl, q_cl = joint_paths(robot)
    demo, surfaces, spec = task(robot, t, q_opt)
    write_joint_csv(out / "optimized.csv", t, q_opt, robot.joint_names)
    write_joint_csv(out / "cloned.csv", t_cl, q_cl, robot.joint_names)
    write_json(out / "spec.json", spec)
    write_json(out / "surfaces.json", {"surfaces": surfaces})
    demo.write(out / "demo.csv")
    metrics = {
        "robot": "panda",
        "ee_frame": robot.ee_frame,
        "grasp": pose7(robot.grasp),
        "base": pose7(robot.base),
        "spec": "spec.json",
        "demo": "demo.csv",
        "surfaces": "surfaces.json",
    }
    write_json(out / "metrics.json", metrics)
    return out


def test_scene_from_folder_reads_what_reconstruct_writes(robot, folder, scene):
    loaded = viewer.scene_from_folder(folder)
    assert loaded.n_frames == scene.n_frames
    assert set(objects(loaded)) == set(objects(scene))  # base and grasp from metrics.json
    for name in ("optimized", "cloned"):  # joint CSVs hold 10 decimals: FK agrees to ~1e-9 m
        np.testing.assert_allclose(loaded.object_paths[name], scene.object_paths[name], atol=1e-6)
    with pytest.raises(InputError, match="no optimized.csv"):
        viewer.scene_from_folder(folder.parent)


def test_tacit_view_serves_the_scene_until_interrupted(folder):
    import signal
    import subprocess
    import sys
    import urllib.request

    from tornado.ioloop import IOLoop
    from tornado.websocket import websocket_connect

    expected = len(viewer.scene_from_folder(folder).recorder.packed())
    cmd = [sys.executable, "-m", "tacit", "view", str(folder)]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ctrl_c_stops
    )
    try:
        url = None
        for _ in range(5):
            line = proc.stdout.readline()
            found = re.search(r"open (http://\S+)", line)
            if found:
                url = found.group(1)
                break
        assert url, f"no URL printed; stderr: {proc.stderr.read() if proc.poll() else ''}"
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        assert "MeshCat.Viewer" in page

        async def receive() -> list[bytes]:
            ws = await websocket_connect(url.replace("http://", "ws://").replace("/static/", "/"))
            got = []
            while len(got) < expected:
                message = await ws.read_message()
                assert message is not None, f"closed after {len(got)} of {expected} messages"
                got.append(message)
            ws.close()
            return got

        messages = IOLoop.current().run_sync(receive, timeout=30)
        kinds = [umsgpack.unpackb(m)["type"] for m in messages]
        assert kinds.count("set_animation") == 1 and kinds.count("set_object") > 30
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=60)  # on a loaded machine the exit took over 15 s
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    assert rc == 0, proc.stderr.read()


def test_scene_from_folder_finds_the_demo_layout(folder, tmp_path):
    """metrics.json without paths: spec.json and demo.csv one level up, as `tacit demo` writes."""
    import shutil

    from tacit.core.fileio import read_json, write_json

    recon = tmp_path / "reconstruction"
    recon.mkdir()
    for name in ("optimized.csv", "cloned.csv"):
        shutil.copy(folder / name, recon / name)
    metrics = {k: v for k, v in read_json(folder / "metrics.json").items() if k in ("robot",)}
    write_json(recon / "metrics.json", metrics)
    bare = set(objects(viewer.scene_from_folder(recon)))
    assert not any(p.startswith("/meshcat/task/constraints") for p in bare)
    shutil.copy(folder / "spec.json", tmp_path / "spec.json")
    shutil.copy(folder / "demo.csv", tmp_path / "demo.csv")
    found = set(objects(viewer.scene_from_folder(recon)))
    assert "/meshcat/task/demo_path" in found
    assert "/meshcat/task/constraints/speed_limit/slow" in found


def _listening_sockets() -> set[tuple[str, int]]:
    """(address, port) of every TCP socket this process listens on, from /proc (Linux)."""
    import ipaddress

    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            link = os.readlink(fd)
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = set()
    for table, width in (("tcp", 4), ("tcp6", 16)):
        path = Path("/proc/net") / table
        if not path.exists():
            continue
        for row in path.read_text().splitlines()[1:]:
            cols = row.split()
            local, state, inode = cols[1], cols[3], cols[9]
            if state != "0A" or inode not in inodes:  # 0A: LISTEN
                continue
            hex_ip, hex_port = local.split(":")
            raw = bytes.fromhex(hex_ip)
            # /proc prints the address as 32-bit words in host (little-endian) order
            raw = b"".join(raw[i : i + 4][::-1] for i in range(0, width, 4))
            found.add((str(ipaddress.ip_address(raw)), int(hex_port, 16)))
    return found


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads Linux's /proc/net/tcp")
def test_live_server_listens_only_on_the_host_it_was_given():
    """meshcat's bridge calls listen(port) with no address; tacit view binds --host only."""
    from types import SimpleNamespace

    from meshcat.servers.tree import SceneTree

    scene = SimpleNamespace(recorder=SimpleNamespace(tree=SceneTree()))
    before = _listening_sockets()
    port = _free_port()
    server = viewer.LiveServer(scene, host="127.0.0.1", port=port)
    try:
        opened = _listening_sockets() - before
        zmq_port = int(server.bridge.zmq_url.rsplit(":", 1)[1])
        assert {p for _, p in opened} == {port, zmq_port}, opened  # HTTP+websocket, ZMQ
        assert {a for a, _ in opened} == {"127.0.0.1"}, opened  # not 0.0.0.0, not ::
        assert server.web_url == f"http://127.0.0.1:{port}/static/"
    finally:
        server.close()
    import time

    for _ in range(100):  # ZMQ's I/O thread closes its socket a moment after close()
        if not _listening_sockets() - before:
            break
        time.sleep(0.05)
    assert not _listening_sockets() - before  # close() releases both
    with pytest.raises(InputError, match="--host"):
        viewer.LiveServer(scene, host="203.0.113.254")  # no address of this machine
