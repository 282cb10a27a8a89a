"""Step 3 of ``--base auto``, the NLP side: the base placement's CasADi symbols and rows."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin

from tacit.reconstruction.placement.plan import AUTO, BasePlan, base_pose

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.robots.registry import Robot


class BaseVariables:
    """The base placement in the NLP: ``position`` (3, 1) and ``rotation`` (3, 3) symbols for the
    kinematics, and for a chosen base its decision variables ``symbol`` (4: x, y, z [m], yaw
    [rad]) with bounds ``lb``/``ub`` and start ``guess``.

    A fixed base (``plan`` None) is two parameters holding ``robot.base``; a chosen one is
    upright (``R = Rz(yaw)``), and :meth:`attach` adds its rows: the object within
    ``plan.limit`` of the shoulder at every knot, the base axis ``plan.clearance`` from every
    point of ``plan.clear_points``, and the base on the support plane."""

    def __init__(self, robot: Robot, plan: BasePlan | None):
        self.robot, self.plan = robot, plan
        if plan is None:
            self.symbol = ca.MX(0, 1)
            self.position = ca.MX.sym("base_p", 3)
            self.rotation = ca.MX.sym("base_R", 3, 3)
            self.lb = self.ub = self.guess = np.zeros(0)
            return
        self.symbol = ca.MX.sym("base", 4)
        x, y, z, yaw = (self.symbol[i] for i in range(4))
        c, s = ca.cos(yaw), ca.sin(yaw)
        self.position = ca.vertcat(x, y, z)
        self.rotation = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        g = plan.guess
        span = plan.reach.radius
        z_lo, z_hi = (-np.inf, np.inf) if plan.support is not None else (plan.z_min, plan.z_max)
        self.lb = np.array([g[0] - span, g[1] - span, z_lo, g[3] - math.pi])
        self.ub = np.array([g[0] + span, g[1] + span, z_hi, g[3] + math.pi])
        if not plan.optimise_yaw:  # the search's yaw (joint 1 turns the arm about it anyway)
            self.lb[3] = self.ub[3] = g[3]
        self.guess = np.clip(g.astype(float), self.lb, self.ub)

    @property
    def size(self) -> int:
        return int(self.symbol.numel())

    def signature(self) -> tuple:
        if self.plan is None:
            return ("base", "fixed")
        return ("base", AUTO, len(self.plan.clear_points), self.plan.support is not None)

    def attach(self, ctx: KnotContext, position: ca.MX) -> None:
        """Parameters (a fixed base) or rows (a chosen one) on the knot context; ``position``
        (3, K): the object's positions at the knots."""
        if self.plan is None:
            ctx.adopt_param(self.position, self.robot.base.translation)
            ctx.adopt_param(self.rotation, self.robot.base.rotation)
            return
        plan = self.plan
        k_count = position.shape[1]
        shoulder = self.position + ca.mtimes(self.rotation, ca.DM(plan.reach.shoulder))
        d = position - ca.repmat(shoulder, 1, k_count)
        limit = ctx.global_param("base.reach_limit", plan.limit)
        ctx.leq(ca.sum1(d**2) / limit**2 - 1.0)  # relative: well scaled for IPOPT
        points = ctx.global_param("base.clear_points", plan.clear_points.T)  # (2, M)
        clearance = ctx.global_param("base.clearance", plan.clearance)
        gap = points - ca.repmat(self.position[:2], 1, points.shape[1])
        ctx.leq(1.0 - ca.sum1(gap**2) / clearance**2)
        if plan.support is not None:
            normal = ctx.global_param("base.support_normal", plan.support.normal)
            point = ctx.global_param("base.support_point", plan.support.point)
            ctx.between(ca.dot(normal, self.position - point), 0.0, 0.0)

    def pose(self, x: np.ndarray) -> pin.SE3:
        """base2world of a solution ``x`` (the decision vector; its last ``size`` entries)."""
        if self.plan is None:
            return pin.SE3(self.robot.base)
        v = np.asarray(x, float).reshape(-1)[-4:]
        return base_pose(*v)
