"""The replay scene: what meshcat is told to draw, recorded in this process.

The scene (all in the meshcat tree under ``/meshcat``):

- ``<method>``: one arm per method (``reconstruction.methods``), in the mapping's order: the
  optimised replay with its own (visual) meshes, solid; every other method (naive cloning, a
  DMP, keyframes: ``reconstruction.baselines``) translucent in its colour, with the coarser
  collision meshes; each can be switched off with its object path (its legend checkbox in
  ``replay.html``, or its node under meshcat's *Open Controls*);
- ``<method>/object``: the grasped object, a small box held at the grasp (object2ee);
- ``task/demo_path``: the demonstrated object path (grey line), ``task/<method>_path``: each
  replay's object path, from the robot's forward kinematics;
- ``task/constraints/<kind>/<id>``: the stretch of the demonstrated path inside each
  constraint's time interval, in its kind's colour (the page has a legend);
- the spheres, planes and cones each constraint's drawing asks for (``Constraint.drawing``):
  ``task/waypoints/<id>`` (radius the tolerance), ``task/surfaces/<id>`` (a surface-contact
  plane no listed surface already shows), ``task/cones/<id>/cone`` and ``.../arrow`` (an axis
  hold's cone of allowed axis directions, apex on the path, and an arrow along its direction);
- ``task/surfaces/<id>``: a thin box per surface of ``surfaces.json``, in the surface-contact
  colour when a constraint holds the object to it;
- ``task/start``, ``task/goal``: small spheres;
- ``task/base``: the base's axes (x red, y green, z blue); the page's legend says where the base
  stands and what the grasp is (:func:`placement_notes`), and a base away from the world origin
  is taken out of the view (the root's transform), so the camera looks at the arm and its task.

The arms are animated at real timing: one meshcat ``Animation`` whose key times are the samples'
own times (key = t * fps, meshcat divides by fps), so irregular sampling replays faithfully.
Every pose comes from the robot's own forward kinematics (``Robot.object_placements``,
``Robot.geometry_placements``). The scene is built into a :class:`SceneRecorder`, a stand-in for
meshcat's ZMQ window that keeps the commands and the scene tree in this process (no server, no
subprocess); ``reconstruction.viewer.page`` packs it into ``replay.html`` and
``reconstruction.viewer.server`` serves it live.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
import umsgpack
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.pose import make_continuous
from tacit.features.constraints import KINDS
from tacit.features.constraints.base import Drawing
from tacit.features.spec import drawable
from tacit.reconstruction.methods import DEMO_COLOR, Replay, style
from tacit.reconstruction.viewer.meshes import link_mesh, visual_geometry
from tacit.reconstruction.viewer.obstacles import add_obstacles
from tacit.reconstruction.viewer.shapes import (
    _draw_cone,
    _draw_plane,
    _hex,
    _line,
    _plane_frame,
    _same_plane,
    _surface_box,
    _translation,
)

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.robots.registry import Robot

with warnings.catch_warnings():  # meshcat 0.3 imports pyzmq's deprecated tornado ioloop shim
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation, AnimationClip
    from meshcat.servers.tree import SceneTree, find_node, walk
    from pinocchio.visualize import MeshcatVisualizer

# kind -> RGB in [0, 1]: each kind's own colour (``Constraint.COLOR``), for the legend and tests
KIND_COLORS: dict[str, tuple[float, float, float]] = {k: c.COLOR for k, c in KINDS.items()}


STATIC = 1e-9  # [m, 1] a link whose placement entries vary less than this is not animated


@dataclass(frozen=True)
class ViewerConfig:
    """How the replay scene looks (the methods' colours: ``reconstruction.methods.STYLES``)."""

    ghost_opacity: float = 0.35  # [1] of the translucent arms
    # meshes of the translucent arms: "collision" (coarse, a far smaller page) or "visual"
    ghost_meshes: str = "collision"
    # [m] grid of the vertex clustering of the solid arm's meshes (``viewer.meshes``); 0 sends
    # the mesh files verbatim (a Panda's Collada files are 10 MB of text)
    solid_mesh_cell: float = 0.006
    ghost_mesh_cell: float = 0.01  # [m] the same for the translucent arms' meshes
    show_ghosts: bool = False  # the other methods' arms shown at first (else hidden, one click)
    support_thickness: float = 0.03  # [m] of the slab drawn under the base without surfaces
    support_margin: float = 0.15  # [m] the slab reaches this far beyond the base and the paths
    object_size: tuple[float, float, float] = (0.05, 0.05, 0.05)  # [m] box held at the grasp
    object_color: tuple[float, float, float] = (0.95, 0.85, 0.20)
    surface_thickness: float = 0.004  # [m] of the box drawn for a plane
    surface_color: tuple[float, float, float] = (0.80, 0.76, 0.68)  # surfaces not in contact
    surface_margin: float = 0.05  # [m] around the in-plane path, for a plane with no extent
    waypoint_min_radius: float = 0.01  # [m] sphere radius when the tolerance is smaller
    marker_radius: float = 0.012  # [m] start and goal spheres
    base_axis_length: float = 0.2  # [m] of the base's drawn axes
    camera_position: tuple[float, float, float] = (1.05, -0.9, 0.7)  # [m] world, looks at origin
    repetitions: int = 1000  # animation loops before it stops


class SceneRecorder:
    """A meshcat window that records instead of sending: the commands in order and the scene
    tree exactly as meshcat's server keeps it (an object, properties, a transform and an
    animation per path; a later ``set_object`` replaces the earlier one)."""

    def __init__(self) -> None:
        self.commands: list[dict] = []  # lowered commands, in the order they were sent
        self.tree = SceneTree()
        self.web_url = None
        self.legend: list[tuple[str, tuple[float, float, float]]] = []  # shown by the page
        self.arms: list[str] = []  # meshcat names of the arms (the page probes their objects)
        self.notes: list[str] = []  # lines of text under the legend (the base and the grasp)
        # legend label -> the meshcat paths its checkbox shows and hides (a method's arm and
        # its object path)
        self.toggles: dict[str, list[str]] = {}
        self.hidden: list[str] = []  # legend labels whose nodes start hidden (box unticked)

    # the ViewerWindow interface that meshcat.Visualizer and pinocchio use
    def send(self, command: Any) -> None:
        data = command.lower()
        self.commands.append(data)
        cmd, packed = data["type"], umsgpack.packb(data)
        path = [p for p in data.get("path", "").split("/") if p]
        if cmd == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if cmd == "set_object":
            node.object, node.properties = packed, []
        elif cmd == "set_transform":
            node.transform = packed
        elif cmd == "set_property":
            node.properties.append(packed)
        elif cmd == "set_animation":
            node.animation = packed
        else:
            raise ValueError(f"meshcat command {cmd!r} cannot be recorded")

    def get_scene(self) -> str:
        from tacit.reconstruction.viewer.page import static_html

        return static_html(self)

    def get_image(self):  # pinocchio checks that the viewer can capture
        raise NotImplementedError("a recorded scene has no browser to capture from")

    def packed(self) -> list[bytes]:
        """The scene as meshcat messages in the order the server replays them to a browser."""
        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def paths(self, kind: str = "set_object") -> list[str]:
        """Paths that received a command of this type, in order, without repeats."""
        seen: dict[str, None] = {}
        for c in self.commands:
            if c["type"] == kind:
                seen.setdefault(c.get("path", ""), None)
        return list(seen)


@dataclass
class ReplayScene:
    """A built replay: the recorded scene plus what the tests and ``tacit view`` want to know."""

    recorder: SceneRecorder
    visualizer: Any  # meshcat.Visualizer over the recorder
    duration: float  # [s] of the animation
    fps: float  # [1/s] replay rate of the animation clips
    n_frames: dict[str, int] = field(default_factory=dict)  # arm -> samples animated
    arms: dict[str, str] = field(default_factory=dict)  # arm -> meshcat path of its root
    object_paths: dict[str, np.ndarray] = field(default_factory=dict)  # arm -> (N, 3) [m] world

    def static_html(self) -> str:
        from tacit.reconstruction.viewer.page import static_html

        return static_html(self.recorder)


class _SolidVisualizer(MeshcatVisualizer):
    """Pinocchio's visualizer with each mesh sent decimated, as binary arrays
    (``viewer.meshes``), in its URDF colour, instead of its file verbatim."""

    cell = 0.006  # [m] set per instance from ``ViewerConfig.solid_mesh_cell``
    meshes: dict = {}  # object name -> its decimated mesh, when known (``visual_geometry``)

    def loadMeshFromFile(self, geometry_object):  # noqa: N802 - pinocchio's name
        mesh = self.meshes.get(geometry_object.name)
        if mesh is None:
            mesh = link_mesh(geometry_object, self.cell)
        return mesh if mesh is not None else super().loadMeshFromFile(geometry_object)


class _GhostVisualizer(MeshcatVisualizer):
    """Pinocchio's visualizer with meshes sent as plain geometry (decimated, as the solid arm's,
    when ``cell`` > 0), so that one colour and opacity apply (its own loader keeps a Collada
    file's materials, which ignore colour overrides)."""

    cell = 0.01  # [m] set per instance from ``ViewerConfig.ghost_mesh_cell``
    meshes: dict = {}  # object name -> its decimated mesh, when known (``visual_geometry``)

    def loadMeshFromFile(self, geometry_object):  # noqa: N802 - pinocchio's name
        from pathlib import Path

        mesh = self.meshes.get(geometry_object.name)
        if mesh is None and self.cell > 0:
            mesh = link_mesh(geometry_object, self.cell)
        if mesh is not None:
            return mesh
        if Path(geometry_object.meshPath).suffix.lower() == ".dae":
            return mg.DaeMeshGeometry.from_file(geometry_object.meshPath)
        return super().loadMeshFromFile(geometry_object)


def _check_replay(robot: Robot, name: str, replay: Replay) -> tuple[np.ndarray, np.ndarray]:
    t, q = np.asarray(replay.t, float), np.asarray(replay.q, float)
    if q.ndim != 2 or q.shape[1] != robot.nq:
        raise InputError(
            f"expected joint positions of shape (N, {robot.nq}) for {robot.name}, got {q.shape}",
            name,
        )
    if t.ndim != 1 or len(t) < 2 or not np.all(np.diff(t) > 0):
        raise InputError("expected at least 2 strictly increasing times", f"{name} t")
    if len(t) != len(q):
        raise InputError(f"{len(t)} times but {len(q)} joint configurations", name)
    if not np.all(np.isfinite(q)):
        row = int(np.flatnonzero(~np.all(np.isfinite(q), axis=1))[0])
        raise InputError(f"joint positions are not finite at sample {row}", name)
    return t, q


def _add_arm(
    vis: Any,
    anim: Animation,
    robot: Robot,
    name: str,
    t: np.ndarray,
    q: np.ndarray,
    duration: float,
    fps: float,
    config: ViewerConfig,
    color: tuple[float, float, float] | None,
) -> np.ndarray:
    """Load one arm under ``/meshcat/<name>`` and animate it (``color``: translucent in it, else
    solid with the meshes' own materials); returns object2world (N, 4, 4)."""
    ghost = color is not None
    cell = config.ghost_mesh_cell if ghost else config.solid_mesh_cell
    meshes: dict = {}
    if ghost and config.ghost_meshes == "collision" and robot.collision_model is not None:
        geom = robot.collision_model
    elif cell > 0:  # the decimated visual meshes, read once per machine (``visual_geometry``)
        geom, meshes = visual_geometry(robot, cell)
    else:
        geom = robot.visual_model
    if ghost:
        cls = _GhostVisualizer
    else:
        cls = _SolidVisualizer if config.solid_mesh_cell > 0 else MeshcatVisualizer
    viz = cls(robot.model, None, geom)
    viz.cell, viz.meshes = cell, meshes
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(
        rootNodeName=name, visual_color=[*color, config.ghost_opacity] if ghost else None
    )
    base2world = robot.base.homogeneous
    vis[name].set_transform(base2world)
    viz.display(q[0])  # static placements, including mesh scale, for a browser without animation

    object2world = robot.object_placements(q)
    object2base = np.linalg.inv(base2world) @ object2world
    obj = vis[name]["object"]
    material = mg.MeshLambertMaterial(color=_hex(config.object_color))
    if ghost:
        material = mg.MeshLambertMaterial(
            color=_hex(config.object_color), transparent=True, opacity=config.ghost_opacity
        )
    obj.set_object(mg.Box(list(config.object_size)), material)
    obj.set_transform(object2base[0])

    placements = robot.geometry_placements(q, geom)  # (N, G, 4, 4) in the base frame
    nodes = [
        vis[viz.getViewerNodeName(g, pin.GeometryType.VISUAL)]
        for g in viz.visual_model.geometryObjects
    ]
    keys = np.append(t - t[0], duration) * fps  # hold the last pose until the common end
    index = np.append(np.arange(len(t)), len(t) - 1)
    for g, node in enumerate(nodes):
        if np.ptp(placements[:, g], axis=0).max() > STATIC:  # a fixed link keeps its placement
            anim.clips[node.path] = _clip(keys, placements[index, g], fps)
    anim.clips[obj.path] = _clip(keys, object2base[index], fps)
    return object2world


class _FlatTrack:
    """A meshcat animation track in three.js's flat form (``times``, ``values`` as Float32Array,
    what three.js keeps anyway) instead of one ``{time, value}`` map per key: the same JSON
    track for ``THREE.AnimationClip.parse``, built and packed without per-key Python objects."""

    def __init__(self, name: str, jstype: str, times: np.ndarray, values: np.ndarray):
        self.name, self.jstype = name, jstype
        self.times = np.ascontiguousarray(times, dtype="<f4")
        self.values = np.ascontiguousarray(values, dtype="<f4").reshape(-1)

    def lower(self) -> dict:
        return {
            "name": "." + self.name,
            "type": self.jstype,
            "times": umsgpack.Ext(0x17, self.times.tobytes()),  # 0x17: Float32Array
            "values": umsgpack.Ext(0x17, self.values.tobytes()),
        }


def _clip(keys: np.ndarray, poses: np.ndarray, fps: float) -> AnimationClip:
    """Position and quaternion tracks of poses (K, 4, 4) at key times ``keys`` (K,) [frames]."""
    clip = AnimationClip(fps=fps)
    # x, y, z, w as three.js wants; hemisphere-continuous, so that no key flips sign
    quat = make_continuous(Rotation.from_matrix(poses[:, :3, :3]).as_quat())
    clip.tracks = {
        "position": _FlatTrack("position", "vector3", keys, poses[:, :3, 3]),
        "quaternion": _FlatTrack("quaternion", "quaternion", keys, quat),
    }
    return clip


def _surface_list(surfaces: Any) -> list[dict]:
    if surfaces is None:
        return []
    if isinstance(surfaces, str | os.PathLike):
        from tacit.core.fileio import read_json

        surfaces = read_json(surfaces)
    if isinstance(surfaces, dict):
        surfaces = surfaces.get("surfaces", [])
    return list(surfaces)


def _add_task(
    vis: Any,
    drawings: list[Drawing],
    ends: dict[str, tuple[float, float, float]],
    demo: Trajectory | None,
    surfaces: list[dict],
    replay_paths: dict[str, tuple[np.ndarray, np.ndarray]],
    methods: list[str],
    config: ViewerConfig,
) -> None:
    """Draw the task: paths, the constraints' drawings, surfaces, start and goal.

    replay_paths: arm -> (times (N,) [s] from the replay start, object positions (N, 3) [m])."""
    task = vis["task"]
    demo_t = demo_xyz = None
    if demo is not None:
        valid = np.asarray(getattr(demo, "valid", np.ones(len(demo.t), bool)), bool)
        valid &= np.all(np.isfinite(demo.position), axis=1)
        # spec times count from the start of the demonstration
        demo_t = np.asarray(demo.t, float)[valid] - float(np.asarray(demo.t)[0])
        demo_xyz = np.asarray(demo.position, float)[valid]
        if len(demo_xyz) >= 2:
            task["demo_path"].set_object(_line(demo_xyz, DEMO_COLOR))
    for name, (_, xyz) in replay_paths.items():
        task[f"{name}_path"].set_object(_line(xyz, style(name, methods).color))

    # surfaces a constraint holds the object to are drawn in that constraint's colour
    contact = [
        (np.asarray(p.normal, float), np.asarray(p.point, float), d.color)
        for d in drawings
        for p in d.planes
    ]
    drawn: list[tuple[np.ndarray, np.ndarray]] = []
    for i, s in enumerate(surfaces):
        sid = str(s.get("id", f"surface{i}"))
        normal, point = np.asarray(s["normal"], float), np.asarray(s["point"], float)
        frame = _plane_frame(normal, s.get("axes"))
        (u0, u1), (v0, v1) = s.get("extent", [[-0.25, 0.25], [-0.25, 0.25]])
        center = point + frame[:, 0] * (u0 + u1) / 2 + frame[:, 1] * (v0 + v1) / 2
        colors = [c for n, p, c in contact if _same_plane(frame[:, 2], point, [(n, p)])]
        color = colors[0] if colors else config.surface_color
        _surface_box(vis, f"task/surfaces/{sid}", frame, center, (u1 - u0, v1 - v0), config,
                     color)  # fmt: skip
        drawn.append((frame[:, 2], point))

    path_t, path_xyz = demo_t, demo_xyz
    if path_xyz is None and replay_paths:
        path_t, path_xyz = next(iter(replay_paths.values()))
    for d in drawings:
        inside = None
        if path_xyz is not None and path_t is not None:
            inside = (path_t >= d.t_start - 1e-6) & (path_t <= d.t_end + 1e-6)  # rounded times
            if inside.sum() >= 2:
                task[f"constraints/{d.label}/{d.id}"].set_object(_line(path_xyz[inside], d.color))
        for sphere in d.spheres:
            radius = max(float(sphere.radius), config.waypoint_min_radius)
            material = mg.MeshLambertMaterial(color=_hex(d.color), transparent=True, opacity=0.6)
            node = task[f"{sphere.group}/{d.id}"]
            node.set_object(mg.Sphere(radius), material)
            node.set_transform(_translation(np.asarray(sphere.centre, float)))
        for plane in d.planes:
            normal = np.asarray(plane.normal, float)
            point = np.asarray(plane.point, float)
            if _same_plane(normal / np.linalg.norm(normal), point, drawn):
                continue  # a listed surface already shows this plane
            fallback = None if inside is None else path_xyz[inside]
            _draw_plane(vis, f"task/{plane.group}/{d.id}", plane, d.color, fallback, config)
            drawn.append((normal / np.linalg.norm(normal), point))
        for cone in d.cones:
            if path_xyz is not None and path_t is not None and len(path_t):
                apex = np.array([np.interp(cone.t, path_t, path_xyz[:, i]) for i in range(3)])
                _draw_cone(task[f"{cone.group}/{d.id}"], cone, apex, d.color)
    for key, color in (("start", (0.1, 0.7, 0.1)), ("goal", (0.8, 0.1, 0.1))):
        if key in ends:
            task[key].set_object(
                mg.Sphere(config.marker_radius), mg.MeshLambertMaterial(color=_hex(color))
            )
            task[key].set_transform(_translation(np.asarray(ends[key], float)))


def _arm_label(name: str, methods: list[str], config: ViewerConfig) -> tuple[str, bool]:
    """(legend label, shown at first) of a method's arm: the optimised arm (solid) is shown;
    the others are translucent and, unless ``config.show_ghosts``, hidden until their box is
    ticked, so that one arm is read at a time."""
    if not style(name, methods).ghost:
        return f"{name} (solid)", True
    if config.show_ghosts:
        return f"{name} (translucent)", True
    return f"{name} (translucent, hidden: tick to show)", False


def _add_support(vis: Any, robot: Robot, paths: list[np.ndarray], config: ViewerConfig) -> None:
    """``task/support``: a table slab whose top is at the base's height, under the base and the
    object paths (``paths``: (N, 3) [m] each) plus ``support_margin``, drawn when the scene has
    no surfaces: what the arm stands on."""
    base = robot.base.homogeneous[:3, 3]
    xy = np.vstack([base[None, :2]] + [np.asarray(p, float)[:, :2] for p in paths if len(p)])
    lo = xy.min(axis=0) - config.support_margin
    hi = xy.max(axis=0) + config.support_margin
    center = np.array([*(lo + hi) / 2, base[2]])
    _surface_box(vis, "task/support", np.eye(3), center, tuple(hi - lo), config,
                 config.surface_color, config.support_thickness)  # fmt: skip


def placement_notes(robot: Robot) -> list[str]:
    """The base and the grasp the replays were computed for, in words (the page shows them)."""
    base = robot.base.homogeneous
    yaw = math.degrees(math.atan2(base[1, 0], base[0, 0]))
    tilt = math.degrees(math.acos(float(np.clip(base[2, 2], -1.0, 1.0))))
    x, y, z = base[:3, 3]
    where = f"base at ({x:.3f}, {y:.3f}, {z:.3f}) m, yaw {yaw:.1f} deg"
    if tilt > 1e-6:
        where += f", tilted {tilt:.1f} deg"
    grasp = robot.grasp.homogeneous
    top = np.diag([1.0, -1.0, -1.0])
    if np.allclose(grasp, np.eye(4), atol=1e-9):
        held = "grasp: ee (the demonstration is the end effector's own pose)"
    elif np.allclose(grasp[:3, :3], top, atol=1e-9) and np.allclose(grasp[:3, 3], 0, atol=1e-9):
        held = "grasp: top (the ee z axis along the object's -z)"
    else:
        angle = math.degrees(Rotation.from_matrix(grasp[:3, :3]).magnitude())
        gx, gy, gz = grasp[:3, 3]
        held = f"grasp: object at ({gx:.3f}, {gy:.3f}, {gz:.3f}) m in the ee frame, {angle:.1f} deg"
    return [where, held]


def _add_placement(vis: Any, robot: Robot, recorder: SceneRecorder, config: ViewerConfig) -> None:
    """The base's axes (``task/base``: x red, y green, z blue) and the base and grasp in the
    page's legend; the scene is shown from the base (its position and yaw taken out, a base at
    the world origin changes nothing), so that the camera looks at the arm and its task
    wherever the demonstration was recorded."""
    base = robot.base.homogeneous
    length, width = config.base_axis_length, 0.008
    for i, color in enumerate(((0.9, 0.1, 0.1), (0.1, 0.7, 0.1), (0.1, 0.2, 0.9))):
        size = [width, width, width]
        size[i] = length
        offset = np.eye(4)
        offset[i, 3] = length / 2
        node = vis["task/base"][("x", "y", "z")[i]]
        node.set_object(mg.Box(size), mg.MeshLambertMaterial(color=_hex(color)))
        node.set_transform(base @ offset)
    yaw = math.atan2(base[1, 0], base[0, 0])
    view = np.eye(4)
    view[:3, :3] = Rotation.from_euler("z", -yaw).as_matrix()
    view[:3, 3] = -view[:3, :3] @ base[:3, 3]
    if not np.allclose(view, np.eye(4), atol=1e-12):
        vis.set_transform(view)
    recorder.notes = placement_notes(robot)


def _set_camera(vis: Any, config: ViewerConfig) -> None:
    """Look at the world origin from ``camera_position``. Meshcat's camera rig is
    ``/Cameras/default/rotated`` (x by +90 deg: three.js is y up) and the camera ``<object>``
    inside it, whose position is in the rotated frame: world (x, y, z) is rotated (x, z, -y).
    The orbit controls keep looking at the origin."""
    x, y, z = (float(c) for c in config.camera_position)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])


def build_replay_scene(
    robot: Robot,
    replays: Mapping[str, Replay | tuple],
    spec: Any = None,
    demo: Trajectory | str | os.PathLike | None = None,
    surfaces: Any = None,
    config: ViewerConfig | None = None,
    obstacles: list[dict] | None = None,
    collisions: Mapping[str, dict] | None = None,
) -> ReplayScene:
    """Build the replay scene in memory (no server, no browser).

    robot: a ``robots.registry.Robot`` (placed: its base and grasp are drawn; see
    ``Robot.placed``). replays: method name -> its joint trajectory (``Replay`` or ``(t (N,)
    [s], q (N, nq) [rad])``), in display order; the animation runs at the first one's rate.
    spec: the task spec (``TaskSpec``, its dict, or its path). demo: the demonstration
    (``Trajectory`` or path, world frame). surfaces: ``surfaces.json`` content, its list, or its
    path. obstacles, collisions: the world and each method's collisions (:func:`add_obstacles`).
    """
    config = config or ViewerConfig()
    if not replays:
        raise InputError("expected at least one replay to draw", "replays")
    arms = {name: _check_replay(robot, name, Replay.of(r)) for name, r in replays.items()}
    methods = list(arms)
    if isinstance(demo, str | os.PathLike):
        from tacit.core.trajectory import Trajectory

        demo = Trajectory.read(demo)
    duration = max(ti[-1] - ti[0] for ti, _ in arms.values())
    fps = float(1.0 / np.median(np.diff(arms[methods[0]][0])))

    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    anim = Animation(default_framerate=fps)
    scene = ReplayScene(recorder=recorder, visualizer=vis, duration=float(duration), fps=fps)
    replay_paths: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, (ti, qi) in arms.items():
        look = style(name, methods)
        object2world = _add_arm(vis, anim, robot, name, ti, qi, duration, fps, config,
                                look.color if look.ghost else None)  # fmt: skip
        replay_paths[name] = (ti - ti[0], object2world[:, :3, 3])
        scene.n_frames[name] = len(ti)
        scene.arms[name] = vis[name].path.lower()
    scene.object_paths = {name: xyz for name, (_, xyz) in replay_paths.items()}
    constraints, ends = drawable(spec)
    drawings = [c.drawing() for c in constraints]
    surface_list = _surface_list(surfaces)
    _add_task(vis, drawings, ends, demo, surface_list, replay_paths, methods, config)
    if not surface_list:
        _add_support(vis, robot, [xyz for _, xyz in replay_paths.values()], config)
    if obstacles:
        add_obstacles(vis, obstacles, collisions, replay_paths)
    _add_placement(vis, robot, recorder, config)
    _set_camera(vis, config)
    recorder.arms = methods
    recorder.legend = []
    for name in methods:
        label, shown = _arm_label(name, methods, config)
        recorder.legend.append((label, style(name, methods).color))
        paths = [scene.arms[name], vis["task"][f"{name}_path"].path.lower()]
        recorder.toggles[label] = paths
        if not shown:
            recorder.hidden.append(label)
            for path in paths:
                vis[path].set_property("visible", False)
    if demo is not None:
        recorder.legend.append(("demonstration", DEMO_COLOR))
    labels = {d.label: d.color for d in drawings}
    recorder.legend += list(labels.items())
    if surface_list:
        recorder.legend.append(("surface", config.surface_color))
    else:
        recorder.legend.append(("support (under the base)", config.surface_color))
    vis.set_animation(anim, play=True, repetitions=config.repetitions)
    return scene
