"""CasADi inverse dynamics generated from a Pinocchio model: the recursive Newton-Euler
algorithm (RNEA), written from the same kinematic tree as ``robots.kinematics``.

The ``pin`` wheel has no ``pinocchio.casadi``, so the algorithm is spelled out once over the
model's tree (``model.parents``, ``model.jointPlacements``, ``model.inertias``) with each joint's
motion from its motion subspace (``robots.kinematics._joint_motion``: revolute, prismatic or
unbounded revolute). Spatial quantities follow Pinocchio's conventions: a motion is ``(v, w)``
(the linear velocity of the frame's origin and the angular velocity, both in the frame's axes),
a force ``(f, n)`` (force and moment about the frame's origin), an inertia ``(m, c, I_c)`` (mass,
centre of mass, rotational inertia about the centre of mass). Gravity enters as the base's
acceleration ``-g``, in the *base* frame.

The payload (the carried object) is a point mass ``m`` at the object frame (``frame * grasp``:
``robot.grasp`` in the ee frame), attached to the ee frame's parent body; a point mass has no
rotational inertia of its own, which is what a small carried object (a glass, a sponge) adds to
first order. Its mass is an *input* of the function, so that an optimiser can make it a
parameter.

``tau = rnea(q, v, a, g, m)`` equals ``pinocchio.rnea(model', data, q, v, a)`` where ``model'``
is the model with the payload's inertia added to that body and ``model'.gravity.linear = g``
(``tests/test_dynamics.py`` checks this to 1e-9 on random states of every registered arm).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from tacit.robots.kinematics import (
    _compose,
    _joint_motion,
    _rotation,
    _se3,
    frame_id,
)

GRAVITY = (0.0, 0.0, -9.81)  # [m/s^2] in the world frame


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.cross(a, b)


class _Inertia:
    """A body's ``(m, c, I_c)`` as SX (mass [kg], com (3,) [m], inertia about the com (3, 3))."""

    def __init__(self, mass, com, rot_inertia):
        self.mass, self.com, self.rot = mass, com, rot_inertia

    @classmethod
    def of(cls, inertia: pin.Inertia) -> _Inertia:
        return cls(
            ca.SX(float(inertia.mass)),
            ca.SX(np.asarray(inertia.lever, float)),
            ca.SX(np.asarray(inertia.inertia, float)),
        )

    def times(self, lin: ca.SX, ang: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Momentum ``I * (v, w)``: ``f = m (v - c x w)``, ``n = I_c w + c x f``."""
        f = self.mass * (lin - _cross(self.com, ang))
        return f, ca.mtimes(self.rot, ang) + _cross(self.com, f)


class SymbolicDynamics:
    """The RNEA of one robot as a ``casadi.Function``, built once.

    Parameters
    ----------
    robot : robots.registry.Robot or pinocchio.Model
        A registered/loaded robot (the payload hangs at its ee frame times its grasp) or a bare
        Pinocchio model (payload at the last frame).
    frame : str, optional
        Frame the payload is given in (default the robot's ee frame).
    grasp : pinocchio.SE3, optional
        object2frame, the payload's position (default ``robot.grasp``; identity for a model).

    Attributes
    ----------
    rnea : (q (nq,), v (nv,), a (nv,), g (3,) [m/s^2] gravity in the base frame, m [kg], c (3,)
        [m] the payload's position in its body's joint frame) -> tau (nv,) [N m | N], the joint
        efforts that produce acceleration ``a``. It depends on the model only: the grasp enters
        through ``c``, so one function serves every grasp.
    effort_limit : (nv,) [N m | N] the URDF's limits (``model.effortLimit``; 0 or infinite:
        unknown, no limit enforced or reported).
    payload_point : (3,) [m] the payload's position in its body's joint frame.
    payload_joint : int, the joint whose body carries the payload.
    """

    def __init__(self, robot: object, frame: str | None = None, grasp: pin.SE3 | None = None):
        model = robot if isinstance(robot, pin.Model) else robot.model
        self.model: pin.Model = model
        if frame is None:
            frame = getattr(robot, "ee_frame", None) or model.frames[len(model.frames) - 1].name
        if grasp is None:
            grasp = getattr(robot, "grasp", None)
        grasp = pin.SE3.Identity() if grasp is None else pin.SE3(grasp)
        self.payload_joint, self.payload_point = payload_site(model, frame, grasp)
        self.nq, self.nv = model.nq, model.nv
        self._motions = [_joint_motion(model, j) for j in range(1, model.njoints)]
        limit = np.asarray(model.effortLimit, float).copy()
        self.effort_limit = np.where(np.isfinite(limit) & (limit > 0), limit, np.inf)

        q, v, a = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nv), ca.SX.sym("a", self.nv)
        g, m, c = ca.SX.sym("g", 3), ca.SX.sym("m"), ca.SX.sym("c", 3)
        tau = self._rnea(q, v, a, g, m, c)
        self.rnea = ca.Function(
            "rnea", [q, v, a, g, m, c], [tau], ["q", "v", "a", "g", "m", "c"], ["tau"]
        )

    def _joint_transform(self, joint_id: int, q: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(R, p)``: joint ``joint_id``'s frame in its parent joint's frame at ``q``."""
        motion = self._motions[joint_id - 1]
        placed = _se3(self.model.jointPlacements[joint_id])
        if motion.kind == "revolute":
            angle = q[motion.idx_q]
            moved = (_rotation(motion.axis, ca.cos(angle), ca.sin(angle)), ca.SX.zeros(3))
        elif motion.kind == "unbounded":
            moved = (_rotation(motion.axis, q[motion.idx_q], q[motion.idx_q + 1]), ca.SX.zeros(3))
        else:
            moved = (ca.SX(np.eye(3)), ca.SX(motion.axis) * q[motion.idx_q])
        return _compose(placed, moved)

    def _subspace(self, joint_id: int) -> tuple[ca.SX, ca.SX]:
        motion = self._motions[joint_id - 1]
        axis = ca.SX(motion.axis)
        if motion.kind == "prismatic":
            return axis, ca.SX.zeros(3)
        return ca.SX.zeros(3), axis

    def _rnea(self, q: ca.SX, v: ca.SX, a: ca.SX, g: ca.SX, m: ca.SX, c: ca.SX) -> ca.SX:
        model = self.model
        n = model.njoints
        vel = [(ca.SX.zeros(3), ca.SX.zeros(3))] * n
        acc = [(-g, ca.SX.zeros(3))] * n  # the base accelerates up: gravity on every body
        force: list = [None] * n
        transforms: list = [None] * n
        payload = _Inertia(m, c, ca.SX.zeros(3, 3))
        for j in range(1, n):
            rot, p = transforms[j] = self._joint_transform(j, q)
            parent = model.parents[j]
            s_lin, s_ang = self._subspace(j)
            iv = self._motions[j - 1].idx_v
            # parent's motion in this joint's frame: w' = R^T w, v' = R^T (v + w x p)
            pv, pw = vel[parent]
            pa, pal = acc[parent]
            w = ca.mtimes(rot.T, pw) + s_ang * v[iv]
            lin = ca.mtimes(rot.T, pv + _cross(pw, p)) + s_lin * v[iv]
            al = ca.mtimes(rot.T, pal) + s_ang * a[iv]
            alin = ca.mtimes(rot.T, pa + _cross(pal, p)) + s_lin * a[iv]
            # + (v, w) x S qd
            sv_lin, sv_ang = s_lin * v[iv], s_ang * v[iv]
            alin = alin + _cross(w, sv_lin) + _cross(lin, sv_ang)
            al = al + _cross(w, sv_ang)
            vel[j], acc[j] = (lin, w), (alin, al)
            inertias = [_Inertia.of(model.inertias[j])]
            if j == self.payload_joint:
                inertias.append(payload)
            f, nm = ca.SX.zeros(3), ca.SX.zeros(3)
            for body in inertias:
                fa, na = body.times(alin, al)
                hv, hw = body.times(lin, w)
                # I a + v x* (I v), with (v, w) x* (f, n) = (w x f, w x n + v x f)
                f = f + fa + _cross(w, hv)
                nm = nm + na + _cross(w, hw) + _cross(lin, hv)
            force[j] = (f, nm)
        tau = [ca.SX(0)] * self.nv
        for j in range(n - 1, 0, -1):
            f, nm = force[j]
            s_lin, s_ang = self._subspace(j)
            tau[self._motions[j - 1].idx_v] = ca.dot(s_lin, f) + ca.dot(s_ang, nm)
            parent = model.parents[j]
            if parent > 0:
                rot, p = transforms[j]
                fp = ca.mtimes(rot, f)
                np_ = ca.mtimes(rot, nm) + _cross(p, fp)
                force[parent] = (force[parent][0] + fp, force[parent][1] + np_)
        return ca.vertcat(*tau)

    # ----- conveniences --------------------------------------------------------------------
    def evaluate(
        self,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        gravity: np.ndarray | None = None,
        payload: float = 0.0,
        point: np.ndarray | None = None,
    ) -> np.ndarray:
        """Efforts (N, nv) of states ``q`` (N, nq), ``v``, ``a`` (N, nv) in one mapped call;
        ``gravity`` (3,) in the base frame (default :data:`GRAVITY`), the payload [kg] at
        ``point`` (3,) of its body (default :attr:`payload_point`)."""
        point = self.payload_point if point is None else np.asarray(point, float)
        q = np.atleast_2d(np.asarray(q, float))
        n = len(q)
        g = np.asarray(GRAVITY if gravity is None else gravity, float).reshape(3, 1)
        out = self.rnea.map(n)(
            q.T, np.atleast_2d(v).T, np.atleast_2d(a).T, np.repeat(g, n, 1), float(payload), point
        )
        return np.asarray(out).T


_BUILT: dict[str, SymbolicDynamics] = {}


def dynamics_of(robot: object) -> SymbolicDynamics:
    """The robot's :class:`SymbolicDynamics`, built once per model (kinematic tree, ee frame
    and inertias); the functions do not depend on the base, the grasp or the payload."""
    key = model_key(robot)
    if key not in _BUILT:
        _BUILT[key] = SymbolicDynamics(robot)
    return _BUILT[key]


def model_key(robot: object) -> str:
    """A digest of what shapes the dynamics: the kinematic tree (``structure_key``) and the
    bodies' inertias."""
    import hashlib

    inertias = np.concatenate(
        [np.r_[i.mass, i.lever, np.asarray(i.inertia).ravel()] for i in robot.model.inertias]
    )
    digest = hashlib.sha1(np.round(inertias, 12).tobytes()).hexdigest()
    return f"{robot.kinematics.structure_key}:{digest}"


def payload_site(
    robot: object, frame: str | None = None, grasp: pin.SE3 | None = None
) -> tuple[int, np.ndarray]:
    """``(joint, point (3,) [m])``: the body that carries the payload (the frame's parent
    joint) and the object frame's origin in that joint's frame (``frame * grasp``); defaults
    as :class:`SymbolicDynamics`'s."""
    model = robot if isinstance(robot, pin.Model) else robot.model
    if frame is None:
        frame = getattr(robot, "ee_frame", None) or model.frames[len(model.frames) - 1].name
    if grasp is None:
        grasp = getattr(robot, "grasp", None)
    grasp = pin.SE3.Identity() if grasp is None else pin.SE3(grasp)
    f = model.frames[frame_id(model, frame)]
    return int(f.parentJoint), np.asarray((f.placement * grasp).translation, float)


def base_gravity(base2world: pin.SE3) -> np.ndarray:
    """Gravity (3,) [m/s^2] in the robot's base frame: the world's :data:`GRAVITY` turned."""
    return np.asarray(base2world.rotation, float).T @ np.asarray(GRAVITY, float)


def with_payload(model: pin.Model, joint: int, point: np.ndarray, mass: float) -> pin.Model:
    """A copy of ``model`` with a point mass ``mass`` [kg] at ``point`` (3,) [m] of body
    ``joint`` (what :class:`SymbolicDynamics` adds symbolically; for ``pinocchio.rnea``)."""
    out = pin.Model(model)
    if mass > 0:
        out.inertias[joint] = out.inertias[joint] + pin.Inertia(
            float(mass), np.asarray(point, float), np.zeros((3, 3))
        )
    return out
