"""The features file (docs/formats.md): what ``tacit detect`` writes, ``tacit approve`` edits.

A feature is a frozen ``Feature`` dataclass: the common keys ``id``, ``kind``, ``t_start``,
``t_end`` [s], ``approved`` (None, True or False), ``score`` in [0, 1], ``optional`` (ground
truth only), ``parent`` (the id of the phase this feature is a detail of, None for a phase;
``features.nesting``) and ``fields``, a mapping with the kind's extra keys exactly as the
contract names them (``position``, ``surface``/``distance``, ``threshold``/``max_speed``, ``speed``,
``axis``/``rate``, ``acceleration``, ``direction``, ``frequency``/``amplitude``,
``orientation``/``tolerance``, ``axis``/``direction``/``tolerance``) plus any additional
figures a detector reports. Vectors are plain lists of floats so that a ``Feature`` maps
one-to-one onto its JSON object.

``write_features`` checks the document (``features.schemas.check_features``: the fields the
packaged JSON Schema requires, in milliseconds) and writes it atomically; ``read_features``
validates what it reads against the full schema. Ids are stable: ``<kind>-<k>`` with ``k``
counting that kind's features in time order from 1.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import read_json, write_json

FORMAT = "tacit.features"
VERSION = 1

KINDS = (
    "intermediary_point",
    "surface_proximity",
    "speed_below",
    "constant_speed",
    "constant_angular_velocity",
    "accelerating",
    "decelerating",
    "constant_direction",
    "shaking",
    "orientation_hold",
    "axis_hold",
    "movement",
)

# the extra fields each kind must carry (docs/formats.md)
EXTRA_FIELDS: dict[str, tuple[str, ...]] = {
    "intermediary_point": ("position",),
    "surface_proximity": ("surface", "distance"),
    "speed_below": ("threshold", "max_speed"),
    "constant_speed": ("speed",),
    "constant_angular_velocity": ("axis", "rate"),
    "accelerating": ("acceleration",),
    "decelerating": ("acceleration",),
    "constant_direction": ("direction",),
    "shaking": ("frequency", "amplitude"),
    "orientation_hold": ("orientation", "tolerance"),
    "axis_hold": ("axis", "direction", "tolerance"),
    "movement": (),
}

_COMMON = ("id", "kind", "t_start", "t_end", "approved", "score", "optional", "parent")


SIGNIFICANT = 10  # digits a written float keeps at least
RESOLUTION = 1e-9  # [s], [m] and every other SI figure: never coarser than this, at any offset


def _digits(value: float) -> int:
    """Significant digits that keep ``value`` to ``SIGNIFICANT`` digits and to ``RESOLUTION``
    absolute (a clock time of 1.7e9 s keeps its nanoseconds; 17 digits round-trip exactly)."""
    if value == 0.0:
        return SIGNIFICANT
    magnitude = math.floor(math.log10(abs(value)))
    return min(17, max(SIGNIFICANT, magnitude - math.floor(math.log10(RESOLUTION)) + 1))


def _plain(value: Any) -> Any:
    """numpy scalars/arrays -> JSON-ready floats and lists: each float rounded to 10
    significant digits but never coarser than 1e-9 absolute (``_digits``), so that no time or
    position loses precision a reader needs, and files stay free of float noise."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        value = float(value)
        return float(f"{value:.{_digits(value)}g}") if math.isfinite(value) else value
    return value


@dataclass(frozen=True)
class Feature:
    """One detected (or labelled) feature; see the module docstring for the keys."""

    id: str
    kind: str
    t_start: float  # [s]
    t_end: float  # [s]
    score: float | None = None  # [1] detector confidence in [0, 1]
    approved: bool | None = None
    optional: bool = False  # ground truth near a threshold: missing it costs nothing
    fields: Mapping[str, Any] = field(default_factory=dict)
    parent: str | None = None  # id of the phase this is a detail of (None: a phase)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def __getitem__(self, key: str) -> Any:
        """Contract keys by name, e.g. ``feature["position"]``."""
        if key in _COMMON:
            return getattr(self, key)
        return self.fields[key]

    def get(self, key: str, default: Any = None) -> Any:
        try:
            return self[key]
        except KeyError:
            return default

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "id": self.id,
            "kind": self.kind,
            "t_start": _plain(self.t_start),
            "t_end": _plain(self.t_end),
            "approved": self.approved,
            "parent": self.parent,
        }
        if self.score is not None:
            doc["score"] = _plain(self.score)
        if self.optional:
            doc["optional"] = True
        doc.update({k: _plain(v) for k, v in self.fields.items()})
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Feature:
        """From a (validated) JSON object; unknown keys are kept in ``fields``."""
        return cls(
            id=str(doc["id"]),
            kind=str(doc["kind"]),
            t_start=float(doc["t_start"]),
            t_end=float(doc["t_end"]),
            score=None if doc.get("score") is None else float(doc["score"]),
            approved=doc.get("approved"),
            optional=bool(doc.get("optional", False)),
            parent=None if doc.get("parent") is None else str(doc["parent"]),
            fields={k: v for k, v in doc.items() if k not in _COMMON},
        )


@dataclass(frozen=True)
class FeatureSet:
    """A whole features file: the demo it came from, the parameters, surfaces and features."""

    features: tuple[Feature, ...]
    demo: str | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    surfaces: tuple[Mapping[str, Any], ...] = ()

    def of_kind(self, kind: str) -> list[Feature]:
        return [f for f in self.features if f.kind == kind]

    def __len__(self) -> int:
        return len(self.features)

    def __iter__(self):
        return iter(self.features)

    def __getitem__(self, feature_id: str) -> Feature:
        """The feature with this id (``KeyError`` when there is none)."""
        for f in self.features:
            if f.id == feature_id:
                return f
        raise KeyError(feature_id)

    def approve(
        self,
        kinds: Iterable[str] | None = None,
        ids: Iterable[str] | None = None,
        reject: Iterable[str] = (),
        reject_kinds: Iterable[str] = (),
        all: bool = False,  # the flag --all
    ) -> FeatureSet:
        """A copy with the oracle's decisions, as ``tacit approve`` applies them: ``all``
        approves every feature, then ``kinds`` and ``ids`` approve, ``reject_kinds`` and
        ``reject`` (ids) reject; the rest keep their decision. Unknown ids or kinds, and an id
        or kind both accepted and rejected, raise ``InputError``."""
        from tacit.features.approve import apply_decisions  # approve reads this module

        doc = apply_decisions(
            self.to_dict(),
            accept_all=all,
            accept=ids or (),
            reject=reject,
            accept_kinds=kinds or (),
            reject_kinds=reject_kinds,
        )
        return FeatureSet.from_dict(doc)

    @property
    def approved(self) -> list[Feature]:
        """The features approved so far (what reaches the task spec)."""
        return [f for f in self.features if f.approved]

    def save(self, path: str | os.PathLike) -> dict[str, Any]:
        """Validate and write this features file atomically; returns the document."""
        return write_features(path, self)

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"format": FORMAT, "version": VERSION}
        if self.demo is not None:
            doc["demo"] = self.demo
        doc["parameters"] = _plain_tree(self.parameters)
        if self.surfaces:
            doc["surfaces"] = [_plain_tree(s) for s in self.surfaces]
        doc["features"] = [f.to_dict() for f in self.features]
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str = "features") -> FeatureSet:
        validate(doc, where)
        return cls(
            features=tuple(Feature.from_dict(f) for f in doc["features"]),
            demo=doc.get("demo"),
            parameters=doc.get("parameters", {}),
            surfaces=tuple(doc.get("surfaces", ())),
        )


def _plain_tree(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain_tree(v) for k, v in value.items()}
    return _plain(value)


def assign_ids(features: Iterable[Feature]) -> list[Feature]:
    """Sort by (start, kind, end) and name each ``<kind>-<k>``, k counting per kind from 1."""
    ordered = sorted(features, key=lambda f: (f.t_start, KINDS.index(f.kind), f.t_end))
    count: dict[str, int] = {}
    out = []
    for f in ordered:
        count[f.kind] = count.get(f.kind, 0) + 1
        out.append(replace(f, id=f"{f.kind}-{count[f.kind]}"))
    return out


def surface_to_dict(surface: Any) -> dict[str, Any]:
    """A surface as the JSON object of docs/formats.md (dicts pass through)."""
    if isinstance(surface, Mapping):
        return dict(surface)
    if hasattr(surface, "to_dict"):
        return dict(surface.to_dict())
    doc = {
        "id": surface.id,
        "normal": _plain(np.asarray(surface.normal, float)),
        "point": _plain(np.asarray(surface.point, float)),
    }
    for key in ("axes", "extent"):
        if getattr(surface, key, None) is not None:
            doc[key] = _plain(np.asarray(getattr(surface, key), float))
    points = getattr(surface, "points", None)
    if points is not None:
        doc["points"] = int(points if np.ndim(points) == 0 else len(points))
    return doc


def validate(doc: Any, where: str = "features") -> None:
    """Schema and consistency checks (``features.schemas.validate_features``); InputError."""
    from tacit.features.schemas import validate_features

    validate_features(doc, where)


def check(doc: Any, where: str = "features") -> None:
    """The millisecond check of a document tacit writes (``features.schemas.check_features``)."""
    from tacit.features.schemas import check_features

    check_features(doc, where)


def write_features(
    path: str | os.PathLike,
    features: Sequence[Feature] | FeatureSet,
    demo: str | None = None,
    parameters: Mapping[str, Any] | None = None,
    surfaces: Sequence[Any] = (),
) -> dict[str, Any]:
    """Check and write a features file atomically; returns the document written."""
    if isinstance(features, FeatureSet):
        fs = features
    else:
        fs = FeatureSet(
            features=tuple(features),
            demo=demo,
            parameters=parameters or {},
            surfaces=tuple(surface_to_dict(s) for s in surfaces),
        )
    doc = fs.to_dict()
    check(doc, str(path))
    write_json(path, doc)
    return doc


def read_features(path: str | os.PathLike) -> FeatureSet:
    """Read and validate a features (or ground-truth labels) file."""
    path = Path(path)
    doc = read_json(path)
    if not isinstance(doc, Mapping):
        raise InputError("expected a JSON object with format 'tacit.features'", str(path))
    return FeatureSet.from_dict(doc, str(path))
