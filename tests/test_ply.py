"""The NumPy PLY reader reads what Open3D reads, and refuses what cannot be a cloud."""

from __future__ import annotations

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.perception.surfaces import read_cloud
from tacit.perception.surfaces.ply import read_ply_points

RNG = np.random.default_rng(5)
POINTS = RNG.uniform(-2.0, 2.0, (500, 3))


def _header(fmt: str, n: int, props: list[tuple[str, str]], extra: str = "") -> bytes:
    lines = ["ply", f"format {fmt} 1.0", "comment made by a test", f"element vertex {n}"]
    lines += [f"property {t} {name}" for t, name in props] + ([extra] if extra else [])
    return ("\n".join([*lines, "end_header"]) + "\n").encode("ascii")


def _binary(fmt: str, props: list[tuple[str, str]], points: np.ndarray) -> bytes:
    order = "<" if fmt == "binary_little_endian" else ">"
    codes = {"float": "f4", "double": "f8", "uchar": "u1", "int": "i4"}
    dtype = np.dtype([(name, order + codes[t]) for t, name in props])
    rows = np.zeros(len(points), dtype)
    for k, axis in enumerate("xyz"):
        rows[axis] = points[:, k]
    for t, name in props:
        if name not in "xyz":
            rows[name] = RNG.integers(0, 200, len(points)).astype(codes[t])
    return _header(fmt, len(points), props) + rows.tobytes()


LAYOUTS = {
    "float xyz, little endian": ("binary_little_endian", [("float", "x"), ("float", "y"),
                                                          ("float", "z")]),
    "double xyz, big endian": ("binary_big_endian", [("double", "x"), ("double", "y"),
                                                     ("double", "z")]),
    "normals and colours between": ("binary_little_endian", [
        ("float", "x"), ("float", "y"), ("float", "z"), ("float", "nx"), ("float", "ny"),
        ("float", "nz"), ("uchar", "red"), ("uchar", "green"), ("uchar", "blue")]),
    "colour first": ("binary_little_endian", [("uchar", "red"), ("double", "x"),
                                              ("double", "y"), ("double", "z")]),
}  # fmt: skip


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_binary_layouts_read_as_open3d_reads_them(layout, tmp_path):
    import open3d as o3d

    fmt, props = LAYOUTS[layout]
    path = tmp_path / "cloud.ply"
    path.write_bytes(_binary(fmt, props, POINTS))
    ours = read_ply_points(path)
    theirs = np.asarray(o3d.io.read_point_cloud(str(path)).points)
    assert ours.shape == (len(POINTS), 3)
    np.testing.assert_array_equal(ours, theirs)
    single = "float" in props[0][0] or props[1][0] == "float"
    np.testing.assert_allclose(ours, POINTS, atol=1e-6 if single else 0.0)


def test_ascii_with_extra_columns_and_a_face_element(tmp_path):
    path = tmp_path / "mesh.ply"
    props = [("float", "x"), ("float", "y"), ("float", "z"), ("uchar", "red")]
    body = "".join(f"{x!r} {y!r} {z!r} 7\n" for x, y, z in POINTS.tolist())
    face = "element face 1\nproperty list uchar int vertex_indices"
    path.write_bytes(_header("ascii", len(POINTS), props, face) + body.encode() + b"3 0 1 2\n")
    np.testing.assert_array_equal(read_ply_points(path), POINTS)
    points, viewpoint = read_cloud(path)
    np.testing.assert_array_equal(points, POINTS)
    assert viewpoint is None


def test_layouts_it_does_not_know_go_to_open3d(tmp_path):
    # another element before the vertices: its size is needed first
    path = tmp_path / "camera_first.ply"
    props = [("float", "x"), ("float", "y"), ("float", "z")]
    data = _binary("binary_little_endian", props, POINTS)
    data = data.replace(b"element vertex", b"element camera 0\nproperty float k\nelement vertex")
    path.write_bytes(data)
    assert read_ply_points(path) is None
    points, _ = read_cloud(path)  # Open3D reads it
    np.testing.assert_allclose(points, POINTS, atol=1e-6)


def test_nan_points_are_dropped_and_damaged_files_are_input_errors(tmp_path):
    props = [("float", "x"), ("float", "y"), ("float", "z")]
    with_nan = POINTS.copy()
    with_nan[[3, 40]] = np.nan
    path = tmp_path / "nan.ply"
    path.write_bytes(_binary("binary_little_endian", props, with_nan))
    points, _ = read_cloud(path)
    assert len(points) == len(POINTS) - 2
    whole = _binary("binary_little_endian", props, POINTS)
    cut = tmp_path / "cut.ply"
    cut.write_bytes(whole[: len(whole) - 100])
    with pytest.raises(InputError, match=r"cut\.ply: truncated PLY: 500 vertices announced, 491"):
        read_cloud(cut)
    ascii_cut = tmp_path / "ascii_cut.ply"
    rows = "".join(f"{x} {y} {z}\n" for x, y, z in POINTS[:10]).encode()
    ascii_cut.write_bytes(_header("ascii", 20, props) + rows)
    with pytest.raises(InputError, match=r"ascii_cut\.ply: truncated PLY: 20 .* 10 present"):
        read_cloud(ascii_cut)
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(_header("ascii", 2, props) + b"1 2 x\n3 4 5\n")
    with pytest.raises(InputError, match=r"garbage\.ply: bad ASCII PLY vertex row"):
        read_cloud(garbage)
    no_header = tmp_path / "no_header.ply"
    no_header.write_bytes(b"\x00" * 64)
    with pytest.raises(InputError, match=r"no_header\.ply: not a readable PLY point cloud"):
        read_cloud(no_header)
    empty = tmp_path / "empty.ply"
    empty.write_bytes(_header("binary_little_endian", 0, props))
    with pytest.raises(InputError, match=r"empty\.ply: .*holds no points"):
        read_cloud(empty)
