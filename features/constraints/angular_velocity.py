"""``angular_velocity``: the object turns about ``axis`` at ``rate`` over the interval.

Made from an approved ``constant_angular_velocity`` feature (its ``axis`` and ``rate``; its
tolerances, else the file's detector settings). Overlapping angular velocities whose axes or
rates differ by more than the larger tolerance contradict (two rates of 0 agree; an axis is
compared only when both rates are non-zero); others merge (length-weighted mean angular
velocity vector, the larger tolerances).

Judge, on the world angular velocity ``w`` (central rotation-log differences): ``rate_error``
[1], the largest ``|w . axis - rate| / |rate|``, within ``rate_tolerance`` (20 %), and
``axis_error`` [rad], the largest angle between ``w`` and the signed axis ``sign(rate) axis``
over the samples that turn (``|w| >= w_rest``; none turning: 0), within ``axis_tolerance``
(15 deg). Rows, at every knot of the interval with the judge's angular velocities: the rate
band ``|w . a - |rate|| <= aim rate_tolerance |rate|`` (squared, one row) and the axis cone
``|w x a|^2 <= tan^2(aim axis_tolerance) (w . a)^2``, single-branched because the band keeps
``w . a > 0``; at ``aim = 1`` they are the judge's conditions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.features.constraints.base import (
    CompileConfig,
    CompileContext,
    Constraint,
    Draft,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Turn,
    Vec3,
    Verdict,
    angle,
    largest,
    rounded,
    unit,
    weights,
)

if TYPE_CHECKING:
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove

_SECTION = "constant_angular_velocity"  # the detector settings the tolerances default to


@dataclass(frozen=True, kw_only=True)
class AngularVelocity(Constraint):
    """Turn at ``rate`` [rad/s] about ``axis`` (unit, world frame)."""

    kind: ClassVar[str] = "angular_velocity"
    feature: ClassVar[str] = "constant_angular_velocity"
    ORDER: ClassVar[int] = 70
    COLOR: ClassVar[tuple[float, float, float]] = (0.95, 0.45, 0.70)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["axis", "rate"],
        "properties": {
            "axis": {"$ref": "#/$defs/vector3"},
            "rate": {"type": "number"},
            "axis_tolerance": {"$ref": "#/$defs/nonnegative"},
            "rate_tolerance": {"$ref": "#/$defs/nonnegative"},
        },
    }

    axis: Vec3  # unit, world frame
    rate: float  # [rad/s]
    axis_tolerance: float | None = None  # [rad]
    rate_tolerance: float | None = None  # [1] relative

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {"axis": move.vector(self.axis)}

    def retime_fields(self, scale: float) -> dict[str, Any]:
        return {"rate": self.rate / scale}

    def tolerances(self, config: JudgeConfig) -> tuple[float, float]:
        """``(axis_tolerance [rad], rate_tolerance [1])``, the judge's defaults where absent."""
        axis_tol = config.axis_tolerance if self.axis_tolerance is None else self.axis_tolerance
        rate_tol = config.rate_tolerance if self.rate_tolerance is None else self.rate_tolerance
        return axis_tol, rate_tol

    def signed_axis(self) -> np.ndarray:
        """``sign(rate) axis`` (3,): the direction of the angular velocity vector."""
        return np.asarray(self.axis) * (-1.0 if self.rate < 0 else 1.0)

    # ----- compile --------------------------------------------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        return {
            "axis": unit(feature["axis"]),
            "rate": rounded(feature["rate"]),
            "axis_tolerance": rounded(ctx.tolerance(feature, _SECTION, "axis_tolerance")),
            "rate_tolerance": rounded(ctx.tolerance(feature, _SECTION, "rate_tolerance")),
        }

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        ra, rb = abs(a["rate"]), abs(b["rate"])
        if ra > 0 and rb > 0:
            wa = np.multiply(a["axis"], a["rate"])
            wb = np.multiply(b["axis"], b["rate"])
            between = angle(wa, wb)
            if between > max(a["axis_tolerance"], b["axis_tolerance"]):
                return f"rotation axes differ by {math.degrees(between):.1f} deg"
        rel = abs(ra - rb) / max(ra, rb) if max(ra, rb) > 0 else 0.0
        if rel > max(a["rate_tolerance"], b["rate_tolerance"]):
            return (
                f"rotation rates {a['rate']:g} and {b['rate']:g} rad/s differ by {100 * rel:.0f} %"
            )
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        fs = [d.fields for d in group]
        omega = np.einsum(
            "i,ij->j", weights(group), [np.multiply(f["axis"], f["rate"]) for f in fs]
        )
        sign = 1.0 if np.sum([f["rate"] for f in fs]) >= 0 else -1.0
        norm = float(np.linalg.norm(omega))
        axis = unit(sign * omega) if norm > 1e-12 else list(fs[0]["axis"])  # no turn: any axis
        return {
            "axis": axis,
            "rate": rounded(sign * norm),
            "axis_tolerance": largest(group, "axis_tolerance"),
            "rate_tolerance": largest(group, "rate_tolerance"),
        }

    # ----- optimiser ------------------------------------------------------------------------
    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        index = ctx.knots(self)
        axis_tol, rate_tol = self.tolerances(ctx.judge)
        aim = ctx.aim("aim", ctx.aims.margin)
        slack = ctx.slack()
        a = ctx.param("axis", self.signed_axis())
        rate = ctx.param("rate", abs(self.rate))
        w = ctx.angular_velocity(index)  # (3, n)
        along = ca.mtimes(a.T, w)  # (1, n)
        band = aim * ctx.param("rate_tolerance", rate_tol) * rate + slack
        ctx.leq((along - rate) ** 2 - band**2)  # |w . a - |rate|| <= band, one smooth row
        across = w - ca.mtimes(a, along)
        cone = ca.tan(aim * ctx.param("axis_tolerance", axis_tol))
        ctx.leq(ca.sum1(across**2) - (cone * along + slack) ** 2)

    def slack_scale(self, config: JudgeConfig) -> float:
        """The slack is an angular speed [rad/s]: the rate band is ``rate_tolerance * rate``."""
        return self.tolerances(config)[1] * abs(self.rate)

    def demands(self, config: JudgeConfig) -> tuple:
        rate_tol = self.tolerances(config)[1]
        return (Turn(self.t_start, self.t_end, abs(self.rate) * (1.0 - rate_tol)),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        axis_tol, rate_tol = self.tolerances(config)
        w = motion.angular_velocity[inside]
        rate = np.linalg.norm(w, axis=1)
        spinning = rate >= config.w_rest
        axis_error = 0.0  # no sample turns: no axis deviates
        if spinning.any():
            cos = np.clip((w[spinning] / rate[spinning, None]) @ self.signed_axis(), -1.0, 1.0)
            axis_error = float(np.arccos(cos).max())
        along = w @ np.asarray(self.axis)
        rate_error = float((np.abs(along - self.rate) / max(abs(self.rate), 1e-9)).max())
        return Verdict(
            (
                Measure("rate_error", "relative rate error", rate_error, rate_tol, "1"),
                Measure("axis_error", "axis error", axis_error, axis_tol, "rad"),
            )
        )
