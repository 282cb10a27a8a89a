"""The features file (docs/formats.md): what ``tacit detect`` writes, ``tacit approve`` edits.

A ``FeatureSet`` holds the demo it came from, the parameters, the surfaces and its features
(``features.feature.Feature``, re-exported here).

``write_features`` checks the document (``features.schemas.check_features``: the fields the
packaged JSON Schema requires, a quick check) and writes it atomically; ``read_features``
validates what it reads against the full schema. Ids are stable: ``<kind>-<k>`` with ``k``
counting that kind's features in time order from 1.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import read_json, write_json
from tacit.features.feature import FORMAT, VERSION, Feature, _plain
from tacit.features.kind import names, registry


def __getattr__(name: str) -> Any:
    """``KINDS`` (the feature kinds' names in their order) and ``EXTRA_FIELDS`` (kind -> the
    extra fields it must carry), read off the registered kinds (``features.kinds``)."""
    if name == "KINDS":
        return tuple(registry())
    if name == "EXTRA_FIELDS":
        return {name: kind.fields for name, kind in registry().items()}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
        from tacit.features.decisions import apply_decisions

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
    order = {kind: i for i, kind in enumerate(names())}
    ordered = sorted(features, key=lambda f: (f.t_start, order[f.kind], f.t_end))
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
