"""PLY point clouds read with NumPy: the vertex element's x, y, z, in one pass over the file.

Handles the layouts scanners and tools write for clouds: ``ascii``, ``binary_little_endian`` and
``binary_big_endian``, the vertex element first, its properties scalars (x, y, z and any others:
normals, colours, intensity, which are skipped). Anything else (list properties in the vertex
element, another element before it) is ``None``: the caller reads it with Open3D. A header or
body that cannot be what it says is an ``InputError`` naming the file.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError

# PLY scalar types -> NumPy (both the 1.0 names and the sized aliases)
TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
MAX_HEADER = 64 * 1024  # [bytes] a header longer than this is not a PLY header


def read_ply_points(path: str | os.PathLike) -> np.ndarray | None:
    """(N, 3) float64 x, y, z of a PLY's vertex element, or None for a layout left to Open3D."""
    path = Path(path)
    where = str(path)
    with open(path, "rb") as handle:
        head = handle.read(MAX_HEADER)
        end = head.find(b"end_header")
        if not head.startswith(b"ply") or end < 0:
            raise InputError("not a readable PLY point cloud, or it holds no points", where)
        newline = head.find(b"\n", end)
        if newline < 0:
            raise InputError("the PLY header does not end with a new line", where)
        header = head[:end].decode("ascii", errors="replace").splitlines()
        layout = _layout(header, where)
        if layout is None:
            return None
        fmt, count, names, types = layout
        handle.seek(newline + 1)
        if count == 0:
            return np.empty((0, 3))
        if fmt == "ascii":
            return _ascii(handle, count, names, where)
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(name, order + t) for name, t in zip(names, types, strict=True)])
        data = handle.read(count * dtype.itemsize)
    if len(data) < count * dtype.itemsize:
        raise InputError(
            f"truncated PLY: {count} vertices announced, {len(data) // dtype.itemsize} present",
            where,
        )
    rows = np.frombuffer(data, dtype=dtype, count=count)
    return np.column_stack([rows[k].astype(float) for k in ("x", "y", "z")])


def _layout(header: list[str], where: str) -> tuple[str, int, list[str], list[str]] | None:
    """(format, vertex count, property names, NumPy types) of a header, None when Open3D must
    read it."""
    fmt, count, names, types, element = None, None, [], [], None
    for line in header[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3:
            if element == "vertex":
                break  # the vertex element is complete
            element = words[1]
            if element != "vertex":
                return None  # another element comes first: its size is needed
            try:
                count = int(words[2])
            except ValueError as err:
                raise InputError(f"bad PLY element line {line!r}", where) from err
        elif words[0] == "property" and element == "vertex":
            if len(words) != 3 or words[1] not in TYPES:
                return None  # a list property, or a type Open3D may know
            types.append(TYPES[words[1]])
            names.append(words[2])
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"unknown PLY format {fmt!r}", where)
    if count is None or not {"x", "y", "z"} <= set(names) or len(set(names)) != len(names):
        return None
    if count < 0:
        raise InputError(f"negative vertex count {count}", where)
    return fmt, count, names, types


def _ascii(handle, count: int, names: list[str], where: str) -> np.ndarray:
    columns = [names.index(k) for k in ("x", "y", "z")]
    try:
        rows = np.loadtxt(handle, dtype=float, max_rows=count, usecols=columns, ndmin=2)
    except ValueError as err:
        raise InputError(f"bad ASCII PLY vertex row ({err})", where) from err
    if len(rows) < count:
        raise InputError(f"truncated PLY: {count} vertices announced, {len(rows)} present", where)
    return rows.reshape(-1, 3)
