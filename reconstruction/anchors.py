"""The spec's start and goal as anchors (``features.constraints.anchor``): the rows the problem
writes for them and the demands the feasibility checks and the base search read off them."""

from __future__ import annotations

from typing import TYPE_CHECKING

from tacit.features.constraints.anchor import Anchor

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec


def anchors_of(spec: TaskSpec) -> tuple[Anchor, Anchor]:
    """The spec's start and goal as anchors."""
    return (
        Anchor("start", spec.start.position, spec.start.orientation),
        Anchor("goal", spec.goal.position, spec.goal.orientation),
    )
