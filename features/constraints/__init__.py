"""Constraint kinds of the task spec: one module per kind behind one small protocol.

``base/`` holds the protocol (:class:`~features.constraints.base.Constraint`) and what the
kinds share; ``knots.py`` the knot context their optimiser rows are written against;
``anchor.py`` the start and goal poses. Every other module here is one kind and registers itself
on import; this package imports them all, so adding a kind is adding one file (plus its
detector and its tests): see docs/guide/extending.md.

``KINDS`` maps each kind's name to its class, in ``ORDER``; :func:`spec_schema` composes the
spec's JSON Schema from the kinds' fragments (the shipped ``features/schemas/spec.schema.json``
is tested to equal it).
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

_NOT_KINDS = {"base", "knots", "anchor"}

for _module in pkgutil.iter_modules(__path__):
    if _module.name not in _NOT_KINDS:
        importlib.import_module(f"{__name__}.{_module.name}")

from tacit.features.checks import SCHEMA_DEFS  # noqa: E402
from tacit.features.constraints.angular_velocity import AngularVelocity  # noqa: E402
from tacit.features.constraints.axis_hold import AxisHold  # noqa: E402
from tacit.features.constraints.base import (  # noqa: E402
    CompileConfig,
    Constraint,
    JudgeConfig,
    ObjectMotion,
    registry,
)
from tacit.features.constraints.constant_speed import ConstantSpeed  # noqa: E402
from tacit.features.constraints.direction import Direction  # noqa: E402
from tacit.features.constraints.orientation_hold import OrientationHold  # noqa: E402
from tacit.features.constraints.shaking import Shaking  # noqa: E402
from tacit.features.constraints.speed_limit import SpeedLimit  # noqa: E402
from tacit.features.constraints.surface_contact import Plane, SurfaceContact  # noqa: E402
from tacit.features.constraints.waypoint import Waypoint  # noqa: E402

KINDS: dict[str, type[Constraint]] = registry()

__all__ = [
    "KINDS",
    "AngularVelocity",
    "AxisHold",
    "CompileConfig",
    "ConstantSpeed",
    "Constraint",
    "Direction",
    "JudgeConfig",
    "ObjectMotion",
    "OrientationHold",
    "Plane",
    "Shaking",
    "SpeedLimit",
    "SurfaceContact",
    "Waypoint",
    "spec_schema",
]

_SPEC_DEFS: dict[str, Any] = {
    **SCHEMA_DEFS,
    "pose": {
        "type": "object",
        "required": ["position", "orientation"],
        "additionalProperties": False,
        "properties": {
            "position": {"$ref": "#/$defs/vector3"},
            "orientation": {"$ref": "#/$defs/quaternion"},
        },
    },
}


def spec_schema() -> dict[str, Any]:
    """The task spec's JSON Schema (draft 2020-12), composed from every kind's fragment."""
    defs: dict[str, Any] = dict(_SPEC_DEFS)
    for cls in KINDS.values():
        defs.update(cls.DEFS)
    defs["constraint"] = {
        "type": "object",
        "required": ["id", "kind", "t_start", "t_end", "source"],
        "unevaluatedProperties": False,
        "properties": {
            "id": {"type": "string", "minLength": 1},
            "kind": {"enum": list(KINDS)},
            "t_start": {"$ref": "#/$defs/nonnegative"},
            "t_end": {"$ref": "#/$defs/nonnegative"},
            "source": {"type": "array", "items": {"type": "string"}},
        },
        "allOf": [
            {
                "if": {"required": ["kind"], "properties": {"kind": {"const": name}}},
                "then": cls.SCHEMA,
            }
            for name, cls in KINDS.items()
        ],
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://tacit.invalid/schemas/spec.schema.json",
        "title": "tacit task spec",
        "description": (
            "The latent task representation that `tacit compile` writes and `tacit "
            "reconstruct` reads (docs/formats.md, Task spec). World frame, z up; SI units (m, "
            "s, rad); quaternions unit, scalar last (qx, qy, qz, qw). Times are seconds from the "
            "start of the demonstration, within [0, duration]. Unknown keys are errors, so that "
            "a misspelt hand edit is caught."
        ),
        "type": "object",
        "required": ["format", "version", "duration", "start", "goal", "constraints"],
        "additionalProperties": False,
        "properties": {
            "format": {"const": "tacit.spec"},
            "version": {"const": 1},
            "duration": {"$ref": "#/$defs/positive"},
            "start": {"$ref": "#/$defs/pose"},
            "goal": {"$ref": "#/$defs/pose"},
            "constraints": {"type": "array", "items": {"$ref": "#/$defs/constraint"}},
        },
        "$defs": defs,
    }
