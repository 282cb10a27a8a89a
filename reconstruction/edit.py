"""A task edited and checked as ``tacit edit`` does: ``features.edit`` (the spec moved, one
constraint moved, the task retimed; validated and checked by the compile's rules) and the
feasibility checks that need no robot (``reconstruction.feasibility.conflict_failures``: a speed
limit between places too far apart for it, a heading the places leave, two attitudes that
cannot both hold), with the optimiser's aims and the judge's tolerances by default."""

from __future__ import annotations

from tacit.features.constraints.base import JudgeConfig
from tacit.features.edit import Edit, edit_spec
from tacit.features.spec import TaskSpec
from tacit.reconstruction.feasibility import conflict_failures, raise_failures
from tacit.reconstruction.problem import OptimizerOptions


def edit_task(
    spec: TaskSpec,
    edit: Edit,
    options: OptimizerOptions | None = None,
    judge: JudgeConfig | None = None,
    where: str = "edited spec",
) -> TaskSpec:
    """The edited spec, or ``InputError`` naming what conflicts (nothing is written here)."""
    edited = edit_spec(spec, edit)
    raise_failures(conflict_failures(edited, options or OptimizerOptions(), judge or JudgeConfig()),
                   where)  # fmt: skip
    return edited
