"""Compact arm meshes for the replay page: each link's triangles, decimated, sent as binary arrays.

A robot's visual meshes are detailed (the Panda's Collada files hold 10 MB of text, sent verbatim
by pinocchio's visualizer); a replay page needs the silhouette. ``decimate`` clusters the
vertices on a grid of ``cell`` metres (vertex clustering: every vertex of a cell becomes their
mean, triangles that collapse are dropped), which keeps a link's shape to about a cell and
shrinks it by one to two orders of magnitude. The triangles are the ones pinocchio loaded for
the geometry object (its coal mesh, scaled by ``meshScale``), so every format pinocchio reads is
handled alike; the scale is divided out because the viewer's placements carry it.

``MeshGeometry`` is a three.js ``BufferGeometry`` with positions (float32), normals (int8,
normalised) and 16- or 32-bit indices: about 15 bytes a vertex and 6 a triangle.

Reading a robot's visual meshes is slow (pinocchio takes a second over a Panda's Collada files),
and the page needs only their decimated triangles: :func:`visual_geometry` keeps them, with each
visual object's placement and colour, in ``$XDG_CACHE_HOME/tacit/meshes`` (``~/.cache`` without
it; ``TACIT_CACHE=off`` disables) under the robot's ``geometry_digest`` and the grid, so that
the mesh files are read once per machine, and again when the URDF or a mesh file changes.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import umsgpack

from tacit.core.fileio import cache_folder

if TYPE_CHECKING:
    from tacit.robots.registry import Robot

VERSION = 1  # of the cache files' layout and of the decimation


def decimate(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering of a triangle mesh: ((V', 3) vertices, (F', 3) faces) on a grid of
    ``cell`` [m] (0: unchanged). Winding is kept (three.js culls back faces); triangles that
    collapse to a line or a point, and repeats of a triangle, are dropped."""
    vertices = np.asarray(vertices, float).reshape(-1, 3)
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    if cell <= 0 or len(vertices) == 0:
        return vertices, faces
    keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    merged = (
        np.stack(
            [np.bincount(inverse, weights=vertices[:, k], minlength=len(counts)) for k in range(3)],
            axis=1,
        )
        / counts[:, None]
    )
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    # one triangle per vertex set, in the orientation it first had
    ordered = np.sort(f, axis=1)
    n = len(counts)
    _, first = np.unique((ordered[:, 0] * n + ordered[:, 1]) * n + ordered[:, 2], return_index=True)
    return merged, f[np.sort(first)]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit normals: the area-weighted mean of the faces around each vertex."""
    v = vertices[faces]
    face_normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])  # length = 2 x area
    corners = faces.reshape(-1)  # each face's normal added to its three vertices
    weights = np.repeat(face_normals, 3, axis=0)
    normals = np.stack(
        [np.bincount(corners, weights[:, k], minlength=len(vertices)) for k in range(3)], axis=1
    )
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)


class MeshGeometry(mg.Geometry):
    """A triangle mesh as a three.js ``BufferGeometry``: float32 positions, int8 normals."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        super().__init__()
        self.vertices = np.ascontiguousarray(vertices, dtype="<f4")
        normals = vertex_normals(np.asarray(vertices, float), faces)
        self.normals = np.ascontiguousarray(np.round(normals * 127), dtype=np.int8)
        small = len(self.vertices) < 65536
        self.faces = np.ascontiguousarray(faces, dtype="<u2" if small else "<u4")

    def lower(self, object_data: Any) -> dict:
        # msgpack typed-array extension codes, as meshcat's decoder reads them
        small = self.faces.dtype.itemsize == 2
        index_type = ("Uint16Array", 0x14) if small else ("Uint32Array", 0x16)
        return {
            "uuid": self.uuid,
            "type": "BufferGeometry",
            "data": {
                "attributes": {
                    "position": _attribute(self.vertices, "Float32Array", 0x17, False),
                    "normal": _attribute(self.normals, "Int8Array", 0x11, True),
                },
                "index": _attribute(self.faces, *index_type, False),
            },
        }


def _attribute(array: np.ndarray, typename: str, ext: int, normalized: bool) -> dict:
    return {
        "itemSize": int(array.shape[1]),
        "type": typename,
        "array": umsgpack.Ext(ext, array.tobytes()),
        "normalized": normalized,
    }


@lru_cache(maxsize=256)
def _decimated(key: tuple, vertices: bytes, faces: bytes, cell: float):
    v = np.frombuffer(vertices, dtype=float).reshape(-1, 3)
    f = np.frombuffer(faces, dtype=np.int64).reshape(-1, 3)
    return decimate(v, f, cell)


def _triangles(geometry_object: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """((V, 3) vertices in the file's units (``meshScale`` divided out), (F, 3) faces) of the
    mesh pinocchio loaded for a ``GeometryObject``; None when it holds no triangles."""
    geometry = geometry_object.geometry
    if not hasattr(geometry, "vertices") or not hasattr(geometry, "tri_indices"):
        return None
    try:
        vertices = np.asarray(geometry.vertices(), float).reshape(-1, 3)
        triangles = (geometry.tri_indices(i) for i in range(geometry.num_tris))
        faces = np.array([(t[0], t[1], t[2]) for t in triangles], dtype=np.int64).reshape(-1, 3)
    except (RuntimeError, TypeError, ValueError):
        return None
    if len(faces) == 0:
        return None
    scale = np.asarray(geometry_object.meshScale, float)
    if np.all(scale != 0):
        vertices = vertices / scale
    return vertices, faces


def decimated_mesh(geometry_object: Any, cell: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The decimated ((V', 3) vertices, (F', 3) faces) of a pinocchio ``GeometryObject``
    loaded from a mesh file, in the file's units; None when it holds no triangles."""
    found = _triangles(geometry_object)
    if found is None:
        return None
    vertices, faces = found
    scale = tuple(np.asarray(geometry_object.meshScale, float))
    key = (geometry_object.meshPath, scale, len(vertices), len(faces))
    v, f = _decimated(key, vertices.tobytes(), faces.tobytes(), float(cell))
    return (v, f) if len(f) else None


def link_mesh(geometry_object: Any, cell: float) -> MeshGeometry | None:
    """The decimated mesh (:func:`decimated_mesh`) of a ``GeometryObject`` as a
    ``MeshGeometry``; None when it holds no triangles."""
    found = decimated_mesh(geometry_object, cell)
    return None if found is None else MeshGeometry(*found)


def cache_dir() -> Path | None:
    """Where the decimated visual meshes are kept; None when ``TACIT_CACHE=off``."""
    return cache_folder("meshes")


def _material(obj: Any) -> dict | None:
    material = obj.meshMaterial
    if isinstance(material, pin.GeometryPhongMaterial):
        return {"emission": list(material.meshEmissionColor),
                "specular": list(material.meshSpecularColor),
                "shininess": float(material.meshShininess)}  # fmt: skip
    return None


def _light_object(entry: dict, placement: np.ndarray) -> pin.GeometryObject:
    """A visual object of the cache as the URDF gave it, without collision geometry (its mesh
    is drawn from the decimated triangles kept beside it)."""
    scale = np.asarray(entry["meshScale"], float)
    material = entry["material"]
    if material is None:
        phong = pin.GeometryNoMaterial()
    else:
        phong = pin.GeometryPhongMaterial(np.asarray(material["emission"], float),
                                          np.asarray(material["specular"], float),
                                          float(material["shininess"]))  # fmt: skip
    return pin.GeometryObject(
        entry["name"], int(entry["parentJoint"]), int(entry["parentFrame"]),
        pin.SE3(placement), None, entry["meshPath"], scale,
        bool(entry["overrideMaterial"]), np.asarray(entry["meshColor"], float),
        entry["meshTexturePath"], phong,
    )  # fmt: skip


def _from_model(robot: Robot, cell: float) -> tuple[list[dict], list[tuple]] | None:
    """The visual model's objects (what the cache keeps) and their decimated meshes (vertices
    in the file's units, faces); None when an object is not a mesh file or holds no triangles
    (the page then draws the model as pinocchio loaded it)."""
    model = robot.visual_model
    entries, arrays = [], []
    for obj in model.geometryObjects:
        found = decimated_mesh(obj, cell)
        if found is None:
            return None
        vertices, faces = found
        entries.append({
            "name": obj.name, "parentJoint": int(obj.parentJoint),
            "parentFrame": int(obj.parentFrame),
            "joint": robot.model.names[obj.parentJoint],
            "frame": robot.model.frames[obj.parentFrame].name,
            "meshPath": obj.meshPath, "meshScale": [float(x) for x in obj.meshScale],
            "meshColor": [float(x) for x in obj.meshColor],
            "overrideMaterial": bool(obj.overrideMaterial),
            "meshTexturePath": obj.meshTexturePath, "material": _material(obj),
        })  # fmt: skip
        arrays.append((np.asarray(obj.placement.homogeneous, float), vertices, faces))
    return entries, arrays


def _read(path: Path, robot: Robot) -> tuple[list[dict], list[tuple]] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            entries = json.loads(str(data["meta"]))
            arrays = [(data[f"placement{i}"], data[f"vertices{i}"], data[f"faces{i}"])
                      for i in range(len(entries))]  # fmt: skip
    except (OSError, KeyError, ValueError):
        return None  # a broken cache file is made afresh
    model = robot.model
    for e in entries:  # the digest covers this; a stale or foreign file is made afresh
        if not (0 <= e["parentJoint"] < model.njoints and 0 <= e["parentFrame"] < model.nframes):
            return None
        if model.names[e["parentJoint"]] != e["joint"]:
            return None
        if model.frames[e["parentFrame"]].name != e["frame"]:
            return None
    return entries, arrays


def _write(path: Path, entries: list[dict], arrays: list[tuple]) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        payload = {"meta": np.array(json.dumps(entries))}
        for i, (placement, vertices, faces) in enumerate(arrays):
            payload[f"placement{i}"] = placement
            payload[f"vertices{i}"] = vertices
            payload[f"faces{i}"] = faces
        np.savez(tmp, **payload)
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only cache costs a reading of the meshes next time, nothing else


def visual_geometry(robot: Robot, cell: float) -> tuple[pin.GeometryModel, dict[str, Any]]:
    """The robot's visual geometry as the replay page draws it: a ``GeometryModel`` of every
    visual object (name, joint, placement, colour, mesh path and scale as the URDF gives them;
    no collision geometry) and the decimated mesh of each (``MeshGeometry``, by object name),
    on a grid of ``cell`` [m]. From the disk cache when it holds this robot's
    geometry (``Robot.geometry_digest``) at this grid; else from the mesh files, and then
    cached. A visual object that is not a mesh file (a URDF box, cylinder, ...): the model as
    pinocchio loaded it and no meshes (the visualizer loads each object itself)."""
    robot.require_meshes()
    folder = cache_dir()
    key = hashlib.sha1(repr((VERSION, pin.__version__, float(cell))).encode())
    key.update(robot.geometry_digest().encode())
    path = None if folder is None else folder / f"{key.hexdigest()[:20]}.npz"
    found = _read(path, robot) if path is not None and path.is_file() else None
    if found is None:
        found = _from_model(robot, cell)
        if found is None:
            return robot.visual_model, {}
        if path is not None:
            _write(path, *found)
    entries, arrays = found
    model = pin.GeometryModel()
    meshes: dict[str, Any] = {}
    for entry, (placement, vertices, faces) in zip(entries, arrays, strict=True):
        model.addGeometryObject(_light_object(entry, placement))
        meshes[entry["name"]] = MeshGeometry(vertices, faces)
    return model, meshes
