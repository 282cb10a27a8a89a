"""CasADi forward kinematics generated from a Pinocchio model (the ``pin`` wheel has no
``pinocchio.casadi``).

The kinematic tree is walked once, joint by joint (``model.parents``, ``model.jointPlacements``),
with each joint's motion written symbolically from its motion subspace ``S``: a revolute joint
(``RX/RY/RZ``, ``RevoluteUnaligned``) rotates about ``S.angular``, a prismatic joint
(``PX/PY/PZ``, ``PrismaticUnaligned``) translates along ``S.linear``, and an unbounded (continuous)
revolute joint (``RUBX/RUBY/RUBZ``, unaligned) takes its rotation from ``q = (cos, sin)``. Frames
hang off their ``parentJoint`` at ``frame.placement``. Anything else (free flyer, spherical,
planar, helical, mimic) is rejected with an ``InputError``: a fixed-base arm does not need it.

The expressions are ``SX``: a 7-dof arm's pose is a few hundred scalar operations, which IPOPT
evaluates fastest as SX. Every ``casadi.Function`` is built once per ``SymbolicKinematics``; an
optimiser over ``N`` knots embeds them as ``kin.object_pose.map(N)`` (or calls them on
``MX``/``SX`` symbols), which keeps one copy of the expression graph however many knots there
are. (Named apart from ``core.trajectory.Kinematics``, a trajectory's velocities.)

Frames: ``base2world`` (the robot's base placement) is applied, so every output is in the world
frame; ``object_pose`` takes the base placement and the grasp as inputs instead. The Jacobian
is Pinocchio's ``LOCAL_WORLD_ALIGNED`` one: rows ``(v, w)`` of the frame
origin's linear velocity and the frame's angular velocity, both in world axes, per unit joint
*velocity* (``nv`` columns; equal to ``nq`` except for unbounded joints).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from tacit.core.errors import InputError

_AXIS_TOL = 1e-12


@dataclass(frozen=True)
class _JointMotion:
    """How one joint moves: ``kind`` in {"revolute", "prismatic", "unbounded"}, unit ``axis``."""

    kind: str
    axis: np.ndarray  # (3,) unit, in the joint frame
    idx_q: int
    idx_v: int


def _joint_motion(model: pin.Model, joint_id: int) -> _JointMotion:
    """Classify joint ``joint_id`` from its motion subspace; reject what an arm does not use."""
    joint = model.joints[joint_id]
    name = model.names[joint_id]
    if joint.nv != 1 or joint.nq not in (1, 2):
        raise InputError(
            f"joint '{name}' is a {joint.shortname()} (nq={joint.nq}, nv={joint.nv}); "
            "expected a 1-dof revolute, continuous or prismatic joint",
            "robot model",
        )
    data = joint.createData()
    q = pin.neutral(model)[joint.idx_q : joint.idx_q + joint.nq]
    joint.calc(data, q)
    subspace = np.asarray(data.S, dtype=float).reshape(6)
    linear, angular = subspace[:3], subspace[3:]
    if np.linalg.norm(linear) < _AXIS_TOL and np.linalg.norm(angular) > _AXIS_TOL:
        kind = "unbounded" if joint.nq == 2 else "revolute"
        axis = angular / np.linalg.norm(angular)
    elif (
        np.linalg.norm(angular) < _AXIS_TOL and np.linalg.norm(linear) > _AXIS_TOL and joint.nq == 1
    ):
        kind, axis = "prismatic", linear / np.linalg.norm(linear)
    else:
        raise InputError(
            f"joint '{name}' ({joint.shortname()}) is neither a pure rotation nor a pure "
            "translation; expected a revolute, continuous or prismatic joint",
            "robot model",
        )
    return _JointMotion(kind, axis, joint.idx_q, joint.idx_v)


def frame_id(model: pin.Model, name: str) -> int:
    """Id of frame ``name``; when a joint and a link share the name, the link (BODY) or an
    operational frame wins. Unknown name -> ``InputError`` listing the frames."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        raise InputError(
            f"frame '{name}' is not in the model; known frames: "
            + ", ".join(dict.fromkeys(f.name for f in model.frames)),
            "frame",
        )
    preferred = (pin.FrameType.OP_FRAME, pin.FrameType.BODY)
    return next((i for i in ids if model.frames[i].type in preferred), ids[0])


def _rotation(axis: np.ndarray, cos: ca.SX, sin: ca.SX) -> ca.SX:
    """Rodrigues' rotation about a constant unit ``axis`` given cos and sin of the angle (3, 3)."""
    k = pin.skew(np.asarray(axis, dtype=float))
    return ca.SX(np.eye(3)) + sin * ca.SX(k) + (1.0 - cos) * ca.SX(k @ k)


def _se3(placement: pin.SE3) -> tuple[ca.SX, ca.SX]:
    return ca.SX(np.asarray(placement.rotation)), ca.SX(np.asarray(placement.translation))


def _compose(a: tuple[ca.SX, ca.SX], b: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """(R_a, p_a) * (R_b, p_b): the pose of B's child in A's parent frame."""
    return ca.mtimes(a[0], b[0]), a[1] + ca.mtimes(a[0], b[1])


def _vee(skew: ca.SX) -> ca.SX:
    """Axial vector (3,) of a (numerically) skew-symmetric 3x3 matrix, averaged for symmetry."""
    return 0.5 * ca.vertcat(
        skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]
    )


class SymbolicKinematics:
    """Symbolic forward kinematics of one robot, every ``casadi.Function`` built once.

    Parameters
    ----------
    robot : robots.registry.Robot or pinocchio.Model
        A registered/loaded robot (its ``ee_frame``, ``base`` and ``grasp`` are used) or a bare
        Pinocchio model (ee = the last frame, base = identity, grasp = identity).
    frame : str, optional
        Frame whose pose ``fk``/``fk_matrix``/``jac`` return; default the robot's ee frame.
    base2world : pinocchio.SE3, optional
        Robot base pose in the world; default ``robot.base`` (identity for a bare model).
    grasp : pinocchio.SE3, optional
        ``object2ee``: the held object's pose in the ee frame, used by ``object_fk`` and
        ``object_jac``; default ``robot.grasp`` (identity for a bare model).

    Attributes (all ``casadi.Function``; ``q`` is a column of ``nq`` joint positions [rad|m])
    ----------
    fk : q -> (p (3, 1) [m], R (3, 3))
        The frame's pose in the world: ``frame2world``.
    fk_matrix : q -> T (4, 4), the same pose as a homogeneous matrix.
    object_pose : (q, base_p (3,), base_R (3, 3), grasp_p (3,), grasp_R (3, 3)) -> (p, R),
        object2world for any base placement and grasp given as inputs.
    jac : q -> J (6, nv), LOCAL_WORLD_ALIGNED Jacobian ``(v; w)`` of the frame.
    object_fk : q -> (p (3, 1), R (3, 3)), ``object2world = frame2world * object2ee``.
    object_jac : q -> J (6, nv), LOCAL_WORLD_ALIGNED Jacobian of the object frame.
    """

    def __init__(
        self,
        robot: object,
        frame: str | None = None,
        base2world: pin.SE3 | None = None,
        grasp: pin.SE3 | None = None,
    ):
        model = robot if isinstance(robot, pin.Model) else robot.model
        self.model: pin.Model = model
        if frame is None:
            frame = getattr(robot, "ee_frame", None) or model.frames[len(model.frames) - 1].name
        frame_id(model, frame)  # validates the name
        self.frame = frame
        if base2world is None:
            base2world = getattr(robot, "base", None)
        if grasp is None:
            grasp = getattr(robot, "grasp", None)
        self.base2world = pin.SE3.Identity() if base2world is None else pin.SE3(base2world)
        self.grasp = pin.SE3.Identity() if grasp is None else pin.SE3(grasp)
        self.nq, self.nv = model.nq, model.nv
        self._motions = [_joint_motion(model, j) for j in range(1, model.njoints)]

        self.q = ca.SX.sym("q", self.nq)
        self._joint2base = self._joint_poses(self.q)
        base = _se3(self.base2world)
        self._joint2world = [_compose(base, pose) for pose in self._joint2base]
        self._dq_dv = self._tangent_map(self.q)

        p, rot = self.frame_pose_sx(frame)
        p_obj, rot_obj = self.frame_pose_sx(frame, self.grasp)
        self.fk = ca.Function("fk", [self.q], [p, rot], ["q"], ["p", "R"])
        self.fk_matrix = ca.Function("fk_matrix", [self.q], [self._matrix(p, rot)], ["q"], ["T"])
        self.jac = ca.Function(
            "frame_jacobian", [self.q], [self._jacobian_sx(p, rot)], ["q"], ["J"]
        )
        self.object_fk = ca.Function("object_fk", [self.q], [p_obj, rot_obj], ["q"], ["p", "R"])
        self.object_jac = ca.Function(
            "object_jac", [self.q], [self._jacobian_sx(p_obj, rot_obj)], ["q"], ["J"]
        )
        self.object_pose = self._placed_object_pose(frame)
        self.structure_key = self._structure_key()

    def _placed_object_pose(self, frame: str) -> ca.Function:
        """``(q, base_p, base_R, grasp_p, grasp_R) -> (p (3, 1), R (3, 3))``: object2world with
        the base placement (base2world) and the grasp (object2ee) as inputs, not constants, so
        that an optimiser can make them parameters or decision variables."""
        base_p, base_r = ca.SX.sym("base_p", 3), ca.SX.sym("base_R", 3, 3)
        grasp_p, grasp_r = ca.SX.sym("grasp_p", 3), ca.SX.sym("grasp_R", 3, 3)
        f = self.model.frames[frame_id(self.model, frame)]
        ee_r, ee_p = _compose(self._joint2base[f.parentJoint], _se3(f.placement))
        rot = ca.mtimes(base_r, ca.mtimes(ee_r, grasp_r))
        p = ca.mtimes(base_r, ca.mtimes(ee_r, grasp_p) + ee_p) + base_p
        return ca.Function(
            "object_pose",
            [self.q, base_p, base_r, grasp_p, grasp_r],
            [p, rot],
            ["q", "base_p", "base_R", "grasp_p", "grasp_R"],
            ["p", "R"],
        )

    def _structure_key(self) -> str:
        """A digest of everything that shapes :attr:`object_pose` (the kinematic tree and the ee
        frame; not the base or the grasp): equal keys, interchangeable compiled problems."""
        import hashlib

        numbers: list[float] = [float(self.nq), float(self.nv)]
        for joint_id, motion in enumerate(self._motions, start=1):
            numbers += [float(self.model.parents[joint_id]), float(motion.idx_q)]
            numbers += list(np.asarray(self.model.jointPlacements[joint_id].homogeneous).ravel())
            numbers += [float(("revolute", "unbounded", "prismatic").index(motion.kind))]
            numbers += list(motion.axis)
        f = self.model.frames[frame_id(self.model, self.frame)]
        numbers += [float(f.parentJoint), *np.asarray(f.placement.homogeneous).ravel()]
        digest = hashlib.sha1(np.round(np.asarray(numbers), 12).tobytes()).hexdigest()
        return f"{self.model.name}:{self.frame}:{digest}"

    # ----- building blocks -----------------------------------------------------------------
    def _joint_poses(self, q: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
        """Pose ``(R, p)`` in the base frame of every joint frame (index 0 = universe, the base)."""
        poses = [_se3(pin.SE3.Identity())]
        for joint_id, motion in enumerate(self._motions, start=1):
            parent = poses[self.model.parents[joint_id]]
            placed = _compose(parent, _se3(self.model.jointPlacements[joint_id]))
            if motion.kind == "revolute":
                angle = q[motion.idx_q]
                moved = (_rotation(motion.axis, ca.cos(angle), ca.sin(angle)), ca.SX.zeros(3))
            elif motion.kind == "unbounded":
                cos, sin = q[motion.idx_q], q[motion.idx_q + 1]
                moved = (_rotation(motion.axis, cos, sin), ca.SX.zeros(3))
            else:
                moved = (ca.SX(np.eye(3)), ca.SX(motion.axis) * q[motion.idx_q])
            poses.append(_compose(placed, moved))
        return poses

    def _tangent_map(self, q: ca.SX) -> ca.SX:
        """``dq/dv`` (nq, nv): identity, or ``(cos, sin)' = (-sin, cos)`` for unbounded joints."""
        dq_dv = ca.SX.zeros(self.nq, self.nv)
        for motion in self._motions:
            if motion.kind == "unbounded":
                dq_dv[motion.idx_q, motion.idx_v] = -q[motion.idx_q + 1]
                dq_dv[motion.idx_q + 1, motion.idx_v] = q[motion.idx_q]
            else:
                dq_dv[motion.idx_q, motion.idx_v] = 1.0
        return dq_dv

    def frame_pose_sx(self, frame: str, offset: pin.SE3 | None = None) -> tuple[ca.SX, ca.SX]:
        """Symbolic world pose ``(p (3,1), R (3,3))`` of ``frame * offset`` as SX in ``self.q``."""
        f = self.model.frames[frame_id(self.model, frame)]
        pose = _compose(self._joint2world[f.parentJoint], _se3(f.placement))
        if offset is not None:
            pose = _compose(pose, _se3(offset))
        return pose[1], pose[0]

    def joint_points(self, points: list[tuple[int, np.ndarray]]) -> ca.Function:
        """``q -> (3, S)``: points given as ``(joint index, (3,) position in that joint's frame
        [m])`` in the base frame (base2world not applied), e.g. the centres of collision
        spheres."""
        columns = []
        for joint, point in points:
            rot, trans = self._joint2base[int(joint)]
            columns.append(ca.mtimes(rot, ca.DM(np.asarray(point, float))) + trans)
        out = ca.horzcat(*columns) if columns else ca.SX.zeros(3, 0)
        return ca.Function("joint_points", [self.q], [out], ["q"], ["points"])

    def joint_frames(self, joints: list[int]) -> ca.Function:
        """``q -> (12, J)``: the pose of each of ``joints`` (joint indices) in the base frame,
        a column each: ``vec(R)`` (column-major) then ``p``. Points on many joints at one
        configuration share one evaluation of the chain (the collision spheres)."""
        columns = [ca.vertcat(ca.vec(self._joint2base[int(j)][0]), self._joint2base[int(j)][1])
                   for j in joints]  # fmt: skip
        out = ca.horzcat(*columns) if columns else ca.SX.zeros(12, 0)
        return ca.Function("joint_frames", [self.q], [out], ["q"], ["frames"])

    def _jacobian_sx(self, p: ca.SX, rot: ca.SX) -> ca.SX:
        """LOCAL_WORLD_ALIGNED Jacobian (6, nv): ``dp/dv`` and ``vee(dR/dv_k R^T)``."""
        jp = ca.mtimes(ca.jacobian(p, self.q), self._dq_dv)
        jr = ca.mtimes(ca.jacobian(ca.vec(rot), self.q), self._dq_dv)  # (9, nv), column-major
        columns = []
        for k in range(self.nv):
            d_rot = ca.reshape(jr[:, k], 3, 3)
            columns.append(_vee(ca.mtimes(d_rot, rot.T)))
        return ca.vertcat(jp, ca.horzcat(*columns))

    @staticmethod
    def _matrix(p: ca.SX, rot: ca.SX) -> ca.SX:
        return ca.vertcat(ca.horzcat(rot, p), ca.SX(np.array([[0.0, 0.0, 0.0, 1.0]])))

    # ----- conveniences --------------------------------------------------------------------
    def evaluate(self, q: np.ndarray, which: str = "fk") -> tuple[np.ndarray, ...] | np.ndarray:
        """Numeric batch evaluation for checking: ``q`` (N, nq) -> arrays with a leading N axis.

        ``which`` is ``"fk"`` or ``"object_fk"`` -> ``(p (N, 3), R (N, 3, 3))``, or ``"jac"`` /
        ``"object_jac"`` -> ``J (N, 6, nv)``. Uses ``Function.map``, so it is one call.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = len(q)
        fun = getattr(self, which).map(n)
        out = fun(q.T)
        if which in ("fk", "object_fk"):
            p = np.asarray(out[0]).T
            rot = np.asarray(out[1]).reshape(3, n, 3).transpose(1, 0, 2)
            return p, rot
        return np.asarray(out).reshape(6, n, self.nv).transpose(1, 0, 2)
