"""RGB-D pairs: a colour and a depth image back-projected into a cloud (Open3D), and the
surfaces of that cloud facing the camera."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import read_json
from tacit.perception.surfaces.extraction import extract_surfaces
from tacit.perception.surfaces.model import Surface, SurfaceConfig, _numbers


def read_intrinsics(path: str | os.PathLike):
    """``open3d.camera.PinholeCameraIntrinsic`` from an Open3D camera JSON (``width``,
    ``height``, column-major ``intrinsic_matrix``) or any camera file ``Camera.read`` takes (a
    tacit ``camera.json``, an OpenCV/ROS calibration YAML); distortion is ignored: depth images
    are taken as rectified."""
    import open3d as o3d

    from tacit.perception.camera import Camera

    where = str(path)
    data = read_json(path) if Path(path).suffix.lower() == ".json" else None
    if data is None or (isinstance(data, dict) and "fx" in data):
        camera = Camera.read(path)
        return o3d.camera.PinholeCameraIntrinsic(
            camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy
        )
    if not isinstance(data, dict):
        raise InputError("expected a JSON object of camera intrinsics", where)
    try:
        width, height = int(data["width"]), int(data["height"])
        k = _numbers(data["intrinsic_matrix"], (9,), f"{where}: intrinsic_matrix")
    except KeyError as err:
        raise InputError(
            f"missing field {err.args[0]!r}: expected width, height and intrinsic_matrix "
            "(Open3D) or fx, fy, cx, cy, width, height, dist (tacit camera.json)",
            where,
        ) from err
    except (TypeError, ValueError) as err:
        raise InputError(f"expected numbers ({err})", where) from err
    k = k.reshape(3, 3).T  # Open3D stores it column-major
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    if width <= 0 or height <= 0 or fx <= 0 or fy <= 0:
        raise InputError(
            f"expected positive width, height, fx, fy; got {width}, {height}, {fx}, {fy}", where
        )
    return o3d.camera.PinholeCameraIntrinsic(width, height, fx, fy, cx, cy)


def cloud_from_rgbd(
    color: str | os.PathLike,
    depth: str | os.PathLike,
    intrinsics: str | os.PathLike,
    depth_scale: float = 1000.0,
    depth_trunc: float = 5.0,
    camera2world: np.ndarray | None = None,
):
    """Back-project an RGB-D pair into an ``open3d.geometry.PointCloud``.

    color, depth: image files (depth 16-bit, ``depth_scale`` units per metre: 1000 for most
    sensors, 5000 for TUM RGB-D). intrinsics: see ``read_intrinsics``. depth_trunc [m]: farther
    depths are dropped. camera2world: (4, 4) pose of the camera (OpenCV axes: x right, y down, z
    forward) in the world; identity (camera frame) by default.
    """
    import open3d as o3d

    if depth_scale <= 0 or depth_trunc <= 0:
        raise InputError(
            f"expected positive depth_scale and depth_trunc, got {depth_scale}, {depth_trunc}",
            "rgbd",
        )
    intrinsic = read_intrinsics(intrinsics)
    images = []
    for path in (color, depth):
        if not Path(path).is_file():
            raise InputError("image file not found", str(path))
        image = o3d.io.read_image(str(path))
        if np.asarray(image).size == 0:
            raise InputError("not a readable image", str(path))
        images.append(image)
    color_image, depth_image = images
    shape = np.asarray(depth_image).shape
    if np.asarray(depth_image).ndim != 2:
        raise InputError(f"expected a single-channel depth image, got shape {shape}", str(depth))
    if shape != (intrinsic.height, intrinsic.width):
        raise InputError(
            f"depth image is {shape[1]}x{shape[0]} but the intrinsics say "
            f"{intrinsic.width}x{intrinsic.height}",
            str(depth),
        )
    if np.asarray(color_image).shape[:2] != shape:
        raise InputError(
            f"colour image size {np.asarray(color_image).shape[:2]} differs from "
            f"the depth image's {shape}",
            str(color),
        )
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        color_image,
        depth_image,
        depth_scale=depth_scale,
        depth_trunc=depth_trunc,
        convert_rgb_to_intensity=False,
    )
    camera2world = np.eye(4) if camera2world is None else np.asarray(camera2world, dtype=float)
    if camera2world.shape != (4, 4):
        raise InputError(f"expected a (4, 4) camera2world matrix, got {camera2world.shape}", "rgbd")
    world2camera = np.linalg.inv(camera2world)
    cloud = o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intrinsic, world2camera)
    if len(cloud.points) == 0:
        raise InputError(
            f"no valid depth within {depth_trunc} m (is depth_scale {depth_scale} right?)",
            str(depth),
        )
    return cloud


def load_rgbd_scene(
    color: str | os.PathLike,
    depth: str | os.PathLike,
    intrinsics: str | os.PathLike,
    depth_scale: float = 1000.0,
    camera2world: np.ndarray | None = None,
    config: SurfaceConfig | None = None,
    depth_trunc: float = 5.0,
) -> list[Surface]:
    """Surfaces of an RGB-D pair; normals face the camera (its centre is the viewpoint)."""
    cloud = cloud_from_rgbd(color, depth, intrinsics, depth_scale, depth_trunc, camera2world)
    config = config or SurfaceConfig()
    if config.viewpoint is None:
        centre = np.zeros(3) if camera2world is None else np.asarray(camera2world)[:3, 3]
        config = replace(config, viewpoint=tuple(float(v) for v in centre))
    return extract_surfaces(cloud, config)
