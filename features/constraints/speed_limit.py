"""``speed_limit``: the object's speed stays below ``max_speed`` over the interval.

Made from an approved ``speed_below`` feature: ``max_speed`` is its threshold (not the largest
speed seen), so the demonstration itself satisfies the limit. Overlapping limits merge and keep
the larger limit. After merging, a limit below an overlapping constant speed contradicts it.

Judge: ``speed_limit_excess`` [m/s], the largest speed over the interval minus ``max_speed``
(0 below it), within ``speed_tolerance`` (5 %) of ``max_speed``; ``peak_speed`` [m/s] beside it.
Rows: the same speed (the judge's finite differences at the same knots) below ``speed_margin``
(90 %) of ``max_speed``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.features.constraints.base import (
    CompileConfig,
    CompileContext,
    Constraint,
    Contradiction,
    Draft,
    Drawing,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Pace,
    SpeedLine,
    Verdict,
    largest,
    overlap,
    rounded,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove


@dataclass(frozen=True, kw_only=True)
class SpeedLimit(Constraint):
    """Move no faster than ``max_speed`` [m/s] over the interval."""

    kind: ClassVar[str] = "speed_limit"
    feature: ClassVar[str] = "speed_below"
    ORDER: ClassVar[int] = 30
    COLOR: ClassVar[tuple[float, float, float]] = (0.20, 0.75, 0.25)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["max_speed"],
        "properties": {"max_speed": {"$ref": "#/$defs/positive"}},
    }

    max_speed: float  # [m/s]

    # ----- compile --------------------------------------------------------------------------
    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {}  # a speed is the same anywhere; a limit is not a rate: unchanged by a retime

    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {"max_speed": rounded(feature["threshold"])}

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {"max_speed": largest(group, "max_speed")}

    @classmethod
    def relate(cls, drafts: list[Draft], config: CompileConfig) -> Contradiction | None:
        for limit in (d for d in drafts if d.kind == cls.kind):
            for steady in (d for d in drafts if d.kind == "constant_speed"):
                if (
                    overlap(limit, steady) >= config.min_overlap
                    and limit.fields["max_speed"] < steady.fields["speed"]
                ):
                    return Contradiction(
                        limit,
                        steady,
                        f"a speed limit of {limit.fields['max_speed']:g} m/s is below the "
                        f"constant speed {steady.fields['speed']:g} m/s in the same interval",
                    )
        return None

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        index = ctx.knots(self)
        band = 1.0 + ctx.judge.speed_tolerance  # the judge holds up to band * max_speed
        aim = ctx.aim("aim", ctx.aims.speed_margin / band)
        limit = ctx.param("max_speed", self.max_speed) * ctx.param("band", band)
        v = ctx.velocity(index)
        ctx.leq(ca.sum1(v**2) - (aim * limit + ctx.slack()) ** 2)

    def demands(self, config: JudgeConfig) -> tuple:
        top = self.max_speed * (1.0 + config.speed_tolerance)
        return (Pace(self.t_start, self.t_end, max_speed=top),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        peak = float(motion.speed[inside].max())
        excess = max(peak - self.max_speed, 0.0)
        tolerance = config.speed_tolerance * self.max_speed
        return Verdict(
            (Measure("speed_limit_excess", "speed excess", excess, tolerance, "m/s"),),
            {"peak_speed": peak},
        )

    # ----- drawing --------------------------------------------------------------------------
    def drawing(self) -> Drawing:
        base = super().drawing()
        return Drawing(
            base.id,
            base.label,
            base.color,
            base.t_start,
            base.t_end,
            speed_lines=(SpeedLine(self.max_speed, "limit"),),
        )
