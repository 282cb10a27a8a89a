"""Collisions in the reconstruction pipeline: the world of a run, the checks before the solve,
constraint generation after it, and the judge's entries in ``metrics.json``.

``reconstruction.reconstruct`` calls these in order: :func:`run_world` (the scene's obstacles
and, under a chosen base, the plane it stands on), :func:`feasibility_failures` (a waypoint,
start or goal inside an obstacle, a base standing in one: exit 2 naming both), then the rows
(``collision.rows``) laid out at the warm start, :func:`generate` (re-solve with the rows a
solution missed) and :func:`judge_methods` (coal, every method).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.perception.world import World, support_plane

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.collision.rows import CollisionRows, CollisionSettings
    from tacit.reconstruction.solve import Result
    from tacit.robots.registry import Robot

INSIDE = 0.0  # [m] a place deeper than this inside an obstacle is infeasible
INSIDE_SUPPORT = 0.01  # [m] a support may hold the reference point up to this far below its top


def run_world(world: World | None, robot: Robot, chosen_base: bool) -> World:
    """The run's world: the given obstacles and, under a base tacit chose, its support plane."""
    world = world or World()
    if chosen_base:
        base = robot.base
        world = world.with_obstacles([support_plane(base.translation, base.rotation[:, 2])])
    return world


def feasibility_failures(spec: TaskSpec, robot: Robot, world: World) -> list[str]:
    """One line per place inside an obstacle and per base standing in one."""
    out = []
    places = [("start", spec.start.position), ("goal", spec.goal.position)]
    for c in spec.constraints:
        if c.kind == "waypoint":
            places.append((f"{c.id} (waypoint)", c.position))
    for name, position in places:
        p = np.asarray(position, float)[None]
        for o in world:
            depth = -float(o.distance(p)[0])
            limit = INSIDE_SUPPORT if o.role == "support" else INSIDE
            if depth > limit:
                out.append(
                    f"{name} at ({', '.join(f'{v:.3f}' for v in p[0])}) m lies {depth:.3f} m "
                    f"inside obstacle '{o.id}'{_source(o)}"
                )
    base = np.asarray(robot.base.translation, float)[None]
    for o in world:
        if o.role == "support":
            continue
        depth = -float(o.distance(base)[0])
        if depth > INSIDE:
            out.append(
                f"the robot base at ({', '.join(f'{v:.3f}' for v in base[0])}) m stands "
                f"{depth:.3f} m inside obstacle '{o.id}'{_source(o)}"
            )
    return out + _stuck_links(robot, world)


STUCK_DEPTH = 0.005  # [m] a link this deep in an obstacle whatever its joint does is stuck


def _stuck_links(robot: Robot, world: World, angles: int = 24) -> list[str]:
    """The links that stand in an obstacle wherever their joints turn: the base link (not
    against the support it stands on) and the first link over its joint's whole range."""
    if robot._missing_meshes or not robot.collision_model.ngeoms:
        return []
    from tacit.reconstruction.collision.arm import arm_parts, joint_placements

    parts = [p for p in arm_parts(robot) if p.joint <= 1]
    lo, hi = robot.lower[0], robot.upper[0]
    q = np.tile(robot.q_home, (angles, 1))
    q[:, 0] = np.linspace(lo if np.isfinite(lo) else -np.pi, hi if np.isfinite(hi) else np.pi,
                          angles)  # fmt: skip
    joints = joint_placements(robot, q)
    base = robot.base.homogeneous
    stands = {o.id for o in world if o.role == "support"
              and abs(float(o.distance(base[:3, 3][None])[0])) < 0.02}  # fmt: skip
    out = []
    for part in parts:
        pose = base @ joints[:, part.joint] @ part.placement  # (A, 4, 4)
        points = np.einsum("aij,mj->ami", pose[:, :3, :3], part.hull) + pose[:, None, :3, 3]
        for o in world:
            if part.joint == 0 and o.id in stands:
                continue
            depth = -o.distance(points.reshape(-1, 3)).reshape(angles, -1).min(axis=1)
            if depth.min() > STUCK_DEPTH:
                out.append(
                    f"the robot's {part.link} stands {depth.min():.3f} m inside obstacle "
                    f"'{o.id}'{_source(o)} however its joints turn (base at "
                    f"({', '.join(f'{v:.3f}' for v in base[:3, 3])}) m)"
                )
    return out


def _source(o) -> str:
    return f" ({o.source})" if o.source and o.source not in ("cloud", "surface", "base") else ""


def generate(
    rows: CollisionRows,
    build,
    solve_from,
    result: Result,
) -> tuple[Result, dict[str, Any]]:
    """Constraint generation: while ``result`` brings an entry inside its margin without a row
    (``CollisionRows.missing``), add the rows and solve again from that solution, at most
    ``rows.settings.rounds`` times. ``build(rows) -> Problem``, ``solve_from(problem, q) ->
    Result``. Returns the last result (its solve time the sum) and what was done."""
    rounds, total = 0, result.solve_time
    build_time = 0.0
    while rounds < rows.settings.rounds:
        added = rows.missing(result.q)
        if not added:
            break
        rounds += 1
        start = time.perf_counter()
        problem = build(rows)
        build_time += time.perf_counter() - start
        nxt = solve_from(problem, result.q)
        total += nxt.solve_time
        if not nxt.success:
            break
        result = nxt
    info = {"rows": rows.count, "rounds": rounds, "rebuild_time": build_time, "held": True}
    return replace(result, solve_time=total), info


def judge_methods(
    robot: Robot,
    world: World,
    spec: TaskSpec,
    replays: dict,
    carried: tuple[str, np.ndarray] | None,
    settings: CollisionSettings,
) -> dict[str, dict]:
    """Every method's ``collisions`` entry by the coal judge (``collision.judge``)."""
    from tacit.reconstruction.collision.judge import collision_judge

    judge = collision_judge(robot, world, spec, carried)
    out = {}
    for name, replay in replays.items():
        start = time.perf_counter()
        entry = judge.judge(replay.t, replay.q)
        entry["judge_time"] = time.perf_counter() - start
        out[name] = entry
    return out


def collision_line(entry: dict | None) -> str | None:
    """What stderr says of a replay that collides, or None."""
    if not entry or not entry.get("samples"):
        return None
    w = entry["worst"]
    return (
        f"{entry['samples']} of {entry['of']} samples at {entry['rate']:g} Hz in collision, "
        f"deepest {w['link']} in {w['obstacle']} by {w['depth'] * 1000:.1f} mm "
        f"at t = {w['t']:.2f} s"
    )
