"""The robot registry: every arm loads with its ee frame, home, grasp, limits; grippers locked."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tacit.core.errors import InputError
from tacit.robots.kinematics import frame_id
from tacit.robots.registry import (
    DEFAULT_ROBOT,
    REGISTRY,
    _add_tcp_frame,
    known_robots,
    load_robot,
    robots_dir,
)

# name -> (arm dof, ee frame)
EXPECTED = {
    "panda": (7, "panda_hand_tcp"),
    "ur3": (6, "tool0"),
    "ur5": (6, "tool0"),
    "ur10": (6, "tool0"),
    "z1": (6, "z1_tcp"),
    "xarm7": (7, "link_eef"),
    "kinova": (6, "kinova_tcp"),
    "so100": (5, "so100_tcp"),
    "so101": (5, "so101_tcp"),
}
SMALL_ARMS = {"so100", "so101"}  # reach about 0.3 m: their home sits nearer the base


def test_registry_lists_every_arm_default_first():
    assert known_robots()[0] == DEFAULT_ROBOT == "panda"
    assert set(known_robots()) == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_robot_loads_with_arm_joints_only(name):
    robot = load_robot(name)
    dof, ee = EXPECTED[name]
    assert robot.nq == robot.nv == dof, f"{name}: nq={robot.nq}, nv={robot.nv}"
    assert robot.ee_frame == ee
    assert len(robot.joint_names) == dof
    assert not any(re.search("finger|gripper|jaw", j, re.I) for j in robot.joint_names), (
        f"{name}: gripper joint left unlocked: {robot.joint_names}"
    )
    assert np.all(robot.lower < robot.upper)
    assert np.all(robot.upper - robot.lower <= 4 * np.pi + 1e-9)
    assert np.all(robot.velocity_limit > 0)
    np.testing.assert_array_equal(robot.base.homogeneous, np.eye(4))
    # top grasp: object2ee is a half turn about x, at the TCP
    np.testing.assert_allclose(robot.grasp.rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    np.testing.assert_allclose(robot.grasp.translation, 0.0)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_home_puts_the_ee_top_down_in_the_workspace(name):
    robot = load_robot(name)
    assert robot.within_limits(robot.q_home).all(), f"{name}: home outside the joint limits"
    ee2world = robot.ee_placements(robot.q_home)[0]
    x, y, z = ee2world[:3, 3]
    x_min = 0.2 if name in SMALL_ARMS else 0.3
    assert x_min - 1e-3 <= x <= 0.7 and -0.3 <= y <= 0.3 and 0.0 < z <= 0.5, f"{name}: {x, y, z}"
    tilt = np.arccos(np.clip(-ee2world[2, 2], -1, 1))
    assert tilt < 2e-3, f"{name}: ee z axis is {np.degrees(tilt):.3f} deg from straight down"
    # the held object is then upright, axes along the world's
    object2world = robot.object_placements(robot.q_home)[0]
    np.testing.assert_allclose(object2world[:3, :3], np.eye(3), atol=3e-3)


def test_panda_tcp_is_0_1034_m_along_the_hand_z_axis():
    robot = load_robot("panda")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_home)
    hand = data.oMf[frame_id(robot.model, "panda_hand")]
    tcp = data.oMf[frame_id(robot.model, "panda_hand_tcp")]
    rel = hand.actInv(tcp)
    np.testing.assert_allclose(rel.translation, [0.0, 0.0, 0.1034], atol=1e-9)
    np.testing.assert_allclose(rel.rotation, np.eye(3), atol=1e-9)


def test_tcp_frame_is_added_when_the_urdf_lacks_it():
    xml = (robots_dir() / REGISTRY["panda"].urdf).read_text()
    reference = pin.buildModelFromXML(xml)
    root = ET.fromstring(xml)
    for element in list(root):
        if element.get("name") in ("panda_hand_tcp", "panda_hand_tcp_joint"):
            root.remove(element)
    model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    assert not model.existFrame("panda_hand_tcp")
    spec = REGISTRY["panda"]
    _add_tcp_frame(
        model, "panda_hand_tcp", spec.tcp_parent, pin.SE3(np.eye(3), np.r_[0, 0, 0.1034])
    )
    q = pin.neutral(model)
    for m in (model, reference):
        data = m.createData()
        pin.framesForwardKinematics(m, data, q)
        m.tcp = data.oMf[frame_id(m, "panda_hand_tcp")].homogeneous
    np.testing.assert_allclose(model.tcp, reference.tcp, atol=1e-12)


# A one-joint arm whose link is drawn with the mesh MESH (a URDF ``filename``)
_ONE_JOINT_URDF = """<robot name="one">
  <link name="base"/>
  <link name="arm"><visual><geometry><mesh filename="MESH"/></geometry></visual></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""
_STL = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\n"
_STL += "endloop\nendfacet\nendsolid t\n"


def _one_joint_arm(folder: Path, mesh: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    urdf = folder / "one.urdf"
    urdf.write_text(_ONE_JOINT_URDF.replace("MESH", mesh))
    return urdf


@pytest.mark.parametrize(
    "path", ["panda_description/urdf/panda.urdf", "ur_description/urdf/ur5_gripper.urdf",
             "ur_description/urdf/ur10_joint_limited_robot.urdf"],
)  # fmt: skip
def test_example_robot_data_urdf_by_path_finds_its_meshes(path):
    """package://example-robot-data/robots/... resolves from the folder of that name above it."""
    robot = load_robot(str(robots_dir() / path))
    robot.require_meshes()
    # (primitive shapes, the UR gripper's boxes, have a meshPath like "BOX")
    meshes = [g.meshPath for g in robot.visual_model.geometryObjects if "/" in g.meshPath]
    assert meshes and all(Path(m).is_file() for m in meshes), meshes


def test_package_uris_resolve_like_ros_tools(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    # 1. the folder named like the package above the URDF
    (tmp_path / "my_arm" / "meshes").mkdir(parents=True)
    (tmp_path / "my_arm" / "meshes" / "link.stl").write_text(_STL)
    urdf = _one_joint_arm(tmp_path / "my_arm" / "urdf", "package://my_arm/meshes/link.stl")
    robot = load_robot(str(urdf))
    robot.require_meshes()
    assert robot.visual_model.geometryObjects[0].meshPath == str(
        tmp_path / "my_arm" / "meshes" / "link.stl"
    )
    # 2. a folder whose package.xml names the package
    (tmp_path / "checkout").mkdir()
    (tmp_path / "checkout" / "package.xml").write_text("<package><name>arm_pkg</name></package>")
    (tmp_path / "checkout" / "link.stl").write_text(_STL)
    load_robot(str(_one_joint_arm(tmp_path / "checkout" / "u", "package://arm_pkg/link.stl")))
    # 3. ROS_PACKAGE_PATH
    (tmp_path / "ws" / "shared_meshes").mkdir(parents=True)
    (tmp_path / "ws" / "shared_meshes" / "link.stl").write_text(_STL)
    urdf = _one_joint_arm(tmp_path / "elsewhere", "package://shared_meshes/link.stl")
    assert "shared_meshes" in load_robot(str(urdf))._missing_meshes[0]
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{tmp_path / 'nothing'}:{tmp_path / 'ws'}")
    robot = load_robot(str(urdf))
    robot.require_meshes()
    assert Path(robot.visual_model.geometryObjects[0].meshPath).is_file()
    # 4. a plain relative path, relative to the URDF's folder
    robot = load_robot(str(_one_joint_arm(tmp_path / "ws" / "shared_meshes", "link.stl")))
    assert robot.visual_model.ngeoms == 1


def test_a_mesh_that_cannot_be_found_names_the_urdf_and_the_package(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    urdf = _one_joint_arm(tmp_path / "robot", "package://no_such_pkg/meshes/link.dae")
    robot = load_robot(str(urdf))  # the kinematics need no mesh
    assert robot.nq == 1
    with pytest.raises(InputError) as info:
        robot.require_meshes()
    message = str(info.value)
    assert str(urdf) in message and "package 'no_such_pkg' not found" in message
    assert "\n" not in message
    with pytest.raises(InputError, match="no_such_pkg"):
        robot.visual_model  # noqa: B018 - the viewer's way in fails the same way
    # the package exists but not the file
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    urdf = _one_joint_arm(tmp_path / "pkg" / "urdf", "package://pkg/meshes/gone.dae")
    with pytest.raises(InputError, match="no file 'meshes/gone.dae' in package 'pkg'"):
        load_robot(str(urdf)).require_meshes()


def test_unknown_name_lists_the_known_robots():
    with pytest.raises(InputError) as info:
        load_robot("robby")
    message = str(info.value)
    assert "robby" in message
    assert all(name in message for name in EXPECTED)


def test_any_urdf_by_path_locks_joints_off_the_ee_chain(tmp_path):
    urdf = robots_dir() / REGISTRY["panda"].urdf
    # the last frame of the Panda URDF is panda_hand_tcp: fingers are locked
    robot = load_robot(str(urdf))
    assert robot.ee_frame == "panda_hand_tcp" and robot.nq == 7
    assert set(robot.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    # an explicit ee frame on a finger keeps that finger's joint and locks the other
    finger = load_robot(str(urdf), ee_frame="panda_leftfinger")
    assert finger.nq == 8 and "panda_finger_joint1" in finger.joint_names
    with pytest.raises(InputError, match="not_a_frame"):
        load_robot(str(urdf), ee_frame="not_a_frame")
    with pytest.raises(InputError, match="not found"):
        load_robot(str(tmp_path / "missing.urdf"))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link></robot>")
    with pytest.raises(InputError, match=r"bad.urdf:1:\d+"):
        load_robot(str(bad))
    robot_only = tmp_path / "empty.urdf"
    robot_only.write_text('<robot name="r"><link name="a"/><joint name="j" type="ball"/></robot>')
    with pytest.raises(InputError, match="empty.urdf"):
        load_robot(str(robot_only))


def test_an_ee_frame_up_the_arm_locks_the_wrist_at_home():
    full = load_robot("panda")
    robot = load_robot("panda", ee_frame="panda_link6")
    assert robot.nq == 6 and robot.joint_names == full.joint_names[:6]
    np.testing.assert_allclose(robot.q_home, full.q_home[:6])
    assert robot.locked_joints["panda_joint7"] == pytest.approx(full.q_home[6])
    # the link6 frame is where the full model puts it at home
    np.testing.assert_allclose(
        robot.ee_placements(robot.q_home), full.frame_placements(full.q_home, "panda_link6")
    )


def test_continuous_joints_become_revolute_within_two_pi():
    robot = load_robot("kinova")
    raw = pin.buildModelFromUrdf(str(robots_dir() / REGISTRY["kinova"].urdf))
    assert raw.nq == 9 and raw.nv == 6  # three continuous joints as (cos, sin)
    assert robot.nq == robot.nv == 6
    continuous = [robot.joint_names.index(f"j2s6s200_joint_{k}") for k in (1, 4, 6)]
    np.testing.assert_allclose(robot.lower[continuous], -2 * np.pi)
    np.testing.assert_allclose(robot.upper[continuous], 2 * np.pi)
    # same kinematics: angle a in the revolute model == (cos a, sin a) in the raw one
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.lower / 2, robot.upper / 2)
    q_raw = np.empty(raw.nq)
    for j in range(1, raw.njoints):
        joint, angle = raw.joints[j], q[robot.joint_names.index(raw.names[j])]
        if joint.nq == 2:
            q_raw[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            q_raw[joint.idx_q] = angle
    data = raw.createData()
    pin.framesForwardKinematics(raw, data, q_raw)
    link6 = data.oMf[frame_id(raw, "j2s6s200_link_6")].homogeneous
    np.testing.assert_allclose(robot.frame_placements(q, "j2s6s200_link_6")[0], link6, atol=1e-12)


@pytest.mark.parametrize("name", ["so101", "so100"])  # so100 renames its jaw joint internally
def test_visual_model_has_meshes_on_the_reduced_model(name):
    robot = load_robot(name)
    visual = robot.visual_model
    assert visual.ngeoms > 0 and robot.collision_model.ngeoms > 0
    for geom in visual.geometryObjects:
        assert geom.parentJoint < robot.model.njoints
        if geom.meshPath:
            assert Path(geom.meshPath).is_file(), geom.meshPath


def test_frame_placements_rejects_wrong_shape():
    robot = load_robot("ur5")
    with pytest.raises(InputError, match=r"\(N, 6\)"):
        robot.frame_placements(np.zeros((3, 7)), "tool0")
