"""Feature kinds: one module per kind behind one small protocol.

``features/kind.py`` holds the protocol (:class:`~features.kind.FeatureKind`), the registry and
the :class:`~features.kind.Run` the kinds of one detection share. Every module here is one kind
(and its settings, ``FeatureKind.SETTINGS``, which ``features.config.DetectionConfig`` is
assembled from) and registers itself on import; this package imports them all, so adding a kind
is adding one file (plus its tests): see docs/guide/extending.md.

``KINDS`` maps each kind's name to its kind object, in ``ORDER``; :func:`features_schema`
composes the features file's JSON Schema from the kinds' fragments (the shipped
``features/schemas/features.schema.json`` is tested to equal it).
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")

from tacit.features.checks import SCHEMA_DEFS  # noqa: E402
from tacit.features.kind import FeatureKind, Run, registry  # noqa: E402

KINDS: dict[str, FeatureKind] = registry()

__all__ = ["KINDS", "FeatureKind", "Run", "features_schema", "registry"]

_DEFS: dict[str, Any] = {
    "number": {"type": "number"},
    **SCHEMA_DEFS,
    "surface_id": {"type": ["string", "integer"]},
    "interval": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
    "surface": {
        "type": "object",
        "description": "a planar surface (docs/formats.md, surfaces.json)",
        "required": ["id", "normal", "point"],
        "properties": {
            "id": {"$ref": "#/$defs/surface_id"},
            "normal": {"$ref": "#/$defs/vector3"},
            "point": {"$ref": "#/$defs/vector3"},
            "axes": {
                "type": "array",
                "items": {"$ref": "#/$defs/vector3"},
                "minItems": 2,
                "maxItems": 2,
            },
            "extent": {
                "type": "array",
                "items": {"$ref": "#/$defs/interval"},
                "minItems": 2,
                "maxItems": 2,
            },
            "points": {"type": "integer", "minimum": 0},
            "inferred": {
                "type": "boolean",
                "description": (
                    "true for a plane inferred from the motion (`tacit detect "
                    "--infer-surfaces`): it runs through the reference point's sliding path, and "
                    "proximity to it means staying within the inference tolerance "
                    "(`parameters.surface_proximity.infer_distance`, or 3 smoothed-noise "
                    "sigmas); absent or false for a surface of the scene"
                ),
            },
        },
    },
}


def features_schema() -> dict[str, Any]:
    """The features file's JSON Schema (draft 2020-12), composed from every kind's fragment."""
    kinds = registry()
    defs: dict[str, Any] = dict(_DEFS)
    defs["feature"] = {
        "type": "object",
        "required": ["id", "kind", "t_start", "t_end", "approved"],
        "properties": {
            "id": {"type": "string", "minLength": 1},
            "kind": {"enum": list(kinds)},
            "t_start": {"type": "number"},
            "t_end": {"type": "number"},
            "approved": {"type": ["boolean", "null"]},
            "score": {"type": "number"},
            "optional": {"type": "boolean"},
            "parent": {
                "type": ["string", "null"],
                "description": (
                    "the id of the phase (a feature of this file without a parent) this feature "
                    "is a detail of; null or absent: the feature is a phase"
                ),
            },
        },
        "allOf": [
            {
                "if": {"required": ["kind"], "properties": {"kind": {"const": name}}},
                "then": kind.SCHEMA,
            }
            for name, kind in kinds.items()
            if kind.SCHEMA
        ],
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://tacit.invalid/schemas/features.schema.json",
        "title": "tacit features file",
        "description": (
            "What `tacit detect` writes and `tacit approve` edits (docs/formats.md, Features "
            "file). Ground-truth label files use the same format. Times are those of the "
            "demonstration CSV [s]; lengths [m]; angles [rad]; quaternions scalar last. Extra "
            "properties are allowed everywhere so that detectors can add figures."
        ),
        "type": "object",
        "required": ["format", "version", "features"],
        "properties": {
            "format": {"const": "tacit.features"},
            "version": {"const": 1},
            "demo": {
                "type": "string",
                "description": "the demonstration CSV, relative to this file (or absolute)",
            },
            "parameters": {"type": "object", "description": "the detector configuration used"},
            "surfaces": {
                "type": "array",
                "items": {"$ref": "#/$defs/surface"},
                "description": (
                    "the scene's surfaces (facing the demonstration) when a scene was given, "
                    "then any inferred from the motion"
                ),
            },
            "features": {"type": "array", "items": {"$ref": "#/$defs/feature"}},
        },
        "$defs": defs,
    }
