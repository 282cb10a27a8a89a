"""The arm as collision geometry: its links' collision shapes, the carried object, and which
pairs of them can collide.

Every collision geometry of the URDF (``Robot.collision_model``) becomes a :class:`Part`: its
link, its placement in the link's parent joint frame, its convex hull (points in the geometry
frame; the judge measures hulls, the sphere sets cover them) and a role: ``"base"`` (the root
link, standing on its support), ``"gripper"`` (the link that holds the ee frame and every link
fixed to it after it: hand, fingers) or ``"arm"``. The carried object (``--object``) is one more
part of role ``"object"``, fixed to the ee frame at the grasp.

Self-collision pairs: every pair of parts on different links, minus the link pairs the arm's
SRDF disables (example-robot-data ships one beside many URDFs: ``<pkg>/srdf/<name>.srdf``),
minus, without an SRDF, the pairs that sampling the joint space finds always in contact or
never within ``never_margin`` (as MoveIt's setup assistant does), and adjacent links. The
carried object is checked against every arm link but the gripper's (it is held there).
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tacit.core.errors import InputError

if TYPE_CHECKING:
    from tacit.robots.registry import Robot

OBJECT = "object"


@dataclass(frozen=True, eq=False)
class Part:
    """One collision shape of the arm.

    name: unique (the geometry's name, or ``object``); link: its link (frame) name; joint: the
    parent joint index of the reduced model (0: the base); placement: (4, 4) geometry2joint;
    hull: (M, 3) the convex hull's points in the geometry frame [m]; role: base, arm, gripper
    or object. ``shape``: a primitive the judge uses as it is (a box's full size), else None.
    """

    name: str
    link: str
    joint: int
    placement: np.ndarray
    hull: np.ndarray
    role: str
    box: np.ndarray | None = None

    @functools.cached_property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre (3,) in the geometry frame, radius [m]) holding the hull."""
        centre = 0.5 * (self.hull.min(axis=0) + self.hull.max(axis=0))
        return centre, float(np.linalg.norm(self.hull - centre, axis=1).max())


def parse_object(text: str, where: str = "--object") -> tuple[str, np.ndarray]:
    """``box:sx,sy,sz`` or ``cylinder:r,l`` [m] -> (shape, numbers)."""
    shape, _, rest = text.partition(":")
    shape = shape.strip().lower()
    want = {"box": 3, "cylinder": 2}
    if shape not in want:
        raise InputError(f"expected box:sx,sy,sz or cylinder:r,l, got {text!r}", where)
    try:
        values = np.asarray([float(v) for v in rest.split(",")], float)
    except ValueError:
        raise InputError(f"expected numbers after {shape}:, got {rest!r}", where) from None
    if len(values) != want[shape] or not np.all(np.isfinite(values)) or np.any(values <= 0):
        raise InputError(f"{shape} takes {want[shape]} positive sizes [m], got {rest!r}", where)
    return shape, values


def object_hull(shape: str, values: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The carried object's hull points (M, 3) in the object frame and, for a box, its full size.

    The shape hangs below the object frame's origin, centred in x and y, along its -z by its
    height: the tag (the object frame) sits on top of the object, as on every built-in task."""
    if shape == "box":
        sx, sy, sz = values
        corners = np.array([[x, y, z] for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2)
                            for z in (-sz, 0.0)])  # fmt: skip
        return corners, np.array([sx, sy, sz])
    radius, length = values
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    hull = np.concatenate([np.c_[ring, np.zeros(24)], np.c_[ring, np.full(24, -length)]])
    return hull, None


def arm_parts(robot: Robot, carried: tuple[str, np.ndarray] | None = None) -> list[Part]:
    """Every collision shape of ``robot`` (and the carried object, when given)."""
    import coal

    model, geometry = robot.model, robot.collision_model
    ee = model.frames[robot.ee_frame_id]
    gripper_links = _fixed_to(model, ee.parentJoint)

    parts = []
    for g in geometry.geometryObjects:
        link = model.frames[g.parentFrame].name
        shape = g.geometry
        box = None
        if isinstance(shape, coal.Box):
            box = 2.0 * np.asarray(shape.halfSide, float)
            h = box / 2
            hull = np.array([[x, y, z] for x in (-h[0], h[0]) for y in (-h[1], h[1])
                             for z in (-h[2], h[2])])  # fmt: skip
        elif isinstance(shape, coal.BVHModelBase):
            shape.buildConvexHull(False, "Qt")
            hull = np.asarray(shape.convex.points(), float) * np.asarray(g.meshScale, float)
        else:
            raise InputError(f"collision geometry {g.name}: unsupported shape", str(robot.urdf))
        role = "arm"
        if g.parentJoint == 0:
            role = "base"
        elif link in gripper_links:
            role = "gripper"
        parts.append(Part(g.name, link, int(g.parentJoint),
                          np.asarray(g.placement.homogeneous), hull, role, box))  # fmt: skip

    if carried is not None:
        hull, box = object_hull(*carried)
        placement = (ee.placement * robot.grasp).homogeneous  # object2joint
        parts.append(Part(OBJECT, OBJECT, int(ee.parentJoint), np.asarray(placement), hull,
                          OBJECT, box))  # fmt: skip

    return parts


def _fixed_to(model, joint: int) -> set[str]:
    """The links fixed to ``joint``'s own link (the hand, the fingers): the gripper's."""
    import pinocchio as pin

    bodies = [f.name for f in model.frames
              if f.parentJoint == joint and f.type == pin.FrameType.BODY]  # fmt: skip
    return set(bodies[1:])  # the first is the joint's own link (e.g. panda_link7)


def srdf_path(robot: Robot) -> Path | None:
    """The SRDF beside the URDF (``../srdf/<stem>.srdf``, or in the URDF's folder)."""
    urdf = Path(robot.urdf)
    for candidate in (urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf",
                      urdf.with_suffix(".srdf")):  # fmt: skip
        if candidate.is_file():
            return candidate
    return None


def srdf_disabled(path: Path) -> set[frozenset[str]]:
    """The link pairs an SRDF's ``disable_collisions`` entries name."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise InputError(f"not a valid SRDF ({err})", str(path)) from err
    return {
        frozenset((e.get("link1", ""), e.get("link2", ""))) for e in root.iter("disable_collisions")
    }


def self_pairs(
    robot: Robot, parts: list[Part], samples: int = 400, seed: int = 0
) -> list[tuple[int, int]]:
    """The part index pairs (i < j) that can collide (see the module docstring)."""
    path = srdf_path(robot)
    disabled = (
        srdf_disabled(path) if path is not None else sampled_disabled(robot, parts, samples, seed)
    )
    out = []
    for i, a in enumerate(parts):
        for j in range(i + 1, len(parts)):
            b = parts[j]
            if a.link == b.link or frozenset((a.link, b.link)) in disabled:
                continue
            if OBJECT in (a.role, b.role) and {a.role, b.role} & {"gripper"}:
                continue  # the object in the fingers
            if OBJECT in (a.role, b.role) and robot.model.frames[robot.ee_frame_id].parentJoint in (
                a.joint,
                b.joint,
            ):
                continue  # the object and the link it is held by
            out.append((i, j))
    return out


def sampled_disabled(
    robot: Robot, parts: list[Part], samples: int, seed: int, never_margin: float = 0.01
) -> set[frozenset[str]]:
    """Link pairs to skip found by sampling the joint space: adjacent (parent and child
    joints), always in contact (in every sample), or never within ``never_margin`` [m]."""
    from tacit.reconstruction.collision.coal_shapes import hull_shape, pair_distance

    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    q = rng.uniform(np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi),
                    (samples, robot.nq))  # fmt: skip
    placements = joint_placements(robot, q)  # (N, J, 4, 4)
    shapes = [hull_shape(p) for p in parts]
    model = robot.model
    out = set()
    links = sorted({p.link for p in parts})
    for a in links:
        for b in links:
            if a >= b:
                continue
            ia = [i for i, p in enumerate(parts) if p.link == a]
            ib = [i for i, p in enumerate(parts) if p.link == b]
            ja, jb = parts[ia[0]].joint, parts[ib[0]].joint
            if ja == jb or model.parents[ja] == jb or model.parents[jb] == ja:
                out.add(frozenset((a, b)))
                continue
            d = np.array([
                min(pair_distance(shapes[i], placements[n, parts[i].joint] @ parts[i].placement,
                                  shapes[j], placements[n, parts[j].joint] @ parts[j].placement)
                    for i in ia for j in ib)
                for n in range(samples)
            ])  # fmt: skip
            if np.all(d <= 0.0) or np.all(d > never_margin):
                out.add(frozenset((a, b)))
    return out


def joint_placements(robot: Robot, q: np.ndarray) -> np.ndarray:
    """joint2base (N, J, 4, 4) of every joint of the reduced model along ``q`` (N, nq)."""
    import pinocchio as pin

    q = np.atleast_2d(np.asarray(q, float))
    data = robot.model.createData()
    out = np.empty((len(q), robot.model.njoints, 4, 4))
    for n, qn in enumerate(q):
        pin.forwardKinematics(robot.model, data, qn)
        for j in range(robot.model.njoints):
            out[n, j] = data.oMi[j].homogeneous
    return out
