"""Planar surfaces from a point cloud (docs/formats.md; PAPER section 4.2).

Method, in the order ``extract_surfaces`` applies it:

1. drop non-finite points; voxel-downsample (``voxel_size``) so that point counts measure area
   rather than sensor density, and big clouds stay fast;
2. repeated RANSAC (in NumPy, hypotheses scored as Open3D's ``segment_plane`` scores them) on
   the points not yet explained, repeatably: a seeded subsample, a fixed seed and no early stop
   (see ``_ransac``), then least-squares refinement on all points. The inlier distance is
   adaptive by default: a first coarse RANSAC (``coarse_threshold``) on the whole cloud finds
   the dominant plane, its residuals give a
   robust noise estimate ``sigma = 1.4826 * MAD``, and the threshold is ``clip(3 sigma, min,
   max)``; each plane's inlier slab then narrows to 3 sigma of its own residuals (a depth
   sensor's noise grows with range), never wider than that threshold;
3. each plane's inliers are split into connected patches by a 2D occupancy grid on their in-plane
   coordinates (``_patches``: cells of ``cluster_gap / 3``, or 2.5 point spacings if coarser;
   holes filled, opened, 8-connected ``scipy.ndimage.label``): two patches of one plane further
   apart than ``cluster_gap`` are two surfaces;
4. per patch, the paper's SVD: ``M = U S V^T`` of the centred patch points; the columns of ``V``
   are the axes, the first two span the plane (largest spread first), the third is the normal.
   The in-plane SVD axes are principal directions: well defined for an elongated patch, noisy
   for a nearly square one (about 1.5 deg for a 0.7 x 0.9 m table) and arbitrary for a square
   (whose rectangle along the diagonals is twice its area). ``axes="min_area"`` instead takes
   the edges of the smallest enclosing rectangle (rotating calipers on the convex hull; the
   normal is still the SVD's), which recovers a rectangular table's edges to a few tenths of a
   degree; the default stays the paper's (docs/formats.md).
   The extent along the axes is robust: the ``extent_percentile`` and ``100 - extent_percentile``
   percentiles (0.5 / 99.5 by default) of the in-plane coordinates, so a few stray inliers do
   not stretch it, widened by ``1 / (1 - 2 p / 100)`` (what those percentiles miss of a uniformly
   sampled rectangle). ``point`` is the centre of that rectangle, so the extent is symmetric;
5. patches with fewer than ``min_points`` points or less than ``min_area`` area are dropped; the
   area is the smaller of the occupied grid area (cells times cell area, so sparse scatter counts
   little) and the smallest enclosing rectangle's (both over-estimate the true area). The grid
   is opened (3x3 erosion then dilation) first, which removes the thin lines that
   perpendicular faces leave in a plane's inlier slab;
6. the normal is turned to the free side: the side the demonstration is on, when a demo is given
   (``demo`` positions; ``face_demo``: a tilted table, a wall or a board is used from the side
   the object moves on, whatever the cloud suggests); else (see ``_orient``) towards the sensor
   when its position is known (``viewpoint``; an RGB-D camera; an organised PCD's VIEWPOINT),
   unless the sensor lies in the plane itself; else ``+z`` for a plane within
   ``horizontal_angle`` of horizontal (the default world is z up with the table top at z = 0,
   so a table's normal is +z); else towards the side that holds most of the rest of the scene
   (a wall faces the room);
7. surfaces are listed largest first by inlier count, ids ``surface-0``, ``surface-1``, ...

``points`` counts the original cloud's points in the surface's voxels: the paper's "surface with
the maximum number of visible points" is the primary one. (Fitting uses the voxel centroids, so
that dense near-sensor regions do not outweigh the rest of a patch.)
``axes[0] x axes[1] = normal`` (right-handed).

``surfaces.json``::

    {"format": "tacit.surfaces", "version": 1, "source": "scene.ply", "parameters": {...},
     "surfaces": [{"id": "surface-0", "normal": [nx, ny, nz], "point": [x, y, z],
                   "axes": [[ux, uy, uz], [vx, vy, vz]],
                   "extent": [[u_min, u_max], [v_min, v_max]], "points": 1234}, ...]}

All lengths in metres, in the cloud's frame (the world frame for a scene).

Modules: ``model`` (``Surface``, ``SurfaceConfig``), ``facing`` (the free side), ``extraction``
(planes and patches), ``clouds`` (point cloud files), ``rgbd`` (RGB-D pairs), ``scene`` (the scene
loader and ``surfaces.json``). Everything public is importable from this package.
"""

from tacit.perception.surfaces.clouds import CLOUD_SUFFIXES, read_cloud
from tacit.perception.surfaces.extraction import Extraction, extract, extract_surfaces
from tacit.perception.surfaces.facing import (
    FACING_DEADBAND,
    FACING_MARGIN,
    demo_side,
    face_demo,
)
from tacit.perception.surfaces.model import (
    SURFACES_FORMAT,
    SURFACES_VERSION,
    UNIT_TOLERANCE,
    Surface,
    SurfaceConfig,
)
from tacit.perception.surfaces.rgbd import cloud_from_rgbd, load_rgbd_scene, read_intrinsics
from tacit.perception.surfaces.scene import load_scene, read_surfaces, write_surfaces

__all__ = [
    "CLOUD_SUFFIXES",
    "FACING_DEADBAND",
    "FACING_MARGIN",
    "SURFACES_FORMAT",
    "SURFACES_VERSION",
    "UNIT_TOLERANCE",
    "Extraction",
    "Surface",
    "SurfaceConfig",
    "cloud_from_rgbd",
    "demo_side",
    "extract",
    "extract_surfaces",
    "face_demo",
    "load_rgbd_scene",
    "load_scene",
    "read_cloud",
    "read_intrinsics",
    "read_surfaces",
    "write_surfaces",
]
