"""The protocol every constraint kind follows, the registry, and what the kinds share.

A constraint kind is one module of this package, as mink's ``tasks/`` and ``limits/`` are: a
frozen dataclass subclass of :class:`Constraint` that owns, for its kind,

- its spec fields (the dataclass fields) and its JSON-Schema fragment (``SCHEMA``, ``DEFS``);
- how it is made from an approved feature (``from_feature``), merged with overlapping
  constraints of its kind (``conflict``, ``combine``, ``group_key``) and related to the other
  kinds after merging (``relate``);
- its optimiser rows (``rows``, CasADi, on a :class:`features.constraints.knots.KnotContext`:
  symbolic object poses at the knots, no robot);
- its independent judge (``judge``, NumPy, on an :class:`ObjectMotion`);
- how it is drawn (``drawing``: a neutral :class:`Drawing` that the viewer and the plots render);
- what it demands of any arm, in neutral terms (``demands``: places, paces, turns, headings,
  attitudes), which ``reconstruction.feasibility`` checks against the robot and against each
  other before the solve, and the unit its slack is ranked in (``slack_scale``).

A subclass that sets ``kind`` registers itself (``__init_subclass__``); the package's
``__init__`` imports every module in the package, so adding a kind is adding one file (plus its
detector and its tests).

Conventions: world frame, z up; metres, seconds, radians; quaternions unit, scalar last. Times
are seconds from the first demonstration sample (spec time).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.core import defaults
from tacit.core.errors import InputError
from tacit.core.pose import rotation_angle_between

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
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
        :class:`AxisAttitude`); none by default."""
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


# ----- compile -------------------------------------------------------------------------------
@dataclass(frozen=True)
class CompileConfig:
    waypoint_tolerance: float = defaults.WAYPOINT_TOLERANCE  # [m] how close counts as there
    merge_distance: float = 0.05  # [m] overlapping waypoints closer than this are one
    min_overlap: float = 0.1  # [s] intervals sharing less than this do not overlap
    cover_fraction: float = 0.5  # [1] share of a dwell an orientation hold must cover
    path_rate: float = 10.0  # [Hz] samples of a surface-contact path
    end_window: float = 0.2  # [s] start/goal are the mean pose over this much of each end
    # [1] overlapping shakes whose frequencies differ by more than this (relative) contradict:
    # a replay judged at either frequency within this band cannot hold both
    shaking_frequency_tolerance: float = defaults.FREQUENCY_TOLERANCE


@dataclass
class Draft:
    """A constraint being assembled: kind, interval [s from demo start], sources, fields."""

    kind: str
    t_start: float
    t_end: float
    source: list[str]
    index: list[int]  # positions in the features file, for messages
    fields: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass(frozen=True)
class Contradiction:
    """Two approved drafts that cannot both hold, and why (compile names both features)."""

    a: Draft
    b: Draft
    why: str


@dataclass(frozen=True, eq=False)
class CompileContext:
    """What making a constraint from a feature may look at.

    demo: the demonstration (its own clock); t0 [s]: its first sample time (spec time 0);
    surfaces: the features file's surfaces by id; parameters: the file's detector parameters;
    config: the compile settings; where: the features file, for messages.
    """

    demo: Trajectory
    t0: float
    surfaces: dict[str, dict]
    parameters: dict
    config: CompileConfig
    where: str = "features"

    def default(self, section: str, key: str) -> float:
        """A tolerance a feature does not carry: the file's detector parameters, else the
        detector defaults (``features.config``)."""
        table = self.parameters.get(section)
        if isinstance(table, dict) and isinstance(table.get(key), int | float):
            return float(table[key])
        from tacit.features.config import DetectionConfig

        return float(getattr(getattr(DetectionConfig(), section), key))

    def tolerance(self, feature: dict, section: str, key: str = "tolerance") -> float:
        """``feature[key]`` when it carries it, else :meth:`default`."""
        value = feature.get(key)
        return float(value) if value is not None else self.default(section, key)


LENGTH_DIGITS = 6  # [m], [s], [m/s] rounded to micro-units: far below any tracker's noise
UNIT_DIGITS = 9  # unit vectors and quaternions


def rounded(values: Any, digits: int = LENGTH_DIGITS) -> Any:
    """A float or nested lists of floats rounded to ``digits`` (and -0.0 turned into 0.0)."""
    if np.ndim(values) == 0:
        return round(float(values), digits) + 0.0
    return [rounded(v, digits) for v in values]


def unit(vector: Any, digits: int = UNIT_DIGITS) -> list[float]:
    """The unit vector of ``vector``, rounded."""
    v = np.asarray(vector, float)
    return rounded(v / np.linalg.norm(v), digits)


def weights(group: list[Draft]) -> np.ndarray:
    """Interval lengths of ``group`` as weights summing to 1."""
    w = np.array([max(d.duration, 1e-9) for d in group])
    return w / w.sum()


def weighted_mean(group: list[Draft], key: str) -> Any:
    """The length-weighted mean of a field over ``group``, rounded."""
    values = np.asarray([d.fields[key] for d in group], float)
    return rounded(np.einsum("i,i...->...", weights(group), values))


def largest(group: list[Draft], key: str) -> Any:
    return max(d.fields[key] for d in group)


def overlap(a: Draft, b: Draft) -> float:
    """Time both intervals share [s] (negative when they are apart)."""
    return min(a.t_end, b.t_end) - max(a.t_start, b.t_start)


def angle(u: Any, v: Any) -> float:
    """Angle [rad] between two non-zero vectors."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    c = u @ v / (np.linalg.norm(u) * np.linalg.norm(v))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def quat_angle(p: Any, q: Any) -> float:
    """Angle [rad] of the rotation between two unit quaternions (sign ignored)."""
    return float(rotation_angle_between(np.asarray(p, float), np.asarray(q, float)))


# ----- the samples a constraint is judged on -------------------------------------------------
TIME_EPS = 1e-9  # [s] interval ends are inclusive up to this


def inside(t: np.ndarray, t_start: float, t_end: float) -> np.ndarray:
    """The samples (N,) bool of times ``t`` (N,) [s] a constraint on ``[t_start, t_end]`` is
    judged on: those inside the closed interval; for an interval shorter than the sampling,
    the sample nearest its middle. The optimiser's rows and the judge use this one rule."""
    t = np.asarray(t, float)
    mask = (t >= t_start - TIME_EPS) & (t <= t_end + TIME_EPS)
    if not mask.any():
        mask = np.zeros(len(t), bool)
        mask[int(np.argmin(np.abs(t - 0.5 * (t_start + t_end))))] = True
    return mask


def check_interval(c: Constraint, where: str) -> None:
    if not c.t_end >= c.t_start:
        raise InputError(f"t_end {c.t_end} is before t_start {c.t_start}", where)


# ----- the judge: its tolerances, its measures and the motion it measures ------------------
@dataclass(frozen=True)
class JudgeConfig:
    """The tolerances that decide ``held`` where a constraint gives none of its own (defaults:
    ``core.defaults``, docs/formats.md); the optimiser's rows aim inside them."""

    waypoint_tolerance: float = defaults.WAYPOINT_TOLERANCE  # [m]
    waypoint_orientation_tolerance: float = defaults.ORIENTATION_TOLERANCE  # [rad]
    surface_tolerance: float = defaults.SURFACE_TOLERANCE  # [m] on |height - offset|
    path_tolerance: float = defaults.PATH_TOLERANCE  # [m] in-plane distance to the path
    speed_tolerance: float = defaults.SPEED_LIMIT_TOLERANCE  # [1] held up to (1 + this) max
    constant_speed_tolerance: float = defaults.CONSTANT_SPEED_TOLERANCE  # [1] relative band
    direction_tolerance: float = defaults.DIRECTION_TOLERANCE  # [rad]
    axis_tolerance: float = defaults.AXIS_TOLERANCE  # [rad] angular velocity axis
    rate_tolerance: float = defaults.RATE_TOLERANCE  # [1] relative angular rate band
    frequency_tolerance: float = defaults.FREQUENCY_TOLERANCE  # [1] relative shaking frequency
    amplitude_tolerance: float = defaults.AMPLITUDE_TOLERANCE  # [1] relative shaking amplitude
    v_rest: float = defaults.V_REST  # [m/s] below this the object is at rest (no direction)
    w_rest: float = defaults.W_REST  # [rad/s] below this the angular velocity has no axis
    slack: float = 1e-6  # [m|rad|1] numerical slack on every comparison


@dataclass(frozen=True)
class Measure:
    """One figure that decides ``held``: its worst ``value`` over the interval against its
    ``tolerance``, both in ``unit``. ``name`` is its key in ``metrics.json``; ``what`` the words
    for messages and tables. ``value`` None: not measurable (too few samples)."""

    name: str
    what: str
    value: float | None
    tolerance: float
    unit: str

    def held(self, slack: float) -> bool:
        return self.value is not None and self.value <= self.tolerance + slack

    def excess(self) -> float:
        """How far past its tolerance [unit] (negative inside); infinite when not measurable."""
        return math.inf if self.value is None else self.value - self.tolerance


@dataclass(frozen=True)
class Verdict:
    """A kind's judgement of one constraint: its measures (the first is its main figure) and
    further figures for ``metrics.json`` that do not decide ``held``."""

    measures: tuple[Measure, ...]
    figures: dict[str, Any] = field(default_factory=dict)

    def held(self, slack: float) -> bool:
        return all(m.held(slack) for m in self.measures)


@dataclass(frozen=True, eq=False)
class ObjectMotion:
    """What the held object does, sampled: ``t`` (N,) [s], ``position`` (N, 3) [m],
    ``rotation`` (N) scipy ``Rotation`` (object2world), ``velocity`` (N, 3) [m/s], ``speed``
    (N,) [m/s], ``angular_velocity`` (N, 3) [rad/s], all in the world frame.

    The derivatives are the ones every judge and every optimiser row uses: :func:`velocity`
    (``numpy.gradient`` on the samples' own times) and :func:`angular_velocity` (central
    rotation-log differences)."""

    t: np.ndarray
    position: np.ndarray
    rotation: Any
    velocity: np.ndarray
    speed: np.ndarray
    angular_velocity: np.ndarray

    @classmethod
    def from_poses(cls, t: np.ndarray, object2world: np.ndarray) -> ObjectMotion:
        """From times (N,) [s] and object2world matrices (N, 4, 4)."""
        from scipy.spatial.transform import Rotation

        t = np.asarray(t, float)
        position = np.asarray(object2world[:, :3, 3], float)
        rotation = Rotation.from_matrix(object2world[:, :3, :3])
        v = velocity(t, position)
        return cls(
            t, position, rotation, v, np.linalg.norm(v, axis=1), angular_velocity(t, rotation)
        )


def velocity(t: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Velocities (N, 3) [m/s] of positions (N, 3) at times (N,): ``numpy.gradient``, second
    order inside and at both ends (first order for two samples), any spacing."""
    return np.gradient(position, t, axis=0, edge_order=2 if len(t) > 2 else 1)


def angular_velocity(t: np.ndarray, rotation: Any) -> np.ndarray:
    """World angular velocity (N, 3) [rad/s]: ``log(R[k+1] R[k-1]^T) / (t[k+1] - t[k-1])``
    inside, the one-sided pair at both ends."""
    n = len(t)
    if n < 2:
        return np.zeros((n, 3))
    plus, minus = neighbours(n)
    delta = (rotation[plus] * rotation[minus].inv()).as_rotvec()
    return delta / (t[plus] - t[minus])[:, None]


def neighbours(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (n,) of the later and earlier sample of each sample's central difference."""
    plus = np.r_[np.arange(1, n), n - 1]
    minus = np.r_[0, np.arange(0, n - 1)]
    return plus, minus


def gradient_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The linear operator of :func:`velocity` as a band: columns (N, 3) and weights (N, 3)
    such that ``velocity(t, x)[k] = sum_j weights[k, j] * x[columns[k, j]]``.

    Recovered from ``numpy.gradient`` itself (applied to three combs of period 3: every output
    sample reads at most three neighbouring samples, each of a different comb), so the
    optimiser's rows differentiate exactly as the judge does, on any knot spacing."""
    t = np.asarray(t, float)
    n = len(t)
    lo = np.clip(np.arange(n) - 1, 0, max(n - 3, 0))  # first sample each output may read
    columns = np.zeros((n, 3), int)
    w = np.zeros((n, 3))
    for r in range(3):
        comb = (np.arange(n) % 3 == r).astype(float)
        j = lo + (r - lo) % 3  # the one sample of this comb in [lo, lo + 2]
        ok = j < n
        columns[:, r] = np.where(ok, j, np.arange(n))
        w[:, r] = np.where(ok, velocity(t, comb[:, None])[:, 0], 0.0)
    return columns, w


# ----- drawing -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sphere:
    """A sphere: ``centre`` (3,) [m] in the world, ``radius`` [m]; ``group`` names the set it
    is shown in (the viewer's ``task/<group>/<id>``)."""

    centre: Vec3
    radius: float
    group: str = "markers"


@dataclass(frozen=True)
class PlaneDrawing:
    """A bounded plane: unit ``normal``, a ``point`` on it, optional in-plane ``axes`` and
    ``extent`` ([[u_min, u_max], [v_min, v_max]] [m] from ``point``); without an extent the
    plane is drawn around ``points`` (M, 3) [m] (what lies on it)."""

    normal: Vec3
    point: Vec3
    axes: tuple[Vec3, Vec3] | None = None
    extent: tuple[tuple[float, float], tuple[float, float]] | None = None
    points: tuple[Vec3, ...] = ()
    group: str = "surfaces"


@dataclass(frozen=True)
class Cone:
    """The directions an object axis may point in: a cone of half-angle ``half_angle`` [rad]
    about the unit world ``direction``, drawn with its apex on the path at time ``t`` [s],
    ``length`` [m] along its axis, with an arrow along ``direction``."""

    direction: Vec3
    half_angle: float
    t: float
    length: float = 0.08
    group: str = "cones"


@dataclass(frozen=True)
class SpeedLine:
    """A speed [m/s] over the interval in the speed plot: a ``limit`` (dashed) or a ``target``
    (dotted)."""

    speed: float
    style: str = "limit"


@dataclass(frozen=True)
class Drawing:
    """How one constraint is drawn, whatever draws it (meshcat scene, matplotlib plots): its
    ``colour`` (RGB in [0, 1]) and ``label`` (its kind), the stretch of the path over
    ``t_start``..``t_end`` [s], and the kind's spheres, planes, cones and speed lines."""

    id: str
    label: str
    color: RGB
    t_start: float
    t_end: float
    spheres: tuple[Sphere, ...] = ()
    planes: tuple[PlaneDrawing, ...] = ()
    cones: tuple[Cone, ...] = ()
    speed_lines: tuple[SpeedLine, ...] = ()


# ----- demands: what a constraint asks of any arm --------------------------------------------
# Neutral, as drawings are: ``reconstruction.feasibility`` checks them against the robot (its
# reach, its joint velocity limits at the poses) and against each other (a speed limit between
# two places too far apart for it) before the solve, so that a spec that cannot be held is
# refused naming the constraint that asks for the impossible. All at the judge's tolerances.
@dataclass(frozen=True)
class Place:
    """The object's reference point within ``tolerance`` [m] of ``points`` (M, 3) [m] at the
    times ``t`` (M,) [s] (a waypoint: its position at both ends of its dwell)."""

    t: tuple[float, ...]
    points: tuple[Vec3, ...]
    tolerance: float


@dataclass(frozen=True)
class Pace:
    """The object's speed over ``t_start``..``t_end`` [s]: at least ``min_speed`` [m/s] at some
    sample of it (a constant speed: at every sample), at most ``max_speed`` at every sample."""

    t_start: float
    t_end: float
    min_speed: float = 0.0
    max_speed: float = math.inf


@dataclass(frozen=True)
class Turn:
    """The object's angular speed at least ``min_rate`` [rad/s] over ``t_start``..``t_end``."""

    t_start: float
    t_end: float
    min_rate: float


@dataclass(frozen=True)
class Heading:
    """While moving over ``t_start``..``t_end``, the velocity within ``angle`` [rad] of the
    unit ``direction`` (world): every displacement inside the interval lies in that cone."""

    t_start: float
    t_end: float
    direction: Vec3
    angle: float


@dataclass(frozen=True)
class Attitude:
    """The object's orientation within ``tolerance`` [rad] of ``orientation`` (qx, qy, qz, qw,
    object2world) over ``t_start``..``t_end``."""

    t_start: float
    t_end: float
    orientation: Quat
    tolerance: float


@dataclass(frozen=True)
class AxisAttitude:
    """The object's ``axis`` (unit, object frame) within ``tolerance`` [rad] of the world
    ``direction`` over ``t_start``..``t_end``; rotation about it free."""

    t_start: float
    t_end: float
    axis: Vec3
    direction: Vec3
    tolerance: float


Demand = Place | Pace | Turn | Heading | Attitude | AxisAttitude
