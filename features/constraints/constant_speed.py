"""``constant_speed``: the object's speed stays within a relative band around ``speed``.

Made from an approved ``constant_speed`` feature (its ``speed``; its ``tolerance``, else the
file's detector setting). Overlapping constant speeds that differ by more than the larger
tolerance contradict; others merge (length-weighted speed, the larger tolerance).

Judge: ``constant_speed_error`` [1], the largest ``|speed - speed_ref| / speed_ref`` over the
interval, within ``tolerance`` (the judge's 15 % when the spec gives none). Rows: the same speed
(the judge's finite differences at the same knots) inside ``speed_ref (1 +- aim tolerance)``,
aimed at ``margin`` of the tighter of the tolerance and the optimiser's own band (5 %); the
lower bound is squared (``v^2 >= v_lo^2``): a constant Hessian, far fewer IPOPT iterations than
the square root's on long intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.features.constraints.base import (
    CompileConfig,
    CompileContext,
    Constraint,
    Draft,
    Drawing,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Pace,
    SpeedLine,
    Verdict,
    largest,
    rounded,
    weighted_mean,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove


@dataclass(frozen=True, kw_only=True)
class ConstantSpeed(Constraint):
    """Keep the speed within ``tolerance`` (relative) of ``speed`` [m/s]."""

    kind: ClassVar[str] = "constant_speed"
    feature: ClassVar[str] = "constant_speed"
    ORDER: ClassVar[int] = 40
    COLOR: ClassVar[tuple[float, float, float]] = (0.60, 0.30, 0.85)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["speed"],
        "properties": {
            "speed": {"$ref": "#/$defs/nonnegative"},
            "tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }

    speed: float  # [m/s]
    tolerance: float | None = None  # [1] relative band around speed

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {}

    def retime_fields(self, scale: float) -> dict[str, Any]:
        return {"speed": self.speed / scale}

    def band(self, config: JudgeConfig) -> float:
        """The relative band [1] that decides held: ``tolerance``, else the judge's default."""
        return config.constant_speed_tolerance if self.tolerance is None else self.tolerance

    # ----- compile --------------------------------------------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        tol = ctx.tolerance(feature, "constant_speed")
        return {"speed": rounded(feature["speed"]), "tolerance": rounded(tol)}

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        rel = abs(a["speed"] - b["speed"]) / max(a["speed"], b["speed"], 1e-12)
        if rel > max(a["tolerance"], b["tolerance"]):
            return (
                f"constant speeds {a['speed']:g} and {b['speed']:g} m/s differ by "
                f"{100 * rel:.0f} %, more than the tolerance"
            )
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {"speed": weighted_mean(group, "speed"), "tolerance": largest(group, "tolerance")}

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        index = ctx.knots(self)
        tol = self.band(ctx.judge)
        aimed = ctx.aims.margin * min(tol, ctx.aims.constant_speed_tolerance)
        aim = ctx.aim("aim", aimed / tol if tol > 0 else 0.0)
        speed = ctx.param("speed", self.speed)
        band = aim * ctx.param("tolerance", tol) * speed
        # the lower bound is squared: keep v_lo - s >= 0 so that it has one branch
        slack = ctx.slack(upper=self.speed * (1.0 - aimed))
        v2 = ca.sum1(ctx.velocity(index) ** 2)
        ctx.leq(v2 - (speed + band + slack) ** 2)
        ctx.leq((speed - band - slack) ** 2 - v2)

    def slack_scale(self, config: JudgeConfig) -> float:
        """The slack is a speed [m/s]: the band is ``band * speed``."""
        return self.band(config) * self.speed

    def demands(self, config: JudgeConfig) -> tuple:
        band = self.band(config)
        return (Pace(self.t_start, self.t_end, self.speed * (1 - band), self.speed * (1 + band)),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        speed = motion.speed[inside]
        error = float((np.abs(speed - self.speed) / max(self.speed, 1e-9)).max())
        return Verdict(
            (
                Measure(
                    "constant_speed_error", "relative speed error", error, self.band(config), "1"
                ),
            ),
            {"mean_speed": float(speed.mean())},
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
            speed_lines=(SpeedLine(self.speed, "target"),),
        )
