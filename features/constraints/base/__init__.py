"""The protocol every constraint kind follows, the registry, and what the kinds share.

The package holds one concern per module: ``protocol`` (the registry and :class:`Constraint`),
``merging`` (compiling features into constraints), ``judging`` (the judge's tolerances,
measures and the motion it measures), ``drawing`` and ``demands``; every name is re-exported
here, so a kind imports what it needs from ``tacit.features.constraints.base``.

A constraint kind is one module of ``features.constraints``, as mink's ``tasks/`` and
``limits/`` are: a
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
  attitudes, each of which answers the checks ``reconstruction.feasibility`` makes against the
  robot and against each other before the solve: the positions it fixes, the speed it needs,
  its check against the places, against another hold), and the unit its slack is ranked in
  (``slack_scale``).

A subclass that sets ``kind`` registers itself (``__init_subclass__``); the package
``features.constraints`` imports every module in it, so adding a kind is adding one file (plus
its detector and its tests).

Conventions: world frame, z up; metres, seconds, radians; quaternions unit, scalar last. Times
are seconds from the first demonstration sample (spec time).
"""

from __future__ import annotations

from tacit.features.constraints.base.demands import (  # noqa: F401
    Attitude,
    AxisAttitude,
    Demand,
    Heading,
    Hold,
    Misfit,
    Need,
    Pace,
    Pin,
    Place,
    Turn,
)
from tacit.features.constraints.base.drawing import (  # noqa: F401
    Cone,
    Drawing,
    PlaneDrawing,
    SpeedLine,
    Sphere,
)
from tacit.features.constraints.base.judging import (  # noqa: F401
    TIME_EPS,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Verdict,
    angular_velocity,
    check_interval,
    gradient_weights,
    inside,
    neighbours,
    velocity,
)
from tacit.features.constraints.base.merging import (  # noqa: F401
    LENGTH_DIGITS,
    UNIT_DIGITS,
    CompileConfig,
    CompileContext,
    Contradiction,
    Draft,
    angle,
    largest,
    overlap,
    quat_angle,
    rounded,
    unit,
    weighted_mean,
    weights,
)
from tacit.features.constraints.base.protocol import (  # noqa: F401
    _REGISTRY,
    COMMON_CONVERT,
    COMMON_FIELDS,
    RGB,
    UNIT_SLACK,
    Constraint,
    Quat,
    Vec3,
    _to_json,
    floats,
    registry,
    unit_floats,
)
