"""The collision stage of ``reconstruction.reconstruct``: the run's world checked before the
solve, the rows laid out at the warm start, and the judge's entries in metrics.json."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tacit.core.errors import InputError
from tacit.reconstruction.collision.pipeline import (
    feasibility_failures,
    judge_methods,
    run_world,
)

if TYPE_CHECKING:
    from tacit.reconstruction.problem import OptimizerOptions
    from tacit.reconstruction.reconstruct import Reconstruction, ReconstructionConfig


@dataclass(frozen=True)
class WarmKnots:
    """The knots a warm start is laid on, before the problem is built (its rows depend on the
    warm start: the collision rows are laid out there)."""

    t: np.ndarray
    options: OptimizerOptions

    @property
    def knots(self) -> int:
        return len(self.t)


def checked_world(spec, robot, world, chosen_base: bool):
    """The run's obstacles, refused (``InputError``) when a place or the base is inside one."""
    world = run_world(world, robot, chosen_base)
    failures = feasibility_failures(spec, robot, world)
    if failures:
        more = f" (and {len(failures) - 1} more)" if len(failures) > 1 else ""
        raise InputError(failures[0] + more, "--scene")
    return world


def laid_out_rows(spec, robot, world, t, q_init, config: ReconstructionConfig, notes=None):
    """The collision rows laid out at the warm start, or None (``--no-collisions`` or an arm
    without collision meshes). More entries near the warm start than
    ``CollisionSettings.max_rows``: the nearest; more inside their margin there already: the
    deepest ``max_rows`` of them (constraint generation adds what the solution still lacks).
    A line in ``notes`` says when the budget decided."""
    if not config.collisions.rows or robot._missing_meshes or not robot.collision_model.ngeoms:
        return None
    from tacit.reconstruction.collision.exempt import Exemptions
    from tacit.reconstruction.collision.rows import collision_rows

    exemptions = Exemptions.of(spec, world, robot.base.translation)
    rows = collision_rows(robot, world, exemptions, config.collisions, t, q_init, config.carried)
    limit = config.collisions.max_rows
    if notes is None:
        return rows
    if rows.over_budget:  # the warm start deep in collision: every row would cost minutes
        inside, kept = rows.deep
        notes.append(
            f"note: {inside} collision entries are inside their margin at the warm start, over "
            f"the budget of {limit} rows: the {kept} deepest laid out (more are added where "
            "the solution still collides; the judge checks every sample)"
        )
    elif rows.trimmed:
        near, kept = rows.trimmed[0]
        notes.append(
            f"note: {near} collision entries near the warm start exceed the budget of "
            f"{limit} rows: the {kept} nearest laid out (more are added where the solution "
            "comes too close; the judge checks every sample)"
        )
    return rows


def collision_metrics(metrics: dict, run: Reconstruction, generation: dict | None) -> None:
    """The judge's ``collisions`` entry per method, the world and the rows' figures."""
    config = run.config
    world = run.world
    metrics["world"] = {
        "obstacles": world.to_list() if world is not None else [],
        "clearance": config.collisions.clearance,
        "contact_clearance": config.collisions.contact_clearance,
        "rows": config.collisions.rows,
        "object": None if config.carried is None else {
            "shape": config.carried[0], "size": [float(v) for v in config.carried[1]]},
    }  # fmt: skip
    if generation is not None:
        metrics["optimized"]["collision_rows"] = generation
    if not config.judge_collisions or run.robot._missing_meshes:
        return
    entries = judge_methods(
        run.robot, world, run.spec, run.replays(), config.carried, config.collisions
    )
    for name, entry in entries.items():
        metrics[name]["collisions"] = entry
