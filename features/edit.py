"""The task moved and retimed (``tacit edit``): a spec, and the demonstration with it.

Three edits, applied in this order:

1. ``--move ID dx,dy,dz``: one constraint shifted by ``(dx, dy, dz)`` [m] with the path that
   belongs to it (a surface contact's plane *and* its in-plane path);
2. ``--transform x,y,z,qx,qy,qz,qw``: the whole task moved rigidly ("the table moved"): every
   position, plane, direction and orientation of every constraint, and the start and the goal.
   Gravity does not move with the task, so a rotation that is not a turn about z is refused
   unless ``tilt`` is given ("upright", an axis held to the vertical and support surfaces are
   about gravity);
3. ``--time-scale S``: the duration and every time x S, every rate (a constant speed, an
   angular velocity, a shaking frequency) / S; limits, tolerances and positions unchanged.

What changes in a constraint is its kind's business (``Constraint.moved_fields``,
``Constraint.retime_fields``), not a list of kinds here. The edited spec is validated against the
spec schema and checked by the compile's rules between kinds (``Constraint.relate``: a constant
speed above a speed limit over the same interval); ``reconstruction.edit.edit_task`` adds the
feasibility checks that need no robot (a stage above this one), and is what ``tacit edit`` runs.

The demonstration is edited alike, so that the clone and the optimiser's reference follow the
task: moved rigidly, or retimed about its first sample; a ``--move`` shifts the samples inside
the constraint's interval by the full offset and blends it in and out over
:data:`MOVE_BLEND` on either side with a minimum-jerk ramp, so the demo has no jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from tacit.core.errors import InputError
from tacit.features.moves import RigidMove
from tacit.features.spec import SpecPose, TaskSpec

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory

MOVE_BLEND = 0.5  # [s] the demo's offset ramps in and out over this on either side of a move


@dataclass(frozen=True)
class Edit:
    """What to do: ``moves`` ((id, (dx, dy, dz) [m]), ...), ``transform`` (a rigid move of the
    world or None), ``tilt`` (allow a transform that turns z), ``time_scale`` [1] (None: 1)."""

    moves: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    transform: RigidMove | None = None
    tilt: bool = False
    time_scale: float | None = None

    def check(self, spec: TaskSpec) -> None:
        """``InputError`` naming the flag for an edit that cannot apply to ``spec``."""
        ids = [c.id for c in spec.constraints]
        for cid, delta in self.moves:
            if cid not in ids:
                raise InputError(
                    f"no constraint '{cid}' in the spec; its ids: {', '.join(ids) or 'none'}",
                    "--move",
                )
            if not all(math.isfinite(v) for v in delta):
                raise InputError(f"expected a finite offset, got {delta}", "--move")
        if self.transform is not None and not self.tilt and not self.transform.keeps_vertical:
            z = self.transform.rotation[:, 2]
            tilt = math.degrees(math.acos(float(np.clip(z[2], -1.0, 1.0))))
            raise InputError(
                f"the rotation tilts the vertical by {tilt:.3g} deg: gravity does not move with "
                "the task (upright, support surfaces); give a turn about z, or --tilt to tilt "
                "the task anyway",
                "--transform",
            )
        s = self.time_scale
        if s is not None and not (math.isfinite(s) and s > 0):
            raise InputError(f"expected a positive time scale, got {s!r}", "--time-scale")


def _pose(pose: SpecPose, move: RigidMove) -> SpecPose:
    return SpecPose(move.point(pose.position), move.orientation(pose.orientation))


def edit_spec(spec: TaskSpec, edit: Edit) -> TaskSpec:
    """The spec with ``edit`` applied (see the module docstring); validated and checked."""
    edit.check(spec)
    shifts = dict(edit.moves)
    constraints = [
        c.moved(RigidMove.shift(shifts[c.id])) if c.id in shifts else c for c in spec.constraints
    ]
    start, goal, duration = spec.start, spec.goal, spec.duration
    if edit.transform is not None:
        constraints = [c.moved(edit.transform) for c in constraints]
        start, goal = _pose(start, edit.transform), _pose(goal, edit.transform)
    if edit.time_scale is not None:
        constraints = [c.retimed(edit.time_scale) for c in constraints]
        duration = duration * edit.time_scale
    edited = replace(spec, duration=duration, start=start, goal=goal, constraints=constraints)
    check_spec(edited)
    return edited


def check_spec(spec: TaskSpec, where: str = "edited spec") -> None:
    """Validate ``spec`` against the schema and check it by the compile's rules between kinds
    (``Constraint.relate``); ``InputError`` naming both constraints of a conflict."""
    from tacit.features.constraints.base import CompileConfig, Draft
    from tacit.features.schemas import validate_spec

    doc = spec.to_dict()
    validate_spec(doc, where)
    drafts = []
    common = ("id", "kind", "t_start", "t_end", "source")
    for i, c in enumerate(doc["constraints"]):
        fields = {k: v for k, v in c.items() if k not in common}
        drafts.append(Draft(c["kind"], c["t_start"], c["t_end"], [c["id"]], [i], fields))
    config = CompileConfig()
    for cls in {type(c) for c in spec.constraints}:
        found = cls.relate([replace(d, fields=dict(d.fields)) for d in drafts], config)
        if found is not None:
            a, b = found.a, found.b
            raise InputError(
                f"constraints {a.source[0]} ({a.kind}, {a.t_start:g}-{a.t_end:g} s) and "
                f"{b.source[0]} ({b.kind}, {b.t_start:g}-{b.t_end:g} s) conflict: {found.why}",
                f"{where}: $.constraints[{a.index[0]}], $.constraints[{b.index[0]}]",
            )


# ----- the demonstration --------------------------------------------------------------------
def _ramp(t: np.ndarray, t_start: float, t_end: float, blend: float) -> np.ndarray:
    """(N,) in [0, 1]: 1 inside ``[t_start, t_end]``, a minimum-jerk ramp over ``blend`` [s]
    either side, 0 further away."""
    before = np.clip((t - (t_start - blend)) / blend, 0.0, 1.0)
    after = np.clip(((t_end + blend) - t) / blend, 0.0, 1.0)
    s = np.minimum(before, after)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def edit_demo(demo: Trajectory, spec: TaskSpec, edit: Edit) -> Trajectory:
    """The demonstration edited as :func:`edit_spec` edits ``spec`` (the spec *before* the
    edit: its intervals are in the demo's spec time, seconds from its first sample)."""
    t0 = float(demo.t[0])
    position, quat = demo.position.copy(), demo.quat.copy()
    for cid, delta in edit.moves:
        c = spec.by_id(cid)
        weight = _ramp(demo.t - t0, c.t_start, c.t_end, MOVE_BLEND)
        position += weight[:, None] * np.asarray(delta, float)
    if edit.transform is not None:
        position = edit.transform.points(position)
        quat = edit.transform.orientations(quat)
    t = demo.t
    if edit.time_scale is not None:
        t = t0 + (demo.t - t0) * edit.time_scale
    return replace(demo, t=t, position=position, quat=quat)
