"""Collisions: the scene file, obstacles from a cloud, the arm's shapes and spheres, the smooth
signed distances of the rows, the exemptions and the coal judge."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.perception.world import Obstacle, World, read_scene_file


@pytest.fixture(scope="module")
def parts(robot):
    from tacit.reconstruction.collision.arm import arm_parts

    return arm_parts(robot)


@pytest.fixture(scope="module")
def spheres(parts, tmp_path_factory):
    """Every part's sphere set, fitted once for the module (into a private cache)."""
    import os

    from tacit.reconstruction.collision.spheres import part_spheres

    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))
    try:
        return part_spheres(parts)
    finally:
        if old is None:
            os.environ.pop("XDG_CACHE_HOME")
        else:
            os.environ["XDG_CACHE_HOME"] = old


def _scene(tmp_path, obstacles):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps({"format": "tacit.scene", "version": 1, "obstacles": obstacles}))
    return path


def test_scene_file_reads_every_shape(tmp_path):
    (tmp_path / "part.stl").write_text(
        "solid t\n" + "".join(
            f"facet normal 0 0 0\nouter loop\nvertex {a}\nvertex {b}\nvertex {c}\nendloop\n"
            "endfacet\n"
            for a, b, c in [("0 0 0", "1 0 0", "0 1 0"), ("0 0 0", "0 1 0", "0 0 1"),
                            ("0 0 0", "0 0 1", "1 0 0"), ("1 0 0", "0 1 0", "0 0 1")]
        ) + "endsolid t\n"
    )  # fmt: skip
    path = _scene(tmp_path, [
        {"id": "b", "shape": "box", "size": [0.2, 0.4, 0.1], "pose": [0.5, 0, 0.05, 0, 0, 0, 1]},
        {"id": "s", "shape": "sphere", "radius": 0.1, "pose": [0, 0.5, 0.3, 0, 0, 0, 1]},
        {"id": "c", "shape": "cylinder", "radius": 0.05, "length": 0.4,
         "pose": [0, -0.5, 0.2, 0, 0, 0, 1]},
        {"id": "floor", "shape": "plane", "normal": [0, 0, 2], "point": [0, 0, -0.1]},
        {"id": "m", "shape": "mesh", "path": "part.stl", "pose": [1, 1, 0, 0, 0, 0, 1]},
    ])  # fmt: skip
    world = {o.id: o for o in read_scene_file(path)}
    assert world["b"].distance(np.array([[0.5, 0.0, 0.2]]))[0] == pytest.approx(0.1, abs=1e-12)
    assert world["b"].distance(np.array([[0.5, 0.0, 0.05]]))[0] == pytest.approx(-0.05, abs=1e-12)
    assert world["s"].distance(np.array([[0, 0.5, 0.6]]))[0] == pytest.approx(0.2, abs=1e-12)
    assert world["c"].distance(np.array([[0.15, -0.5, 0.2]]))[0] == pytest.approx(0.1, abs=1e-12)
    assert world["floor"].distance(np.array([[3, 3, 0.0]]))[0] == pytest.approx(0.1, abs=1e-12)
    assert world["floor"].role == "support" and world["b"].role == "obstacle"
    assert world["m"].distance(np.array([[1.1, 1.1, 0.1]]))[0] < 0  # inside the tetrahedron


@pytest.mark.parametrize(
    ("entry", "where"),
    [
        ({"id": "b", "shape": "box", "size": [0.2, -1, 0.1], "pose": [0, 0, 0, 0, 0, 0, 1]},
         "obstacles[0].size"),
        ({"id": "b", "shape": "cone", "pose": [0, 0, 0, 0, 0, 0, 1]}, "obstacles[0].shape"),
        ({"id": "m", "shape": "mesh", "path": "none.stl", "pose": [0, 0, 0, 0, 0, 0, 1]},
         "obstacles[0].path"),
        ({"id": "s", "shape": "sphere", "radius": 0.1, "pose": [0, 0, 0]}, "obstacles[0].pose"),
    ],
)  # fmt: skip
def test_bad_scene_file_names_the_json_path(tmp_path, entry, where):
    path = _scene(tmp_path, [entry])
    with pytest.raises(InputError) as err:
        read_scene_file(path)
    assert err.value.where == f"{path}: {where}"


def test_smooth_signed_distances_are_conservative_and_close():
    """The rows' distances never exceed the exact ones and are within their smoothing bound
    ((ln 3 + ln 2) / 400 m, 4.5 mm) of them."""
    from tacit.reconstruction.collision.rows import signed_distance

    rot = np.eye(4)
    rot[:3, :3] = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    rot[:3, 3] = [0.4, 0.1, 0.2]
    shapes = [
        Obstacle("b", "box", pose=rot, size=np.array([0.2, 0.3, 0.1])),
        Obstacle("c", "cylinder", pose=rot, radius=0.05, length=0.3),
        Obstacle("s", "sphere", pose=rot, radius=0.1),
        Obstacle("p", "plane", normal=np.array([0, 0.6, 0.8]), point=np.array([0, 0, 0.1])),
    ]
    points = np.random.default_rng(0).uniform([0.1, -0.3, -0.1], [0.7, 0.5, 0.5], (400, 3))
    x = ca.MX.sym("x", 3, len(points))
    for o in shapes:
        f = ca.Function("d", [x], [signed_distance(o, x)])
        smooth = np.asarray(f(points.T)).ravel()
        exact = o.distance(points)
        assert np.all(smooth <= exact + 1e-9), o.id
        assert np.max(exact - smooth) < (np.log(3) + np.log(2)) / 400 + 1e-4, o.id


def test_panda_pairs_come_from_its_srdf(robot, parts):
    from tacit.reconstruction.collision.arm import self_pairs, srdf_path

    assert srdf_path(robot).name == "panda.srdf"
    pairs = self_pairs(robot, parts)
    links = {frozenset((parts[i].link, parts[j].link)) for i, j in pairs}
    assert len(pairs) == 44
    assert frozenset(("panda_link1", "panda_link2")) not in links  # adjacent
    assert frozenset(("panda_link1", "panda_hand")) in links


def test_spheres_cover_every_hull_and_the_gripper_tightly(parts, spheres):
    from scipy.spatial import ConvexHull

    from tacit.reconstruction.collision.spheres import sphere_excess

    for part, s in zip(parts, spheres, strict=True):
        hull = ConvexHull(part.hull)
        corners = part.hull[hull.vertices]
        d = np.linalg.norm(corners[:, None] - s[None, :, :3], axis=-1) - s[None, :, 3]
        assert d.min(axis=1).max() <= 1e-9, part.name  # every hull vertex inside a sphere
        excess = sphere_excess(part.hull, s)
        if part.role == "gripper":
            assert excess < 0.008, part.name
        assert excess < 0.02, part.name


def _judge(robot, world, spec_dict=None):
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.collision.judge import collision_judge

    spec = TaskSpec.from_dict(spec_dict or _spec())
    return collision_judge(robot, world, spec)


def _spec(duration=2.0):
    start = {"position": [0.5, 0.0, 0.3], "orientation": [0, 0, 0, 1]}
    return {"format": "tacit.spec", "version": 1, "duration": duration, "start": start,
            "goal": start, "constraints": []}  # fmt: skip


def test_judge_finds_the_hand_in_a_box_and_measures_the_gap(robot):
    """Home configuration held still: a box around the hand collides; moved 5 cm below the
    lowest point of the arm's hulls (the base's) the clearance is that gap, by coal."""
    from tacit.reconstruction.collision.judge import collision_judge  # noqa: F401

    t = np.linspace(0, 2.0, 11)
    q = np.tile(robot.q_home, (len(t), 1))
    hand = robot.frame_placements(robot.q_home[None], "panda_hand")[0][:3, 3]
    box = np.eye(4)
    box[:3, 3] = hand
    judge = _judge(robot, World((Obstacle("box1", "box", pose=box, size=np.full(3, 0.05)),)))
    entry = judge.judge(t, q)
    assert entry["samples"] == entry["of"] == 201
    assert entry["worst"]["obstacle"] == "box1"
    assert entry["worst"]["link"] in ("panda_hand", "panda_link7")
    assert entry["min_clearance"] < -0.01
    lowest = min(
        (p[:3, :3] @ part.hull.T).T[:, 2].min() + p[2, 3]
        for part, p in zip(judge.parts, judge.placements(robot.q_home[None])[0], strict=True)
    )
    floor = Obstacle("floor", "plane", normal=np.array([0, 0, 1.0]),
                     point=np.array([0, 0, lowest - 0.05]), role="obstacle")  # fmt: skip
    clear = _judge(robot, World((floor,))).judge(t, q)
    assert clear["samples"] == 0
    assert clear["min_clearance"] == pytest.approx(0.05, abs=1e-4)


def test_object_resting_on_its_support_is_exempt(robot):
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.collision.arm import Part
    from tacit.reconstruction.collision.exempt import Exemptions

    table = Obstacle("table", "plane", normal=np.array([0, 0, 1.0]), point=np.zeros(3),
                     role="support")  # fmt: skip
    box = Obstacle("box", "box", pose=np.eye(4), size=np.ones(3))
    ex = Exemptions.of(TaskSpec.from_dict(_spec()), World((table, box)), np.zeros(3))
    obj = Part("object", "object", 7, np.eye(4), np.zeros((4, 3)), "object")
    base = Part("base", "panda_link0", 0, np.eye(4), np.zeros((4, 3)), "base")
    t = np.array([0.0, 1.0, 2.0])
    p = np.array([[0.5, 0, 0.3], [0.5, 0, 0.5], [0.5, 0, 0.3]])
    assert ex.exempt(obj, table, t, p).tolist() == [True, False, True]
    assert not ex.exempt(obj, box, t, p).any()
    assert ex.exempt(base, table, t, p).all()


def test_cloud_obstacles_find_the_box_on_the_table():
    from tacit.perception.obstacles import cloud_obstacles
    from tacit.perception.synthetic.scene import Scene, table

    centre, size = np.array([0.5, 0.2, 0.06]), np.array([0.1, 0.08, 0.12])
    scene = Scene([table()], [(centre, size)])
    points = scene.point_cloud(np.random.default_rng(0))
    surfaces = scene.surfaces()
    demo = np.array([[0.4, -0.2, 0.05], [0.6, -0.2, 0.2]])
    found = cloud_obstacles(points, surfaces, demo)
    slabs = [o for o in found if o.role == "support"]
    boxes = [o for o in found if o.shape == "box" and o.role == "obstacle"]
    assert len(slabs) == 1 and slabs[0].distance(np.array([[0.5, 0, 0.01]]))[0] > 0
    assert len(boxes) == 1
    assert np.linalg.norm(boxes[0].pose[:3, 3] - np.r_[centre[:2], 0.06]) < 0.02
    assert boxes[0].distance(centre[None])[0] < -0.03


def test_a_waypoint_inside_an_obstacle_is_refused_before_the_solve(robot):
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct

    spec = _spec()
    waypoint = {"id": "wp", "kind": "waypoint", "t_start": 0.8, "t_end": 1.2, "source": [],
                "position": [0.5, 0.1, 0.25], "tolerance": 0.01}  # fmt: skip
    spec["constraints"] = [waypoint]
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.1, 0.25]
    world = World((Obstacle("box1", "box", pose=pose, size=np.full(3, 0.1), source="s.json"),))
    config = ReconstructionConfig(show_progress=False, replay_html=False, plots=False)
    with pytest.raises(InputError) as err:
        reconstruct(TaskSpec.from_dict(spec), robot, config=config, world=world)
    assert err.value.where == "--scene"
    assert "wp (waypoint)" in err.value.reason and "'box1' (s.json)" in err.value.reason


@pytest.mark.parametrize("text", ["box:0.1,0.1", "cone:1,2", "cylinder:0.03,-0.1", "box:a,b,c"])
def test_bad_object_is_one_line_naming_the_flag(text):
    from tacit.reconstruction.collision.arm import parse_object

    with pytest.raises(InputError) as err:
        parse_object(text)
    assert err.value.where == "--object"


def test_simulate_writes_the_true_obstacles_and_moves_them(tmp_path):
    from tacit.commands._pipeline import write_simulation

    move = np.eye(4)
    move[:3, :3] = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    move[:3, 3] = [0.3, -0.2, 0.0]
    write_simulation("carry_over_box", tmp_path / "a", 0, 30.0, "none", False)
    write_simulation("carry_over_box", tmp_path / "b", 0, 30.0, "none", False, move=move)
    a = {o.id: o for o in read_scene_file(tmp_path / "a" / "scene.json")}
    b = {o.id: o for o in read_scene_file(tmp_path / "b" / "scene.json")}
    assert a["table"].role == "support" and a["box-between"].role == "obstacle"
    assert a["table"].distance(np.array([[0.5, 0.0, 0.01]]))[0] == pytest.approx(0.01, abs=1e-9)
    centre = a["box-between"].pose[:3, 3]
    assert np.allclose(b["box-between"].pose[:3, 3], move[:3, :3] @ centre + move[:3, 3])
    assert set(a) == set(b)


@pytest.mark.slow
def test_the_optimiser_goes_around_a_box_that_the_straight_path_hits(robot):
    """Start to goal in a straight line runs the hand through a box: without collision rows the
    judge finds it; with them the replay keeps clear by the judge, ends held."""
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.collision.rows import CollisionSettings
    from tacit.reconstruction.problem import OptimizerOptions
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct

    spec = _spec(3.0)
    spec["start"] = {"position": [0.45, -0.22, 0.2], "orientation": [0, 0, 0, 1]}
    spec["goal"] = {"position": [0.45, 0.22, 0.2], "orientation": [0, 0, 0, 1]}
    pose = np.eye(4)
    pose[:3, 3] = [0.45, 0.0, 0.2]
    world = World((Obstacle("box1", "box", pose=pose, size=np.array([0.14, 0.08, 0.14])),))
    runs = {}
    for rows in (False, True):
        config = ReconstructionConfig(
            optimizer=OptimizerOptions(knots=31), show_progress=False, replay_html=False,
            plots=False, collisions=CollisionSettings(rows=rows),
        )  # fmt: skip
        runs[rows] = reconstruct(TaskSpec.from_dict(spec), robot, config=config, world=world)
    assert runs[False].metrics["optimized"]["collisions"]["samples"] > 0
    assert runs[False].collides() is not None
    clear = runs[True].metrics["optimized"]["collisions"]
    assert clear["samples"] == 0, clear
    assert clear["min_clearance"] > 0.0
    assert runs[True].held
    assert runs[True].metrics["optimized"]["collision_rows"]["rows"] > 0


def _rows_at_home(robot, floor_z, max_rows):
    from dataclasses import replace

    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.collision.exempt import Exemptions
    from tacit.reconstruction.collision.rows import CollisionSettings, collision_rows

    floor = Obstacle("floor", "plane", normal=np.array([0, 0, 1.0]),
                     point=np.array([0, 0, floor_z]), role="obstacle")  # fmt: skip
    world = World((floor,))
    t = np.linspace(0, 2.0, 11)
    q = np.tile(robot.q_home, (len(t), 1))
    ex = Exemptions.of(TaskSpec.from_dict(_spec()), world, robot.base.translation)
    settings = replace(CollisionSettings(), max_rows=max_rows)
    return collision_rows(robot, world, ex, settings, t, q), q


def test_rows_beyond_the_budget_are_the_nearest(robot):
    """A floor 2 cm under the hand's lowest sphere: every near entry is outside its margin; a
    budget of 12 rows lays out at most 12 of them, none farther than one left out."""
    probe, q = _rows_at_home(robot, -10.0, 2000)
    centres = probe.spheres.world_centres(robot, q[:1])[0]
    lowest = float(np.min(centres[:, 2] - probe.spheres.radius))
    everything, _ = _rows_at_home(robot, lowest - 0.02, 2000)
    rows, _ = _rows_at_home(robot, lowest - 0.02, 12)
    assert everything.count > 12 and not everything.trimmed
    assert 0 < rows.count <= 12 and not rows.over_budget
    assert rows.trimmed == [(everything.count, rows.count)]
    gap = centres[:, 2] - probe.spheres.radius - (lowest - 0.02) - 0.01  # (S,) [m] to margin
    kept = {s for s, _ in rows.obstacle_rows}
    left = {s for s, _ in everything.obstacle_rows} - kept
    assert max(gap[list(kept)]) <= min(gap[list(left)]) + 1e-9


def test_a_warm_start_deep_in_an_obstacle_lays_out_its_deepest_entries(robot):
    """A floor through the arm: more entries inside their margin than the budget of 12; the
    12 deepest are laid out (none shallower than one left out, by the floor's own distance),
    the stage keeps them and its note says how many were inside, and constraint generation
    still adds the entries a solution lacks."""
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.collision.rows import CollisionSettings
    from tacit.reconstruction.collision.stage import laid_out_rows
    from tacit.reconstruction.reconstruct import ReconstructionConfig

    floor_z, clearance = 0.4, CollisionSettings().clearance
    rows, q = _rows_at_home(robot, floor_z, 12)
    everything, _ = _rows_at_home(robot, floor_z, 10**6)
    assert rows.over_budget and rows.count == 12
    assert not everything.over_budget and everything.count > 12
    inside, kept = rows.deep
    assert kept == 12 and inside > 12
    assert rows.trimmed[0][1] == 12
    # the gap [m] to its margin of every sphere (held still: the same at every knot)
    centres = rows.spheres.world_centres(robot, q[:1])[0]
    gap = centres[:, 2] - floor_z - rows.spheres.radius - clearance
    laid = [gap[s] for (s, _), ks in rows.obstacle_rows.items() for _ in ks]
    assert len(laid) == 12 and not rows.self_rows
    assert max(laid) < -0.05  # deep inside, not merely near
    # every entry inside its margin at home that is left out is no deeper than one laid out
    left = [gap[s] for (s, o), ks in everything.obstacle_rows.items()
            for k in ks if k not in rows.obstacle_rows.get((s, o), ()) and gap[s] < 0]  # fmt: skip
    assert len(left) >= inside - 12
    assert max(laid) <= min(left) + 1e-9
    assert min(laid) <= float(gap.min()) + 1e-9  # the deepest sphere of all is among them

    config = ReconstructionConfig(collisions=CollisionSettings(max_rows=12))
    notes: list[str] = []
    spec = TaskSpec.from_dict(_spec())
    staged = laid_out_rows(spec, robot, rows.world, rows.t, q, config, notes)
    assert staged is not None and staged.count == 12 and staged.deep == rows.deep
    assert notes == [
        f"note: {inside} collision entries are inside their margin at the warm start, over "
        "the budget of 12 rows: the 12 deepest laid out (more are added where the solution "
        "still collides; the judge checks every sample)"
    ]
    # a solution as deep as the warm start: generation adds the entries it lacks (unbudgeted)
    assert staged.missing(q) > 0 and staged.count > 12
