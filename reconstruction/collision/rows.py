"""The collision rows of the optimiser: the arm's spheres clear of the obstacles and of itself.

One kind of rows of its own (``CollisionRows.rows`` on the ``KnotContext``, as every constraint
kind writes its own), hard like the joint limits: at the knots it covers, for every sphere
``(c_s(q_k), r_s)`` of a part (``collision.spheres``; the base link's do not move and are left
to the feasibility check) and every obstacle ``o`` of the world,
``sd_o(c_s) - r_s >= margin`` (``clearance``, or ``contact_clearance`` for the gripper near an
approved contact's support, ``collision.exempt``), and for every pair of spheres on parts that
can collide (``collision.arm.self_pairs``) ``|c_i - c_j|^2 >= (r_i + r_j + clearance)^2``.

Signed distances: planes and spheres exactly; boxes and cylinders by their exact signed
distance made smooth by conservative bounds (``|x|`` by ``sqrt(x^2 + e^2) - e``, the inside's
max by log-sum-exp less its excess, ``min(m, 0)`` by ``m - softplus(m)``, each never above the
exact value); meshes by the largest face-plane distance of their convex hull (log-sum-exp).

Which rows: a row for every sphere at every knot is too many. :meth:`CollisionRows.select` lays
out only the (sphere, obstacle, knot) and (sphere, sphere, knot) entries within ``broad`` of
contact at a motion (the warm start), ``broad`` grown per knot by how far the sphere travels to
its neighbouring knots (a thin obstacle cannot slip between two knots unseen at that motion),
and of each part's spheres only those within ``band`` of the part's nearest one to that
obstacle at that knot (the spheres behind them cannot touch first by much). Beyond the budget
``max_rows``, the nearest; when more entries than that are inside their margin already (a warm
start deep in collision), the ``max_rows`` deepest of them.
After a solve, :meth:`CollisionRows.missing` finds the entries that the solution brings within
their margin without a row; ``reconstruction.reconstruct`` adds them and solves again from that
solution (constraint generation), at most ``rounds`` times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from tacit.reconstruction.collision.arm import joint_placements

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.perception.world import Obstacle, World
    from tacit.reconstruction.collision.arm import Part
    from tacit.reconstruction.collision.exempt import Exemptions
    from tacit.robots.registry import Robot

SMOOTH = 1e-4  # [m] e of the smooth |x|
SHARP = 400.0  # [1/m] k of the log-sum-exp and the softplus


@dataclass(frozen=True)
class CollisionSettings:
    """What ``--clearance``, ``--contact-clearance`` and ``--no-collisions`` set."""

    clearance: float = 0.01  # [m] every link from every obstacle and from the other links
    contact_clearance: float = 0.0  # [m] the gripper from an approved contact's support
    rows: bool = True  # False: no collision rows (the judge still reports)
    # [1] at most this many rows are laid out near a motion, the nearest first (a note says
    # when the budget cut; rows a solution is found missing still come): building a solver of
    # more rows costs minutes
    max_rows: int = 2000
    broad: float = 0.03  # [m] entries nearer than this at the warm start get a row
    band: float = 0.001  # [m] ... when within this of their part's nearest sphere there
    rounds: int = 3  # [1] re-solves with the rows a solution was missing
    tolerance: float = 1e-3  # [m] an entry this far inside its margin is missing


@dataclass(frozen=True)
class ArmSpheres:
    """Every moving sphere of the arm: its part, its joint, its centre in that joint's frame."""

    part: np.ndarray  # (S,) part index
    joint: np.ndarray  # (S,) joint index
    centre: np.ndarray  # (S, 3) [m] in the joint frame
    radius: np.ndarray  # (S,) [m]

    @classmethod
    def of(cls, parts: list[Part], spheres: list[np.ndarray]) -> ArmSpheres:
        rows = []
        for i, (p, s) in enumerate(zip(parts, spheres, strict=True)):
            if p.role == "base":
                continue
            centre = s[:, :3] @ p.placement[:3, :3].T + p.placement[:3, 3]
            rows += [(i, p.joint, *c, r) for c, r in zip(centre, s[:, 3], strict=True)]
        arr = np.asarray(rows, float).reshape(-1, 6)
        return cls(arr[:, 0].astype(int), arr[:, 1].astype(int), arr[:, 2:5], arr[:, 5])

    def world_centres(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        """Centres (K, S, 3) [m] in the world along ``q`` (K, nq) (Pinocchio)."""
        joints = joint_placements(robot, q)[:, self.joint]  # (K, S, 4, 4)
        local = np.einsum("ksij,sj->ksi", joints[..., :3, :3], self.centre) + joints[..., :3, 3]
        base = robot.base.homogeneous
        return local @ base[:3, :3].T + base[:3, 3]

    def base_function(self, kin) -> ca.Function:
        """``q -> (3, S)`` the centres in the base frame (CasADi, SX)."""
        return kin.joint_points(list(zip(self.joint.tolist(), self.centre, strict=True)))


@dataclass
class CollisionRows:
    """The collision rows of one problem (see the module docstring)."""

    robot: Robot
    world: World
    exemptions: Exemptions
    parts: list[Part]
    spheres: ArmSpheres
    pairs: list[tuple[int, int]]
    settings: CollisionSettings
    t: np.ndarray
    object_position: np.ndarray  # (K, 3) [m] of the motion the exemptions were judged on
    obstacle_rows: dict[tuple[int, int], set[int]] = field(default_factory=dict)  # (s, o) -> k
    self_rows: dict[tuple[int, int], set[int]] = field(default_factory=dict)  # (s1, s2) -> k
    # (entries near, entries laid out) of every layout the budget cut (CollisionSettings.max_rows)
    trimmed: list[tuple[int, int]] = field(default_factory=list)
    # (entries inside their margin, the deepest laid out) when the warm start had more entries
    # inside their margin than max_rows (:attr:`over_budget`)
    deep: tuple[int, int] | None = None

    kind = "collision"

    # ----- selection ----------------------------------------------------------------------
    def margins(self) -> np.ndarray:
        """(S, O, K) [m] the margin of every sphere from every obstacle at every knot; NaN
        where the pair is exempt."""
        s_count, k_count = len(self.spheres.radius), len(self.t)
        out = np.full((s_count, len(self.world), k_count), np.nan)
        for o, obstacle in enumerate(self.world):
            for i, part in enumerate(self.parts):
                mine = self.spheres.part == i
                if not mine.any():
                    continue
                exempt = self.exemptions.exempt(part, obstacle, self.t, self.object_position)
                margin = self.exemptions.margin(part, obstacle, self.t, self.settings.clearance,
                                                self.settings.contact_clearance)  # fmt: skip
                out[mine, o] = np.where(exempt, np.nan, margin)[None]
        return out

    def _near(
        self,
        q: np.ndarray,
        slack: np.ndarray | float,
        band: float | None = None,
        gaps: dict | None = None,
    ) -> tuple[dict, dict]:
        """Entries within ``slack`` (broadcast (S, K) or a number) [m] of their margin at ``q``;
        with ``band`` [m], of a part's spheres only those within ``band`` of its nearest to the
        obstacle at that knot (the others are behind them). ``gaps``: filled with every
        entry's gap [m] to its margin, keyed ``(0, (s, o), k)`` and ``(1, (s1, s2), k)``."""
        centres = self.spheres.world_centres(self.robot, q)  # (K, S, 3)
        radius = self.spheres.radius
        margins = self.margins()
        obstacles: dict[tuple[int, int], set[int]] = {}
        for o, obstacle in enumerate(self.world):
            d = obstacle.distance(centres.reshape(-1, 3)).reshape(len(self.t), -1).T  # (S, K)
            gap = d - radius[:, None] - margins[:, o]
            near = gap < slack
            if band is not None:  # only the spheres of a part nearest the obstacle there
                for i in np.unique(self.spheres.part):
                    mine = self.spheres.part == i
                    lowest = np.nanmin(np.where(mine[:, None], gap, np.inf), axis=0)  # (K,)
                    near[mine] &= gap[mine] <= lowest[None] + band
            for s, k in zip(*np.nonzero(near), strict=True):
                obstacles.setdefault((int(s), o), set()).add(int(k))
                if gaps is not None:
                    gaps[(0, (int(s), o), int(k))] = float(gap[s, k])
        selves: dict[tuple[int, int], set[int]] = {}
        members = {i: np.flatnonzero(self.spheres.part == i) for i in np.unique(self.spheres.part)}
        bounds = {i: _bound(centres[:, m], radius[m]) for i, m in members.items()}
        widest = float(np.max(slack))
        for i, j in self.pairs:
            si, sj = members.get(i, ()), members.get(j, ())
            if len(si) == 0 or len(sj) == 0:
                continue
            # broad phase: the knots where the two parts' bounding spheres come that near
            (ci, ri), (cj, rj) = bounds[i], bounds[j]
            apart = np.sqrt(((ci - cj) ** 2).sum(-1)) - ri - rj - self.settings.clearance
            ks = np.flatnonzero(apart < widest)
            if len(ks) == 0:
                continue
            diff = centres[ks][:, si, None, :] - centres[ks][:, None, sj, :]  # (k, a, b, 3)
            gap = np.sqrt((diff**2).sum(-1)) - radius[si][None, :, None] - radius[sj][None, None]
            gap = gap - self.settings.clearance
            slack_here = slack if np.isscalar(slack) else np.minimum(
                slack[si][:, ks].T[:, :, None], slack[sj][:, ks].T[:, None, :])  # fmt: skip
            for k, a, b in zip(*np.nonzero(gap < slack_here), strict=True):
                selves.setdefault((int(si[a]), int(sj[b])), set()).add(int(ks[k]))
                if gaps is not None:
                    gaps[(1, (int(si[a]), int(sj[b])), int(ks[k]))] = float(gap[k, a, b])
        return obstacles, selves

    def select(self, q: np.ndarray) -> None:
        """Lay out the entries within ``broad`` (plus each sphere's travel) of contact at ``q``;
        beyond ``max_rows`` of them, the nearest (a smaller share of that slack, found by
        bisection), and :attr:`trimmed` says how many were near. When more than ``max_rows``
        are inside their margin already, the ``max_rows`` deepest of them (:attr:`deep` says
        how many were inside, :attr:`over_budget`); constraint generation (:meth:`missing`)
        adds what a solution still lacks."""
        centres = self.spheres.world_centres(self.robot, q)  # (K, S, 3)
        step = np.linalg.norm(np.diff(centres, axis=0), axis=-1)  # (K-1, S)
        travel = np.maximum(np.r_[step[:1], step], np.r_[step, step[-1:]]).T  # (S, K)
        slack = self.settings.broad + travel
        self._merge(*self._budgeted(q, slack, self.settings.max_rows, deepest=True))

    def missing(self, q: np.ndarray) -> int:
        """Add the entries ``q`` brings inside their margin that have no row, and the entries
        near ``q`` within the budget left; return how many were missing."""
        obstacles, selves = self._near(q, -self.settings.tolerance)
        added = 0
        for key, ks in obstacles.items():
            added += len(ks - self.obstacle_rows.get(key, set()))
        for key, ks in selves.items():
            added += len(ks - self.self_rows.get(key, set()))
        if added:  # keep what is near the new solution too, as far as the budget goes
            self._merge(obstacles, selves)
            left = max(0, self.settings.max_rows - self.count)
            self._merge(*self._budgeted(q, self.settings.broad, left, count_new=True))
        return added

    def _budgeted(
        self,
        q: np.ndarray,
        slack: np.ndarray | float,
        budget: int,
        count_new: bool = False,
        deepest: bool = False,
    ) -> tuple[dict, dict]:
        """:meth:`_near` at ``slack``, or at the largest share of it whose entries (``count_new``:
        those without a row yet) fit in ``budget``; entries already within their margin always
        come, unless more of them than ``budget`` and ``deepest``: then the ``budget`` deepest
        (:attr:`deep`). Records the entries near at the whole slack in :attr:`trimmed` when
        cut."""
        band = self.settings.band

        def size(found: tuple[dict, dict]) -> int:
            rows = (self.obstacle_rows, self.self_rows)
            return sum(
                len(ks - (rows[i].get(key, set()) if count_new else set()))
                for i, entries in enumerate(found)
                for key, ks in entries.items()
            )

        found = self._near(q, slack, band)
        near = size(found)
        if near <= budget:
            return found
        gaps: dict = {}
        lo, best = 0.0, self._near(q, 0.0, band, gaps)
        if size(best) > budget:  # more entries already inside their margin than the budget
            inside = size(best)
            if deepest:
                best = self._deepest(gaps, budget, count_new)
                self.deep = (inside, size(best))
            self.trimmed.append((near, size(best)))
            return best
        hi = 1.0
        for _ in range(8):  # the share of the slack, to 0.4 %
            mid = 0.5 * (lo + hi)
            trial = self._near(q, slack * mid, band)
            if size(trial) <= budget:
                lo, best = mid, trial
            else:
                hi = mid
        self.trimmed.append((near, size(best)))
        return best

    def _deepest(self, gaps: dict, budget: int, count_new: bool) -> tuple[dict, dict]:
        """The ``budget`` entries of ``gaps`` (:meth:`_near`'s) deepest inside their margin,
        the most negative gap first (``count_new``: of those without a row yet)."""
        rows = (self.obstacle_rows, self.self_rows)
        ranked = sorted(
            (gap, entry)
            for entry, gap in gaps.items()
            if not (count_new and entry[2] in rows[entry[0]].get(entry[1], ()))
        )
        found: tuple[dict, dict] = ({}, {})
        for _, (kind, key, k) in ranked[:budget]:
            found[kind].setdefault(key, set()).add(k)
        return found

    def _merge(self, obstacles: dict, selves: dict) -> None:
        for key, ks in obstacles.items():
            self.obstacle_rows.setdefault(key, set()).update(ks)
        for key, ks in selves.items():
            self.self_rows.setdefault(key, set()).update(ks)

    @property
    def over_budget(self) -> bool:
        """More entries than ``max_rows`` inside their margin at the warm start: the motion is
        deep in collision there, and only the deepest ``max_rows`` of them were laid out."""
        return self.deep is not None

    @property
    def count(self) -> int:
        return sum(map(len, self.obstacle_rows.values())) + sum(map(len, self.self_rows.values()))

    def signature(self) -> tuple:
        """What fixes the rows' structure (the entries laid out)."""
        return (
            tuple(sorted((k, tuple(sorted(v))) for k, v in self.obstacle_rows.items())),
            tuple(sorted((k, tuple(sorted(v))) for k, v in self.self_rows.items())),
            len(self.spheres.radius),
        )

    # ----- the rows ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext, q: ca.MX, base_position: ca.MX, base_rotation: ca.MX) -> None:
        """Write the rows into ``ctx``: ``q`` (nq, K) the joint knots, the base placement."""
        if not self.count:
            return
        # every joint frame a sphere needs, once per knot that has rows: the spheres on one
        # link at one knot share its chain (the graph, and the derivatives built from it, stay
        # proportional to the knots, not to the rows)
        used = {s for s, _ in self.obstacle_rows} | {s for pair in self.self_rows for s in pair}
        joints = sorted({int(self.spheres.joint[s]) for s in used})
        knots_used = sorted(set().union(*self.obstacle_rows.values(), *self.self_rows.values()))
        frames_of = self.robot.kinematics.joint_frames(joints).map(len(knots_used))
        frames = frames_of(q[:, knots_used])  # (12, J n): knot-major blocks of J columns
        knot_at = {k: i for i, k in enumerate(knots_used)}
        joint_at = {j: i for i, j in enumerate(joints)}

        def centres(s: int, knots: list[int]) -> ca.MX:
            """Sphere ``s``'s world centres (3, n) at ``knots``."""
            j = joint_at[int(self.spheres.joint[s])]
            f = frames[:, [knot_at[k] * len(joints) + j for k in knots]]
            c = self.spheres.centre[s]
            base = c[0] * f[0:3, :] + c[1] * f[3:6, :] + c[2] * f[6:9, :] + f[9:12, :]
            return ca.mtimes(base_rotation, base) + ca.repmat(base_position, 1, len(knots))

        margins = self.margins()
        radius = self.spheres.radius
        for (s, o), ks in sorted(self.obstacle_rows.items()):
            knots = sorted(ks)
            d = signed_distance(self.world.obstacles[o], centres(s, knots)) - radius[s]
            margin = np.nan_to_num(margins[s, o, knots], nan=-np.inf)
            ctx.between(d, margin, np.inf)
        for (a, b), ks in sorted(self.self_rows.items()):
            knots = sorted(ks)
            diff = centres(a, knots) - centres(b, knots)
            reach = radius[a] + radius[b] + self.settings.clearance
            ctx.between(ca.sum1(diff**2), reach**2, np.inf)


# ----- smooth conservative signed distances --------------------------------------------------
def _abs(x):
    return ca.sqrt(x**2 + SMOOTH**2) - SMOOTH


def _rounded(qs: list) -> ca.MX:
    """Signed distance from the per-axis excesses ``qs`` (each (1, n)) of a box-like shape."""
    outside = ca.sqrt(sum(ca.fmax(qi, 0.0) ** 2 for qi in qs) + SMOOTH**2) - SMOOTH
    m = _lse(ca.vertcat(*qs))
    z = SHARP * m
    softplus = (ca.fmax(z, 0.0) + ca.log(1 + ca.exp(-ca.fabs(z)))) / SHARP  # >= max(m, 0)
    return outside + m - softplus  # the inside term: <= min(m, 0)


def _lse(values: ca.MX) -> ca.MX:
    """Column-wise log-sum-exp less its largest excess (1, n): never above the column's max.
    Shifted by the max for range (the value, and so its derivative, does not depend on it)."""
    top = values[0, :]
    for i in range(1, values.shape[0]):
        top = ca.fmax(top, values[i, :])
    shifted = values - ca.repmat(top, values.shape[0], 1)
    spread = ca.log(ca.sum1(ca.exp(SHARP * shifted))) / SHARP
    return top + spread - math.log(values.shape[0]) / SHARP


def signed_distance(obstacle: Obstacle, centre: ca.MX) -> ca.MX:
    """A smooth lower bound (1, n) of the signed distance of the points ``centre`` (3, n)."""
    n = centre.shape[1]
    if obstacle.shape == "plane":
        normal = ca.DM(np.asarray(obstacle.normal, float)).T
        return ca.mtimes(normal, centre) - float(np.dot(obstacle.normal, obstacle.point))
    rot, trans = obstacle.pose[:3, :3], obstacle.pose[:3, 3]
    x = ca.mtimes(ca.DM(rot.T), centre - ca.repmat(ca.DM(trans), 1, n))
    if obstacle.shape == "sphere":
        return ca.sqrt(ca.sum1(x**2) + SMOOTH**2) - SMOOTH - obstacle.radius
    if obstacle.shape == "box":
        half = 0.5 * np.asarray(obstacle.size, float)
        return _rounded([_abs(x[i, :]) - half[i] for i in range(3)])
    if obstacle.shape == "cylinder":
        radial = ca.sqrt(x[0, :] ** 2 + x[1, :] ** 2 + SMOOTH**2) - SMOOTH - obstacle.radius
        return _rounded([radial, _abs(x[2, :]) - 0.5 * obstacle.length])
    planes = obstacle.hull_planes()
    values = ca.mtimes(ca.DM(planes[:, :3]), x) + ca.repmat(ca.DM(planes[:, 3]), 1, n)
    return _lse(values)


def collision_rows(
    robot: Robot,
    world: World,
    exemptions: Exemptions,
    settings: CollisionSettings,
    t: np.ndarray,
    q: np.ndarray,
    carried: tuple[str, np.ndarray] | None = None,
) -> CollisionRows:
    """The collision rows of ``robot`` in ``world`` laid out at the motion ``q`` (K, nq) at
    the knots ``t`` (the warm start)."""
    from tacit.reconstruction.collision.arm import arm_parts, self_pairs
    from tacit.reconstruction.collision.spheres import part_spheres

    parts = arm_parts(robot, carried)
    spheres = ArmSpheres.of(parts, part_spheres(parts))
    rows = CollisionRows(
        robot, world, exemptions, parts, spheres, self_pairs(robot, parts), settings,
        np.asarray(t, float), robot.object_placements(q)[:, :3, 3],
    )  # fmt: skip
    rows.select(q)
    return rows


def _bound(centres: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A sphere about a part's spheres at every knot: centres (K, 3) and radii (K,), from the
    spheres' centres (K, S, 3) and radii (S,)."""
    middle = centres.mean(axis=1)
    reach = np.sqrt(((centres - middle[:, None]) ** 2).sum(-1)) + radius[None]
    return middle, reach.max(axis=1)
