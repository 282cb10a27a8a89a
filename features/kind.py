"""The protocol every feature kind follows, and the registry.

A feature kind is one module of the package ``features/kinds/``, as a constraint kind is one
module of ``features/constraints/``: a subclass of :class:`FeatureKind` that owns, for its kind,

- its name (``kind``), its place in the features file (``ORDER``: the id order of features that
  start together, the schema's order) and in a detection run (``RUN_ORDER``: a kind that reads
  another's features runs after it);
- its extra fields and their JSON-Schema fragment (``SCHEMA``, ``$ref``s into the features
  schema's ``$defs``);
- its detector (``detect``, on a :class:`Run` of prepared signals; the signal processing lives
  in ``features/detectors/``) and its ground-truth rule (``truth``, on a :class:`Run` of the
  exact motion; the labellers live in ``features/truth.py``);
- its nesting role (``PARENTS``: the phase kinds it is a detail of; none: always a phase;
  ``LONGER``: its phase must be longer than it);
- what the oracle sees: its key figures (``key_figures``), the tolerances it may change
  (``TOLERANCES``), the series its definition measures (``measure``), its colour and plot axis;
- its detection settings (``SETTINGS``: a frozen dataclass in its module, the thresholds its
  detector and its ground-truth rule read; ``SECTION``: its table in a config file and in
  ``features.config.DetectionConfig``, default the kind's name), its ``tacit detect`` summary
  figure (``SUMMARY``) and its ``tacit tune`` settings (``TUNE``, scored in the group
  ``TUNE_GROUP`` with the other kinds of that group).

A subclass that sets ``kind`` registers itself (``__init_subclass__``); the package
``features.kinds`` imports every module in it, so adding a kind is adding one file there (plus
its tests). This module imports nothing of tacit, so that every module may read the registry.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

_REGISTRY: dict[str, FeatureKind] = {}


def registry() -> dict[str, FeatureKind]:
    """Every registered kind, name -> kind object, in ``ORDER``."""
    import tacit.features.kinds  # noqa: F401 - imports every kind module, which registers it

    return dict(sorted(_REGISTRY.items(), key=lambda item: (item[1].ORDER, item[0])))


def names() -> tuple[str, ...]:
    """The kinds' names in ``ORDER``."""
    return tuple(registry())


def run_order() -> list[FeatureKind]:
    """The kinds in the order a detection (or labelling) run calls them."""
    return sorted(registry().values(), key=lambda k: (k.RUN_ORDER, k.ORDER, k.kind))


def unregister(kind: str) -> None:
    """Forget a kind (for tests that register a throwaway one)."""
    _REGISTRY.pop(kind, None)


@dataclass(frozen=True)
class Setting:
    """One tunable setting: ``section.key`` of ``DetectionConfig``, with its bounds."""

    section: str
    key: str
    low: float = 0.0  # candidates below are clipped here (exclusive of 0 for floats)
    high: float = math.inf

    @property
    def name(self) -> str:
        return f"{self.section}.{self.key}"


@dataclass(frozen=True)
class Tolerance:
    """One setting the oracle may change: config ``section.key``, shown in ``unit``.

    ``scale`` converts the shown value to the config's unit (deg -> rad, % -> fraction);
    ``field``: the feature field that records the value used (None: the detector writes it).
    """

    section: str
    key: str
    label: str
    unit: str
    scale: float
    field: str | None


@dataclass
class Run:
    """What the kinds of one detection (or labelling) run read and leave for each other.

    ``signals``: prepared signals (``features.detectors.signals.Signals``) for detection, the
    exact kinematics (``features.truth.Exact``) for labelling; a kind may replace them for the
    kinds after it (shaking masks its intervals). ``found``: each kind's features (or label
    dicts) so far, by kind name. ``shared``: results several kinds read, computed once.
    """

    signals: Any
    config: Any
    surfaces: Sequence[Any] = ()
    segments: Sequence[Any] = ()  # the generator's primitives (labelling only)
    found: dict[str, list[Any]] = field(default_factory=dict)
    memo: dict[str, Any] = field(default_factory=dict)

    def shared(self, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()`` the first time ``key`` is asked for in this run, then its result."""
        if key not in self.memo:
            self.memo[key] = compute()
        return self.memo[key]


def vec(values: Sequence[float], digits: int = 3) -> str:
    """A vector as ``(x, y, z)`` with ``digits`` decimals."""
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def sig(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits (a tolerance of 0.03 deg is not "0.0")."""
    return f"{value:.{digits}g}"


class FeatureKind:
    """One feature kind; see the module docstring. Subclasses set the class attributes and
    override ``detect`` and ``truth`` (and, where their kind has them, the others)."""

    kind: ClassVar[str] = ""
    ORDER: ClassVar[int] = 1000
    RUN_ORDER: ClassVar[int] = 100
    SCHEMA: ClassVar[dict[str, Any]] = {}  # {"required": [...], "properties": {...}}
    PARENTS: ClassVar[tuple[str, ...]] = ()
    LONGER: ClassVar[bool] = False
    COLOR: ClassVar[str] = "#7f7f7f"
    PLOT_AXIS: ClassVar[str | None] = None  # "linear" (speed panel), "angular" or None
    # a position field locating the feature: drawn as a marker on the 3D path, and a detection
    # matches a true feature only near its position (``features.evaluate``)
    POINT: ClassVar[str | None] = None
    SUMMARY: ClassVar[tuple[str, str]] = ("", "")  # (field, unit) tacit detect prints
    TOLERANCES: ClassVar[tuple[Tolerance, ...]] = ()
    TUNE: ClassVar[tuple[Setting, ...]] = ()
    TUNE_GROUP: ClassVar[str] = ""  # default: the kind's own name
    # its settings (a frozen dataclass of defaults; None: it reads only others') and their table
    SETTINGS: ClassVar[type | None] = None
    SECTION: ClassVar[str] = ""  # default: the kind's own name

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("kind"):
            _REGISTRY[cls.kind] = cls()

    def __repr__(self) -> str:
        return f"<feature kind {self.kind}>"

    @property
    def fields(self) -> tuple[str, ...]:
        """The extra fields every feature of this kind carries."""
        return tuple(self.SCHEMA.get("required", ()))

    @property
    def tune_group(self) -> str:
        return self.TUNE_GROUP or self.kind

    @property
    def section(self) -> str:
        """The table of its settings (``DetectionConfig`` attribute, config-file table)."""
        return self.SECTION or self.kind

    def detect(self, run: Run) -> list[Any]:
        """This kind's features (``features.io.Feature``, ids unassigned) on ``run.signals``."""
        raise NotImplementedError(f"feature kind {self.kind!r} has no detector")

    def truth(self, run: Run) -> list[dict]:
        """This kind's ground-truth label dicts on the exact motion ``run.signals``."""
        raise NotImplementedError(f"feature kind {self.kind!r} has no ground-truth rule")

    def key_figures(self, feature: Mapping[str, Any]) -> list[str]:
        """The figures that decide a feature of this kind, in the user's units."""
        return []

    def measure(self, feature: Mapping[str, Any], view: Any) -> Any:
        """The series this kind's definition measures around ``feature``
        (``features.measure.Measure``; ``view`` a ``features.measure.View``); None: the speed."""
        return None
