"""Fixed-base arms from example-robot-data (URDFs only), or any URDF by path, as Pinocchio models.

``load_robot("panda")`` returns a :class:`Robot`: the arm's Pinocchio ``Model`` with every joint
that does not move the end-effector locked (fingers, grippers), the ee frame, the base placement
(``base2world``, default the world origin), the default grasp (``object2ee``: a top grasp, the ee
z axis along the object's -z, object origin at the TCP), a home configuration that puts the ee in
the table workspace, and joint position and velocity limits from the URDF. Continuous joints are
turned into revolute joints limited to +-2 pi, so that ``q`` is always ``nq == nv`` angles [rad]
and a joint CSV holds plain radians.

The example-robot-data prefix is found through the installed distribution's file list, then
through ``cmeel.prefix`` beside any ``sys.path`` entry.

Mesh files are resolved once, at load, the way ROS tools resolve them (``robots.meshes``):
``package://NAME/rest`` is ``rest`` inside the package folder NAME, found above the URDF (a
folder named NAME, or whose ``package.xml`` names NAME), then in ``ROS_PACKAGE_PATH`` and
``AMENT_PREFIX_PATH``, then in example-robot-data's own share prefix (where
``package://example-robot-data/robots/...`` lives); ``file://`` and plain paths are absolute or
relative to the URDF's folder. A mesh that cannot be found is reported by
:meth:`Robot.require_meshes`, naming the URDF and the package.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from tacit.core.errors import InputError
from tacit.robots.kinematics import SymbolicKinematics, frame_id
from tacit.robots.meshes import _resolve_meshes, robots_dir

_CONTINUOUS_LIMIT = 2.0 * np.pi  # [rad] range given to continuous joints
_DEFAULT_VELOCITY = 2.0  # [rad/s] or [m/s] when a URDF gives no (or a zero) velocity limit


@dataclass(frozen=True)
class RobotSpec:
    """One registered arm: where its URDF is and how it is used."""

    name: str
    urdf: str  # relative to the example-robot-data ``robots`` folder
    ee_frame: str
    home: tuple[float, ...]  # [rad] arm joints in model order; ee in the table workspace
    description: str = ""
    # Operational frame added when ``ee_frame`` is not in the URDF: parent frame, xyz [m] and
    # rpy [rad] relative to the parent frame.
    tcp_parent: str | None = None
    tcp_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tcp_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # [rad/s^2] joint acceleration limits in model order (URDFs carry none), when known
    acceleration_limit: tuple[float, ...] | None = None


# Home configurations: damped least-squares IK solutions for a top-down ee pose in the
# workspace (tests/test_robots.py checks their ee position, orientation and limits).
REGISTRY: dict[str, RobotSpec] = {
    spec.name: spec
    for spec in [
        RobotSpec(
            "panda",
            "panda_description/urdf/panda.urdf",
            "panda_hand_tcp",
            (0.0, -0.1848, 0.0, -2.4967, 0.0, 2.3119, 0.7854),
            "Franka Emika Panda, 7 dof",
            tcp_parent="panda_hand",
            tcp_xyz=(0.0, 0.0, 0.1034),
            acceleration_limit=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),  # the datasheet's
        ),
        RobotSpec(
            "ur3",
            "ur_description/urdf/ur3_robot.urdf",
            "tool0",
            (-0.3268, -0.5814, 0.5993, 1.5529, 1.5708, 1.2440),
            "Universal Robots UR3",
        ),
        RobotSpec(
            "ur5",
            "ur_description/urdf/ur5_robot.urdf",
            "tool0",
            (-0.2450, -1.1652, 1.5503, 1.1856, 1.5708, 1.3258),
            "Universal Robots UR5",
        ),
        RobotSpec(
            "ur10",
            "ur_description/urdf/ur10_robot.urdf",
            "tool0",
            (-0.3729, -1.3854, 2.1271, 0.8291, 1.5708, 1.1979),
            "Universal Robots UR10",
        ),
        RobotSpec(
            "z1",
            "z1_description/urdf/z1.urdf",
            "z1_tcp",
            (0.0, 1.7860, -1.5070, 1.2918, 0.0, 0.0),
            "Unitree Z1, 6 dof (gripper locked)",
            tcp_parent="gripperStator",
            tcp_xyz=(0.12, 0.0, 0.0),
            tcp_rpy=(0.0, -np.pi / 2, np.pi),  # z along the gripper, x to the arm's left
        ),
        RobotSpec(
            "xarm7",
            "xarm_description/urdf/xarm7.urdf",
            "link_eef",
            (0.0, 0.1241, 0.0, 0.8516, 0.0, 0.7275, 0.0),
            "UFactory xArm 7",
        ),
        RobotSpec(
            "kinova",
            "kinova_description/robots/kinova.urdf",
            "kinova_tcp",
            (-1.5490, 3.6291, 1.4647, 3.1416, 2.1644, 0.0218),
            "Kinova Jaco2 j2s6s200, 6 dof (continuous joints limited to +-2 pi)",
            tcp_parent="j2s6s200_link_6",
            tcp_xyz=(0.0, 0.0, -0.16),
            tcp_rpy=(np.pi, 0.0, 0.0),
        ),
        RobotSpec(
            "so100",
            "so_arm_description/urdf/so100.urdf",
            "so100_tcp",
            (1.7496, 2.4380, -2.2990, 1.0902, -0.1788),
            "SO-ARM100, 5 dof (jaw locked)",
            tcp_parent="gripper",
            tcp_xyz=(0.0, -0.1, 0.0),
            tcp_rpy=(np.pi / 2, np.pi, 0.0),  # z along the jaws
        ),
        RobotSpec(
            "so101",
            "so_arm_description/urdf/so101.urdf",
            "so101_tcp",
            (-0.0023, -0.1948, 0.4063, 1.3593, 0.0463),
            "SO-ARM101, 5 dof (jaw locked)",
            tcp_parent="gripper_frame_link",
            tcp_rpy=(0.0, 0.0, np.pi),
        ),
    ]
}
DEFAULT_ROBOT = "panda"


def top_grasp() -> pin.SE3:
    """``object2ee`` of a top grasp: a half turn about x, object origin at the TCP."""
    return pin.SE3(pin.utils.rotate("x", np.pi), np.zeros(3))


@dataclass(frozen=True, eq=False)
class Robot:
    """A loaded arm. Arrays are in model order: ``nq`` positions, ``nv`` velocities."""

    name: str
    model: pin.Model  # reduced: only the joints that move the ee
    ee_frame: str
    base: pin.SE3  # base2world
    grasp: pin.SE3  # object2ee
    q_home: np.ndarray  # (nq,) [rad]
    urdf: Path
    package_dirs: tuple[str, ...]
    locked_joints: dict[str, float] = field(default_factory=dict)  # name -> value [rad|m]
    source: str = ""  # what load_robot was given: a registered name, or the URDF's path
    acceleration_limit: np.ndarray | None = None  # (nq,) [rad/s^2] when known (the registry's)
    _urdf_xml: str = field(default="", repr=False)  # as loaded (continuous joints converted)
    _locked_in_xml: dict[str, float] = field(default_factory=dict, repr=False)
    _tcp: tuple | None = field(default=None, repr=False)
    _missing_meshes: tuple[str, ...] = field(default=(), repr=False)  # one reason per mesh

    def placed(self, base: pin.SE3 | None = None, grasp: pin.SE3 | None = None) -> Robot:
        """The same arm with another base placement (base2world) and/or grasp (object2ee); the
        geometry already read is shared, the kinematics are rebuilt on first use."""
        moved = replace(
            self,
            base=self.base if base is None else pin.SE3(base),
            grasp=self.grasp if grasp is None else pin.SE3(grasp),
        )
        for name in ("visual_model", "collision_model"):  # meshes do not move with the base
            if name in self.__dict__:
                moved.__dict__[name] = self.__dict__[name]
        return moved

    # ----- model facts -----------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def ee_frame_id(self) -> int:
        return frame_id(self.model, self.ee_frame)

    @property
    def joint_names(self) -> list[str]:
        """Names of the ``nq`` (== ``nv``) joints in model order (the joint CSV columns)."""
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    @property
    def lower(self) -> np.ndarray:
        """Lower joint position limits (nq,) [rad|m]."""
        return np.asarray(self.model.lowerPositionLimit, dtype=float).copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper joint position limits (nq,) [rad|m]."""
        return np.asarray(self.model.upperPositionLimit, dtype=float).copy()

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits (nv,) [rad/s|m/s]."""
        return np.asarray(self.model.velocityLimit, dtype=float).copy()

    @functools.cached_property
    def kinematics(self) -> SymbolicKinematics:
        """CasADi forward kinematics of the ee and the held object, built once per robot."""
        return SymbolicKinematics(self)

    # ----- geometry for viewers (loaded on first use; meshes are slow to read) ---------------
    def require_meshes(self) -> None:
        """Raise ``InputError`` naming the URDF and the package when a mesh cannot be found
        (cheap: the paths were resolved at load; call it before work that ends in a viewer)."""
        if self._missing_meshes:
            more = len(self._missing_meshes) - 1
            extra = f" (and {more} more mesh(es))" if more else ""
            raise InputError(self._missing_meshes[0] + extra, str(self.urdf))

    def geometry_digest(self) -> str:
        """A digest of what the geometry models are read from: the URDF as loaded (mesh paths
        resolved), the joints locked in it, the tool frame, the reduced model's joints and
        frames, and every mesh file it names (path, size, modification time). Equal digests:
        the same geometry (what a cache of something computed from the meshes is keyed on)."""
        import hashlib
        import os

        digest = hashlib.sha1(self._urdf_xml.encode())
        joints = list(self.model.names)
        frames = [f.name for f in self.model.frames]
        digest.update(
            repr((sorted(self._locked_in_xml.items()), self._tcp, joints, frames)).encode()
        )
        names = sorted(
            {m.get("filename") for m in ET.fromstring(self._urdf_xml).iter("mesh")} - {None}
        )
        for name in names:
            try:
                stat = os.stat(name)
                digest.update(f"{name}\0{stat.st_size}\0{stat.st_mtime_ns}\0".encode())
            except OSError:
                digest.update(f"{name}\0missing\0".encode())
        return digest.hexdigest()

    def _reduced_geometry(self, kind: pin.GeometryType) -> pin.GeometryModel:
        """The URDF's geometry of ``kind`` on the reduced model (mesh paths resolved); each kind
        is loaded only when asked for (the visual meshes take a second, the collision checks
        do not need them)."""
        self.require_meshes()
        full = pin.buildModelFromXML(self._urdf_xml)
        if self._tcp is not None:
            _add_tcp_frame(full, *self._tcp)
        geom = pin.buildGeomFromUrdfString(full, self._urdf_xml, kind, None,
                                           list(self.package_dirs))  # fmt: skip
        lock_ids, q_ref = _lock_list(full, self._locked_in_xml)
        return pin.buildReducedModel(full, [geom], lock_ids, q_ref)[1][0]

    @functools.cached_property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the reduced model (mesh paths resolved)."""
        return self._reduced_geometry(pin.GeometryType.VISUAL)

    @functools.cached_property
    def collision_model(self) -> pin.GeometryModel:
        """Collision geometry of the reduced model."""
        return self._reduced_geometry(pin.GeometryType.COLLISION)

    # ----- Pinocchio forward kinematics (the reference the CasADi kinematics is tested against)
    def ee_placements(self, q: np.ndarray) -> np.ndarray:
        """``ee2world`` homogeneous matrices (N, 4, 4) for joint positions ``q`` (N, nq)."""
        return self.frame_placements(q, self.ee_frame)

    def object_placements(self, q: np.ndarray) -> np.ndarray:
        """``object2world = ee2world * object2ee`` (N, 4, 4) for ``q`` (N, nq)."""
        return self.ee_placements(q) @ self.grasp.homogeneous

    def frame_placements(self, q: np.ndarray, frame: str) -> np.ndarray:
        """``frame2world`` (N, 4, 4) by ``pin.framesForwardKinematics`` per sample."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != self.nq:
            raise InputError(f"expected joint positions of shape (N, {self.nq}), got {q.shape}")
        fid = frame_id(self.model, frame)
        data = self.model.createData()
        base = self.base.homogeneous
        out = np.empty((len(q), 4, 4))
        for i, qi in enumerate(q):  # Pinocchio evaluates one configuration at a time
            pin.framesForwardKinematics(self.model, data, qi)
            out[i] = base @ data.oMf[fid].homogeneous
        return out

    def geometry_placements(self, q: np.ndarray, geometry: pin.GeometryModel) -> np.ndarray:
        """Placements (N, G, 4, 4) in the base frame (base2world not applied, no mesh scale) of
        every object of ``geometry`` (the visual or the collision model) along ``q`` (N, nq)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        objects = list(geometry.geometryObjects)
        joints = sorted({g.parentJoint for g in objects})  # each joint's placement once
        data = self.model.createData()
        placed = np.empty((len(q), len(joints), 4, 4))
        for i, qi in enumerate(q):  # Pinocchio evaluates one configuration at a time
            pin.forwardKinematics(self.model, data, qi)
            for k, j in enumerate(joints):
                placed[i, k] = data.oMi[j].homogeneous
        # oMg = oMi[parent] * placement, as pin.updateGeometryPlacements composes them
        local = np.array([g.placement.homogeneous for g in objects]).reshape(-1, 4, 4)
        parent = [joints.index(g.parentJoint) for g in objects]
        return np.einsum("ngab,gbc->ngac", placed[:, parent], local)

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Per sample: all joints inside their position limits (+ ``tol``), (N,) bool."""
        q = np.atleast_2d(q)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=1)


def known_robots() -> list[str]:
    """Registered robot names, default first."""
    return [DEFAULT_ROBOT] + sorted(n for n in REGISTRY if n != DEFAULT_ROBOT)


def _continuous_to_revolute(xml: str) -> str:
    """Make every ``continuous`` joint ``revolute`` within +-2 pi (keeps its velocity limit)."""
    root = ET.fromstring(xml)
    changed = False
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        changed = True
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity=str(_DEFAULT_VELOCITY))
        limit.set("lower", repr(-_CONTINUOUS_LIMIT))
        limit.set("upper", repr(_CONTINUOUS_LIMIT))
    return ET.tostring(root, encoding="unicode") if changed else xml


def _add_tcp_frame(model: pin.Model, name: str, parent: str, placement: pin.SE3) -> None:
    """Add operational frame ``name`` at ``placement`` relative to frame ``parent``."""
    if model.existFrame(name):
        return
    parent_id = frame_id(model, parent)
    pf = model.frames[parent_id]
    model.addFrame(
        pin.Frame(
            name,
            pf.parentJoint,
            parent_id,
            pf.placement * placement,
            pin.FrameType.OP_FRAME,
        )
    )


def _chain_joints(model: pin.Model, frame: str) -> set[int]:
    """Joint ids on the path from the universe to ``frame``."""
    joint = model.frames[frame_id(model, frame)].parentJoint
    chain = set()
    while joint > 0:
        chain.add(joint)
        joint = model.parents[joint]
    return chain


def _lock_list(model: pin.Model, locked: dict[str, float]) -> tuple[list[int], np.ndarray]:
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        jid = model.getJointId(name)
        ids.append(jid)
        q_ref[model.joints[jid].idx_q] = value
    return ids, q_ref


def _read_urdf(path: Path) -> str:
    """The URDF text, checked to be well-formed XML (errors name the line and column)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read URDF ({err})", str(path)) from err
    try:
        ET.fromstring(text)
    except ET.ParseError as err:
        line, column = err.position
        raise InputError(f"not well-formed XML ({err.msg})", f"{path}:{line}:{column}") from err
    return text


def _link_names(xml: str) -> set[str]:
    return {link.get("name") for link in ET.fromstring(xml).iter("link")}


def _fixed_joint_names(xml: str) -> set[str]:
    return {j.get("name") for j in ET.fromstring(xml).iter("joint") if j.get("type") == "fixed"}


def _rename_joints(xml: str, names: dict[str, str]) -> str:
    """Rename joints (and every ``joint=`` / ``<joint name>`` reference to them)."""
    root = ET.fromstring(xml)
    for element in root.iter():
        for attr in ("name", "joint"):
            if element.tag in ("joint", "mimic") and element.get(attr) in names:
                element.set(attr, names[element.get(attr)])
    return ET.tostring(root, encoding="unicode")


def _build_full(
    xml: str, urdf: Path, tcp: tuple | None, ee: str | None, preset: dict[str, float]
) -> tuple[pin.Model, str, dict[str, float]]:
    """Full model (+ TCP frame), the ee frame, and the joints to lock: those off the ee chain,
    at their ``preset`` value if any, else at 0 clipped into their limits."""
    try:
        full = pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as err:
        raise InputError(f"not a valid URDF model ({err})", str(urdf)) from err
    if tcp is not None:
        _add_tcp_frame(full, *tcp)
    if ee is None:
        ee = full.frames[len(full.frames) - 1].name
    try:
        frame_id(full, ee)
    except InputError as err:
        raise InputError(err.reason, "--ee-frame") from err
    chain = _chain_joints(full, ee)
    locked = {}
    for jid in range(1, full.njoints):
        if jid not in chain:
            idx = full.joints[jid].idx_q
            value = preset.get(full.names[jid], 0.0)
            value = np.clip(value, full.lowerPositionLimit[idx], full.upperPositionLimit[idx])
            locked[full.names[jid]] = float(value)
    return full, ee, locked


def load_robot(
    name_or_urdf: str | Path = DEFAULT_ROBOT,
    ee_frame: str | None = None,
    base: pin.SE3 | None = None,
    grasp: pin.SE3 | None = None,
) -> Robot:
    """Load a registered arm by name, or any fixed-base URDF by path.

    Parameters
    ----------
    name_or_urdf : str or Path
        A name from :func:`known_robots` or a path to a ``.urdf`` file.
    ee_frame : str, optional
        End-effector frame; default the registry's, or the URDF's last frame.
    base : pinocchio.SE3, optional
        ``base2world``; default the world origin.
    grasp : pinocchio.SE3, optional
        ``object2ee``; default :func:`top_grasp`.

    Joints that are not on the chain from the base to the ee frame (fingers, grippers) are
    locked: at their home position when the registry has one (an ee frame up the arm locks the
    wrist where home has it), else at 0 clipped into their limits.
    """
    key = str(name_or_urdf)
    spec = REGISTRY.get(key.lower())
    tcp = None
    if spec is not None:
        root = robots_dir()
        urdf = (root / spec.urdf).resolve()  # one spelling of a path, as a URDF given by path
        package_dirs = (str(root.parents[1]), str(root), str(urdf.parents[1]))
        ee = ee_frame or spec.ee_frame
        if spec.tcp_parent is not None:
            placement = pin.SE3(pin.rpy.rpyToMatrix(*spec.tcp_rpy), np.array(spec.tcp_xyz))
            tcp = (spec.ee_frame, spec.tcp_parent, placement)
    elif key.lower().endswith(".urdf") or Path(key).is_file():
        urdf = Path(key).expanduser().resolve()
        if not urdf.is_file():
            raise InputError("URDF file not found", str(urdf))
        package_dirs = tuple(str(p) for p in list(urdf.parents)[:4])
        ee = ee_frame
    else:
        raise InputError(
            f"unknown robot '{key}'; expected one of {', '.join(known_robots())} or a .urdf path",
            "--robot",
        )

    xml = _continuous_to_revolute(_read_urdf(urdf))
    xml, missing_meshes = _resolve_meshes(xml, urdf)
    home: dict[str, float] = {}  # joint name -> home position [rad]
    if spec is not None:  # the registry's home is given for the default ee chain
        full, _, _ = _build_full(xml, urdf, tcp, spec.ee_frame, {})
        arm = [full.names[j] for j in sorted(_chain_joints(full, spec.ee_frame))]
        if len(arm) != len(spec.home):
            raise InputError(f"home of '{spec.name}' has {len(spec.home)} joints, arm {len(arm)}")
        home = dict(zip(arm, spec.home, strict=True))
    full, ee, locked = _build_full(xml, urdf, tcp, ee, home)
    clashes = _link_names(xml) & (set(locked) | _fixed_joint_names(xml))
    renamed = {name: f"{name}_joint" for name in clashes}
    if clashes and locked:  # Pinocchio's reduction trips over joints named like links
        xml = _rename_joints(xml, renamed)
        full, ee, locked = _build_full(xml, urdf, tcp, ee, home)
    original = {new: old for old, new in renamed.items()}
    lock_ids, q_ref = _lock_list(full, locked)
    model = pin.buildReducedModel(full, lock_ids, q_ref) if lock_ids else full
    model.name = spec.name if spec is not None else urdf.stem

    # Velocity limits: a URDF without one gives 0; such a joint would never move.
    vel = np.asarray(model.velocityLimit, dtype=float)
    model.velocityLimit = np.where(vel > 0.0, vel, _DEFAULT_VELOCITY)

    # home: the registry's where it has one, else mid-range of finite limits
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    names = [model.names[j] for j in range(1, model.njoints)]
    q_home = np.array([home.get(n, m) for n, m in zip(names, mid, strict=True)])

    return Robot(
        name=model.name,
        model=model,
        ee_frame=ee,
        base=pin.SE3.Identity() if base is None else pin.SE3(base),
        grasp=top_grasp() if grasp is None else pin.SE3(grasp),
        q_home=q_home,
        urdf=urdf,
        package_dirs=package_dirs,
        locked_joints={original.get(k, k): v for k, v in locked.items()},
        source=spec.name if spec is not None else str(urdf),
        acceleration_limit=_acceleration(spec, ee, model),
        _locked_in_xml=locked,
        _urdf_xml=xml,
        _tcp=tcp,
        _missing_meshes=missing_meshes,
    )


def _acceleration(spec: RobotSpec | None, ee: str, model: pin.Model) -> np.ndarray | None:
    """The registry's joint acceleration limits (nq,) [rad/s^2], when they fit this model (the
    default ee chain: an ee frame up the arm locks joints and drops them)."""
    if spec is None or spec.acceleration_limit is None or ee != spec.ee_frame:
        return None
    limit = np.asarray(spec.acceleration_limit, dtype=float)
    return limit if limit.shape == (model.nq,) else None
