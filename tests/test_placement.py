"""Replays of demonstrations recorded elsewhere: --base x,y,z,q | auto, --grasp x,y,z,q | ee.

A generated task is moved into another frame by a known rigid transform (a turn about z and a
shift, as a recording in another robot's base frame is) and replayed with the base chosen: every
constraint is held by the independent checker, and the base found stands upright on the moved
table, clear of the demonstrated path, with every place of the task within the reach margin of
its shoulder. A task that no base can serve is refused naming the constraint that limits it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_problem import A, W, hand_demo, hand_spec

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.features.compile import compile_features
from tacit.features.config import DetectionConfig
from tacit.features.spec import TaskSpec, save_spec
from tacit.features.truth import label, labels_document
from tacit.perception.synthetic import RELEVANT, moved, simulate
from tacit.reconstruction.placement import PlacementConfig, places_of
from tacit.reconstruction.problem import OptimizerOptions
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct
from tacit.robots.reach import reach_of
from tacit.robots.registry import load_robot

YAW = math.radians(123.0)  # the known transform: turned about z, shifted and lowered
SHIFT = np.array([1.3, -0.7, -0.25])
CONFIG = ReconstructionConfig(
    replay_html=False, plots=False, show_progress=False, placement=PlacementConfig()
)


def world2frame() -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("z", YAW).as_matrix()
    out[:3, 3] = SHIFT
    return out


def pose7_matrix(values) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(values[3:]).as_matrix()
    out[:3, 3] = values[:3]
    return out


@pytest.fixture(scope="module")
def elsewhere():
    """carry_glass (a pause, a speed limit, a constant speed, an upright axis hold) moved into
    another frame: the demo, its compiled spec and the moved scene's true surfaces."""
    sim = moved(simulate("carry_glass", seed=2, rate=60.0, noise="default"), world2frame())
    config = DetectionConfig()
    labels = label(sim.clean, sim.surfaces, sim.segments, config)
    for f in labels:
        f["approved"] = f["kind"] in RELEVANT["carry_glass"]
    spec, _ = compile_features(labels_document(labels, sim.surfaces, config), sim.demo)
    return sim.demo, spec, sim.surfaces


@pytest.fixture(scope="module")
def replayed(robot, elsewhere):
    demo, spec, surfaces = elsewhere
    return reconstruct(spec, robot, demo, CONFIG, surfaces=surfaces)


def test_moved_task_is_held_with_the_base_chosen(replayed, elsewhere):
    _, spec, _ = elsewhere
    kinds = {c.kind for c in spec.constraints}
    assert "waypoint" in kinds and kinds & {"orientation_hold", "axis_hold"}  # the upright hold
    opt = replayed.metrics["optimized"]
    assert opt["all_held"], opt["missed"]
    assert opt["held"] == opt["total"] == len(spec.constraints)
    assert replayed.metrics["placement"]["base"] == "auto"


def test_the_base_found_reaches_the_task_standing_upright_on_the_moved_table(
    replayed, elsewhere, robot
):
    demo, spec, surfaces = elsewhere
    base = pose7_matrix(replayed.metrics["base"])
    assert base[2, 2] == pytest.approx(1.0, abs=1e-9)  # upright: a turn about z only
    table = next(s for s in surfaces if s["id"] == "table")
    assert base[2, 3] == pytest.approx(table["point"][2], abs=1e-6)  # on the moved table
    assert table["point"][2] == pytest.approx(SHIFT[2], abs=1e-9)
    reach = reach_of(robot)
    shoulder = reach.shoulder_in_world(base)
    places = places_of(spec, OptimizerOptions(), CONFIG.judge)
    distance = np.linalg.norm(places.points - shoulder, axis=1) - places.tolerance
    assert distance.max() <= 0.9 * reach.radius + 1e-6
    # clear of the demonstrated path
    valid = demo.valid & np.all(np.isfinite(demo.position), axis=1)
    gap = np.linalg.norm(demo.position[valid, :2] - base[:2, 3], axis=1)
    assert gap.min() >= replayed.metrics["placement"]["clearance"] - 0.02
    # the metrics' robot is the placed one: its FK reaches the spec's goal from that base
    assert replayed.robot.base.homogeneous == pytest.approx(base, abs=1e-9)


def test_the_clone_stands_on_the_same_base(replayed):
    assert replayed.clone is not None
    # the clone tracks the demonstration from the chosen base (it could not from the origin)
    assert float(np.median(replayed.clone.position_error)) < 0.01


def test_moved_task_without_a_base_is_out_of_reach_and_says_how_to_place_it(robot, elsewhere):
    demo, spec, _ = elsewhere
    config = ReconstructionConfig(replay_html=False, plots=False, show_progress=False)
    with pytest.raises(InputError) as err:
        reconstruct(spec, robot, demo, config)
    text = str(err.value)
    assert "cannot be held: it is out of panda's reach" in text
    assert "--base auto" in text and "--base x,y,z,qx,qy,qz,qw" in text


def far_spec(distance: float = 3.0) -> TaskSpec:
    """The hand task with a second waypoint ``distance`` [m] along x from the first."""
    far = {"id": "far", "kind": "waypoint", "t_start": 0.9, "t_end": 1.2, "source": [],
           "position": [W[0] + distance, W[1], W[2]], "tolerance": 0.01}  # fmt: skip
    return hand_spec(extra=[far])


def test_no_base_serves_a_task_wider_than_the_reach_naming_the_constraint(robot):
    with pytest.raises(InputError) as err:
        reconstruct(far_spec(), robot, None, CONFIG)
    text = err.value.reason
    assert text.startswith("constraint far (waypoint) cannot be held: no base placement of panda")
    assert "the arm reaches 0.947 m" in text


def test_base_and_grasp_flags_and_what_metrics_and_replay_say(tmp_path):
    save_spec(hand_spec(), tmp_path / "spec.json")
    hand_demo().write(tmp_path / "demo.csv")
    # the default world moved by a known transform: the base given there holds the task
    base = world2frame()
    quat = Rotation.from_matrix(base[:3, :3]).as_quat()
    given = ",".join(f"{v:.12g}" for v in [*base[:3, 3], *quat])
    moved_spec = _moved_hand_spec(base)
    save_spec(moved_spec, tmp_path / "moved.json")
    out = tmp_path / "given"
    code = main(["reconstruct", str(tmp_path / "moved.json"), "--base", given, "--out", str(out)])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    np.testing.assert_allclose(pose7_matrix(metrics["base"]), base, atol=1e-9)
    assert metrics["placement"] == {"base": "given", "grasp": "top"}
    page = (out / "replay.html").read_text()
    x, y, z = base[:3, 3]
    assert f"base at ({x:.3f}, {y:.3f}, {z:.3f}) m, yaw {math.degrees(YAW):.1f} deg" in page
    assert "grasp: top" in page
    # --grasp ee: the demonstration is the ee's own pose (the hand task's poses turned by the
    # top grasp: the ee pointing down), and the replay holds it with the identity grasp
    doc = hand_spec().to_dict()
    down = [1.0, 0.0, 0.0, 0.0]  # a half turn about x
    for pose in (doc["start"], doc["goal"], *doc["constraints"]):
        if "orientation" in pose:
            pose["orientation"] = down
    save_spec(TaskSpec.from_dict(doc), tmp_path / "ee.json")
    for grasp, word in (("ee", "ee"), ("0,0,0,0,0,0,1", "given")):
        out = tmp_path / f"grasp_{word}"
        code = main(["reconstruct", str(tmp_path / "ee.json"), "--grasp", grasp, "--no-html",
                     "--out", str(out)])  # fmt: skip
        metrics = json.loads((out / "metrics.json").read_text())
        assert code == 0 and metrics["optimized"]["all_held"]
        np.testing.assert_allclose(metrics["grasp"], [0, 0, 0, 0, 0, 0, 1], atol=1e-12)
        assert metrics["placement"] == {"base": "default", "grasp": word}


def _moved_hand_spec(transform: np.ndarray) -> TaskSpec:
    """The hand task's spec moved by ``transform`` (4, 4), a turn about z and a shift."""
    rot, shift = transform[:3, :3], transform[:3, 3]
    turn = Rotation.from_matrix(rot)
    doc = hand_spec().to_dict()

    def point(p):
        return list(rot @ np.asarray(p, float) + shift)

    def quat(q):
        return list((turn * Rotation.from_quat(q)).as_quat())

    for end in ("start", "goal"):
        doc[end] = {"position": point(doc[end]["position"]),
                    "orientation": quat(doc[end]["orientation"])}  # fmt: skip
    for c in doc["constraints"]:
        if "position" in c:
            c["position"] = point(c["position"])
        if "orientation" in c:
            c["orientation"] = quat(c["orientation"])
        if "plane" in c:
            c["plane"] = {"normal": list(rot @ c["plane"]["normal"]),
                          "point": point(c["plane"]["point"])}  # fmt: skip
        if "path" in c:
            c["path"] = [[s[0], *point(s[1:])] for s in c["path"]]
    return TaskSpec.from_dict(doc)


@pytest.mark.parametrize(
    "text, why",
    [
        ("1,2,3", "expected x,y,z,qx,qy,qz,qw or auto"),
        ("1,2,3,0,0,0,0", "unit quaternion"),
        ("somewhere", "expected x,y,z,qx,qy,qz,qw or auto"),
    ],
)
def test_a_bad_base_flag_exits_2_naming_it(tmp_path, capsys, text, why):
    save_spec(hand_spec(), tmp_path / "spec.json")
    code = main(["reconstruct", str(tmp_path / "spec.json"), "--base", text,
                 "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "--base" in err[0] and why in err[0]
    assert not (tmp_path / "out").exists()


def test_a_small_arm_is_told_the_task_is_out_of_its_reach_and_how_to_place_it(tmp_path, capsys):
    save_spec(hand_spec(), tmp_path / "spec.json")
    code = main(["reconstruct", str(tmp_path / "spec.json"), "--robot", "so100", "--no-html",
                 "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "out of so100's reach" in err[0]
    assert "--base x,y,z,qx,qy,qz,qw" in err[0] and "--base auto" in err[0]


def test_a_small_arm_with_the_base_chosen_serves_what_it_can_reach(tmp_path):
    """The hand task shrunk to a quarter of its size around its first waypoint: within what the
    SO-ARM100 reaches with its gripper pointing down (a band 0.1-0.25 m from its base, up to
    0.1 m high) from a base the search chooses; from the origin it is out of reach."""
    doc = hand_spec().to_dict()
    centre = np.asarray(W, float)

    def shrink(p):
        return list(centre + 0.25 * (np.asarray(p, float) - centre))

    for end in ("start", "goal"):
        doc[end]["position"] = shrink(doc[end]["position"])
    for c in doc["constraints"]:
        if "position" in c:
            c["position"] = shrink(c["position"])
        if "path" in c:
            c["path"] = [[s[0], *shrink(s[1:])] for s in c["path"]]
        if "plane" in c:
            c["plane"]["point"] = shrink(c["plane"]["point"])
            c["offset"] = 0.25 * c["offset"]
    spec = TaskSpec.from_dict(doc)
    assert np.linalg.norm(np.subtract(spec.start.position, shrink(A))) < 1e-9
    robot = load_robot("so100")
    run = reconstruct(spec, robot, None, CONFIG)
    assert run.metrics["optimized"]["all_held"], run.metrics["optimized"]["missed"]
    assert not np.allclose(run.metrics["base"][:3], 0.0)


def test_the_candidates_tried_first_are_spread_apart():
    from tacit.reconstruction.placement.search import _spread

    # the grid's best are neighbours 5 cm apart; a far one comes later in the ranking
    ranked = [np.array([0.05 * i, 0.0, 0.0, 0.0]) for i in range(4)] + [np.array([1.0, 1, 0, 0])]
    spread = _spread(ranked, 0.1)
    np.testing.assert_allclose([c[0] for c in spread], [0.0, 0.1, 1.0, 0.05, 0.15])
    assert len(spread) == len(ranked)  # reordered, none dropped
    unchanged = _spread(ranked, 0.0)  # no spacing: the ranking as it was
    assert all(np.array_equal(a, b) for a, b in zip(unchanged, ranked, strict=True))
