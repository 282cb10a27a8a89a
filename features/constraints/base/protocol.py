"""The constraint protocol: the registry and the :class:`Constraint` every kind subclasses."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.features.constraints.base.drawing import Drawing
from tacit.features.constraints.base.judging import ObjectMotion

if TYPE_CHECKING:
    from tacit.features.constraints.base.demands import Demand
    from tacit.features.constraints.base.judging import JudgeConfig, Measure, Verdict
    from tacit.features.constraints.base.merging import (
        CompileConfig,
        CompileContext,
        Contradiction,
        Draft,
    )
    from tacit.features.constraints.knots import KnotContext
    from tacit.features.moves import RigidMove

UNIT_SLACK = 1e-6  # [1] unit vectors/quaternions further than this from norm 1 are normalised

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
RGB = tuple[float, float, float]


def floats(values: Any, unit: bool = False) -> tuple[float, ...]:
    """A tuple of plain floats (normalised when ``unit`` and off norm 1 by more than the slack)."""
    out = tuple(float(v) for v in values)
    if unit:
        norm = math.sqrt(sum(v * v for v in out))
        if abs(norm - 1.0) > UNIT_SLACK:
            out = tuple(v / norm for v in out)
    return out


def unit_floats(values: Any) -> tuple[float, ...]:
    return floats(values, unit=True)


# ----- the registry --------------------------------------------------------------------------
_REGISTRY: dict[str, type[Constraint]] = {}


def registry() -> dict[str, type[Constraint]]:
    """Every registered kind, name -> class, in ``ORDER`` (the order of the schema and of ties
    when compile sorts constraints by time)."""
    import tacit.features.constraints  # noqa: F401 - imports every kind module, which registers it

    return dict(sorted(_REGISTRY.items(), key=lambda item: (item[1].ORDER, item[0])))


# ----- a constraint ----------------------------------------------------------------------------
COMMON_FIELDS = ("id", "t_start", "t_end", "source")
# field name -> converter from JSON values (anything not listed is a float)
COMMON_CONVERT: dict[str, Callable[[Any], Any]] = {
    "position": floats,
    "orientation": unit_floats,
    "direction": unit_floats,
    "axis": unit_floats,
}


@dataclass(frozen=True, kw_only=True)
class Constraint:
    """Common fields: ``id``, the interval ``t_start``..``t_end`` [s] and ``source`` feature ids.

    Class attributes a kind sets: ``kind`` (its name in the spec), ``feature`` (the feature kind
    it is compiled from), ``ORDER``, ``SCHEMA`` (``{"required": [...], "properties": {...}}``
    of its own fields; ``$ref``s into the spec schema's ``$defs``), ``DEFS`` (definitions it adds
    there), ``CONVERT`` (converters of its own non-float fields) and ``COLOR`` (RGB in [0, 1]).
    """

    kind: ClassVar[str] = ""
    feature: ClassVar[str] = ""
    ORDER: ClassVar[int] = 1000
    SCHEMA: ClassVar[dict[str, Any]] = {}
    DEFS: ClassVar[dict[str, Any]] = {}
    CONVERT: ClassVar[dict[str, Callable[[Any], Any]]] = {}
    COLOR: ClassVar[RGB] = (0.30, 0.30, 0.30)

    id: str
    t_start: float
    t_end: float
    source: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.kind:
            _REGISTRY[cls.kind] = cls

    def __post_init__(self) -> None:
        # plain floats and tuples whatever was passed in (ints, lists, numpy), so that equal
        # specs write equal files
        object.__setattr__(self, "t_start", float(self.t_start))
        object.__setattr__(self, "t_end", float(self.t_end))
        object.__setattr__(self, "source", tuple(str(s) for s in self.source))
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in COMMON_FIELDS or value is None:
                continue
            convert = self.CONVERT.get(f.name) or COMMON_CONVERT.get(f.name, float)
            object.__setattr__(self, f.name, convert(value))

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "id": self.id,
            "kind": self.kind,
            "t_start": self.t_start,
            "t_end": self.t_end,
            "source": list(self.source),
        }
        for f in fields(self):
            if f.name in COMMON_FIELDS:
                continue
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = _to_json(value)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Constraint:
        """The constraint of ``data["kind"]``; ``data`` must already satisfy the schema."""
        sub = registry()[data["kind"]]
        names = {f.name for f in fields(sub)}
        return sub(**{k: v for k, v in data.items() if k in names})

    # ----- the spec file: checks a schema cannot express -------------------------------------
    @classmethod
    def validate(cls, doc: dict, path: str, where: str) -> None:
        """Checks of a schema-valid constraint ``doc`` beyond its schema (``InputError`` naming
        ``where: path``); none by default."""

    # ----- compile: approved features -> constraints -----------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        """The kind's fields of the constraint made from ``feature`` over ``draft``'s interval."""
        raise NotImplementedError(cls.kind)

    @classmethod
    def group_key(cls, fields: dict[str, Any]) -> Any:
        """Only drafts with equal keys are merged (surface contacts: per surface)."""
        return None

    @classmethod
    def conflict(cls, a: dict[str, Any], b: dict[str, Any], config: CompileConfig) -> str | None:
        """Why two overlapping drafts of this kind (their fields) cannot both hold, or None."""
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        """The fields of the union ``merged`` of overlapping drafts ``group`` (at least two)."""
        raise NotImplementedError(cls.kind)

    @classmethod
    def relate(cls, drafts: list[Draft], config: CompileConfig) -> Contradiction | None:
        """After merging: look at the other kinds' drafts (and adjust this kind's); a
        contradiction between two of them, or None."""
        return None

    # ----- the optimiser ----------------------------------------------------------------------
    def min_knot_rate(self, knots_per_period: float) -> float:
        """Knots per second [Hz] this constraint needs (shaking: ``knots_per_period`` per
        period); 0 when any rate will do."""
        return 0.0

    def rows(self, ctx: KnotContext) -> None:
        """Add this constraint's rows and its slack to the transcription."""
        raise NotImplementedError(self.kind)

    def path_keys(self) -> tuple[list[tuple[float, np.ndarray]], list[tuple[float, np.ndarray]]]:
        """Keyframes ``(t [s], position (3,) [m])`` and ``(t, quaternion (4,))`` a warm start
        without a demonstration passes through; none by default."""
        return [], []

    def warm_start_shift(self, t: np.ndarray) -> np.ndarray | None:
        """Displacement (K, 3) [m] of the object the warm start adds at the knot times ``t`` (the
        smoothed demonstration has lost what this constraint needs, e.g. a shake), through the
        arm's Jacobian and scaled down to a share of the acceleration limits
        (``reconstruction.warm_start.warm_start``); or None."""
        return None

    def warm_start_window(self) -> float | None:
        """The longest joint-space smoothing window [s] that keeps this constraint's motion in
        the warm start; None: any."""
        return None

    # ----- the judge --------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        """The measures of this constraint over the samples ``inside`` (N,) bool of ``motion``."""
        raise NotImplementedError(self.kind)

    def tolerances(self, config: JudgeConfig) -> tuple[Measure, ...]:
        """The measures that decide held, with their tolerances and units (their values those of
        a still object at the origin: only the tolerances and units are meaningful)."""
        t = np.array([self.t_start, self.t_start + 1.0])
        motion = ObjectMotion.from_poses(t, np.tile(np.eye(4), (2, 1, 1)))
        return self.judge(motion, np.ones(2, bool), config).measures

    def slack_scale(self, config: JudgeConfig) -> float:
        """What one tolerance of this constraint is in its slack's unit (m, m/s, rad, rad/s):
        the relaxed problem penalises and ranks slacks in these units, so that a constraint
        relaxed by ten of its tolerances comes before one relaxed by one. Default: the
        tolerance of its first measure (kinds whose slack is in another unit override it)."""
        t = np.array([self.t_start, self.t_start + 1.0])
        motion = ObjectMotion.from_poses(t, np.tile(np.eye(4), (2, 1, 1)))
        return float(self.judge(motion, np.ones(2, bool), config).measures[0].tolerance)

    # ----- what it demands of an arm ----------------------------------------------------------
    def demands(self, config: JudgeConfig) -> tuple[Demand, ...]:
        """What holding this constraint asks of any arm, at the judge's tolerances
        (:class:`Place`, :class:`Pace`, :class:`Turn`, :class:`Heading`, :class:`Attitude`,
        :class:`AxisAttitude`, each answering the feasibility checks' questions itself:
        ``features.constraints.base.demands``); none by default."""
        return ()

    # ----- editing the task (features.edit) ---------------------------------------------------
    def moved(self, move: RigidMove) -> Constraint:
        """This constraint with the world moved rigidly (``--transform``, ``--move``)."""
        return replace(self, **self.moved_fields(move))

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        """The fields that change when the world moves by ``move``: every world position,
        plane, direction and object2world orientation the kind has. A kind states its own."""
        raise NotImplementedError(self.kind)

    def retimed(self, scale: float) -> Constraint:
        """This constraint with every time and duration times ``scale`` and every rate divided
        by it (``--time-scale``); limits, tolerances and positions are unchanged."""
        return replace(
            self, t_start=self.t_start * scale, t_end=self.t_end * scale,
            **self.retime_fields(scale),
        )  # fmt: skip

    def retime_fields(self, scale: float) -> dict[str, Any]:
        """The kind's own fields that are times (x ``scale``) or rates (/ ``scale``); none by
        default."""
        return {}

    # ----- drawing ----------------------------------------------------------------------------
    def drawing(self) -> Drawing:
        """How this constraint is drawn: its colour, its label and the stretch of the path of
        its interval; kinds add spheres, planes, cones or speed lines."""
        return Drawing(self.id, self.kind, self.COLOR, self.t_start, self.t_end)


def _to_json(value: Any) -> Any:
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_to_json(v) for v in value]
    return value
