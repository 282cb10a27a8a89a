"""The replay page's visual meshes on disk: read from the mesh files once, the same page after."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tacit.reconstruction import viewer
from tacit.reconstruction.viewer.meshes import cache_dir, link_mesh, visual_geometry
from tacit.robots.registry import load_robot

CELL = viewer.ViewerConfig().solid_mesh_cell

_URDF = """<robot name="one">
  <link name="base"/>
  <link name="arm"><visual><origin xyz="0 0 0.1" rpy="0 0.2 0"/>
    <geometry><mesh filename="MESH" scale="2 2 2"/></geometry>
    <material name="red"><color rgba="0.8 0.1 0.1 1"/></material></visual></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""


def _stl(corners) -> str:
    rows = [f"vertex {x} {y} {z}" for x, y, z in corners]
    return (
        "solid t\nfacet normal 0 0 1\nouter loop\n"
        + "\n".join(rows)
        + "\nendloop\nendfacet\nendsolid t\n"
    )


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("TACIT_CACHE", raising=False)
    return tmp_path / "xdg" / "tacit" / "meshes"


def _same_objects(model, reference) -> None:
    assert [g.name for g in model.geometryObjects] == [g.name for g in reference.geometryObjects]
    for g, ref in zip(model.geometryObjects, reference.geometryObjects, strict=True):
        assert (g.parentJoint, g.parentFrame, g.meshPath) == (
            ref.parentJoint, ref.parentFrame, ref.meshPath,
        )  # fmt: skip
        np.testing.assert_array_equal(g.placement.homogeneous, ref.placement.homogeneous)
        np.testing.assert_array_equal(g.meshScale, ref.meshScale)
        np.testing.assert_array_equal(g.meshColor, ref.meshColor)
        assert g.overrideMaterial == ref.overrideMaterial


def test_a_second_page_draws_the_same_arm_without_reading_the_mesh_files(cache):
    first = load_robot("panda")
    model, meshes = visual_geometry(first, CELL)
    assert "visual_model" in first.__dict__  # read once, from the Collada files
    assert [p.suffix for p in cache.iterdir()] == [".npz"]
    again = load_robot("panda")
    cached, cached_meshes = visual_geometry(again, CELL)
    assert "visual_model" not in again.__dict__  # not this time
    reference = first.visual_model
    _same_objects(model, reference)
    _same_objects(cached, reference)
    for g in reference.geometryObjects:  # the triangles the page sends, as link_mesh makes them
        sent = link_mesh(g, CELL)
        for mesh in (meshes[g.name], cached_meshes[g.name]):
            np.testing.assert_array_equal(mesh.vertices, sent.vertices)
            np.testing.assert_array_equal(mesh.normals, sent.normals)
            np.testing.assert_array_equal(mesh.faces, sent.faces)
    q = first.q_home + np.linspace(0, 1, 5)[:, None] * 0.3
    np.testing.assert_allclose(
        again.geometry_placements(q, cached), first.geometry_placements(q, reference), atol=1e-15
    )
    # another grid is another entry
    visual_geometry(again, 2 * CELL)
    assert len(list(cache.iterdir())) == 2


def test_the_page_is_the_same_with_and_without_the_cache(cache, monkeypatch):
    robot = load_robot("panda")
    t = np.arange(0.0, 1.0, 0.05)
    q = robot.q_home + np.sin(t)[:, None] * 0.2
    replays = {"optimized": (t, q), "cloned": (t, q[::-1])}

    def solid(scene) -> list:
        out = []
        for c in scene.recorder.commands:
            if c["type"] == "set_object" and c["path"].startswith("/meshcat/optimized/visuals"):
                geometry = c["object"]["geometries"][0]["data"]
                material = dict(c["object"]["materials"][0])
                material.pop("uuid")
                attributes = geometry["attributes"]
                out.append((c["path"], attributes["position"]["array"].data,
                            attributes["normal"]["array"].data, geometry["index"]["array"].data,
                            material))  # fmt: skip
        return out

    monkeypatch.setenv("TACIT_CACHE", "off")
    plain = solid(viewer.build_replay_scene(robot, replays))
    assert cache_dir() is None and not cache.exists()
    monkeypatch.delenv("TACIT_CACHE")
    cold = solid(viewer.build_replay_scene(load_robot("panda"), replays))
    warm = solid(viewer.build_replay_scene(load_robot("panda"), replays))
    assert len(plain) == robot.visual_model.ngeoms
    assert plain == cold == warm


def test_a_changed_mesh_or_a_broken_cache_file_is_read_afresh(cache, tmp_path):
    mesh = tmp_path / "arm" / "link.stl"
    mesh.parent.mkdir()
    mesh.write_text(_stl([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)]))
    urdf = tmp_path / "arm" / "one.urdf"
    urdf.write_text(_URDF.replace("MESH", "link.stl"))
    robot = load_robot(str(urdf))
    model, meshes = visual_geometry(robot, CELL)
    _same_objects(model, robot.visual_model)
    np.testing.assert_allclose(meshes["arm_0"].vertices.max(axis=0), [0.1, 0.1, 0], atol=1e-7)
    assert len(list(cache.iterdir())) == 1
    # a longer triangle, the file's size and time changed: drawn as it is now
    mesh.write_text(_stl([(0, 0, 0), (0.3, 0, 0), (0, 0.1, 0)]))
    stat = mesh.stat()
    os.utime(mesh, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    robot = load_robot(str(urdf))
    _, meshes = visual_geometry(robot, CELL)
    assert "visual_model" in robot.__dict__
    np.testing.assert_allclose(meshes["arm_0"].vertices.max(axis=0), [0.3, 0.1, 0], atol=1e-7)
    assert len(list(cache.iterdir())) == 2
    # a cache file that cannot be read is made afresh (the current one; the old one stays)
    for path in cache.iterdir():
        path.write_bytes(b"not a cache file")
    robot = load_robot(str(urdf))
    _, meshes = visual_geometry(robot, CELL)
    np.testing.assert_allclose(meshes["arm_0"].vertices.max(axis=0), [0.3, 0.1, 0], atol=1e-7)
    assert sorted(p.stat().st_size > 100 for p in cache.iterdir()) == [False, True]  # rewritten


def test_a_urdf_with_primitive_shapes_is_drawn_as_pinocchio_loads_it(cache, tmp_path):
    urdf = tmp_path / "box.urdf"
    urdf.write_text(
        _URDF.replace('<mesh filename="MESH" scale="2 2 2"/>', '<box size="0.1 0.2 0.3"/>')
    )
    robot = load_robot(str(urdf))
    model, meshes = visual_geometry(robot, CELL)
    assert model is robot.visual_model and meshes == {}
    assert not cache.exists()
