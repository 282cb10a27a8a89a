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
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import meshcat.geometry as mg
import numpy as np
import umsgpack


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
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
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


def link_mesh(geometry_object: Any, cell: float) -> MeshGeometry | None:
    """The decimated mesh of a pinocchio ``GeometryObject`` loaded from a mesh file, in the
    file's units (``meshScale`` divided out); None when it holds no triangles."""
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
    key = (geometry_object.meshPath, tuple(scale), len(vertices), len(faces))
    v, f = _decimated(key, vertices.tobytes(), faces.tobytes(), float(cell))
    return MeshGeometry(v, f) if len(f) else None
