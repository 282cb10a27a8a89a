"""One feature, as a features file holds it (docs/formats.md): the ``Feature`` dataclass and
the rounding every written figure goes through.

A feature has the common keys ``id``, ``kind``, ``t_start``, ``t_end`` [s], ``approved`` (None,
True or False), ``score`` in [0, 1], ``optional`` (ground truth only), ``parent`` (the id of the
phase this feature is a detail of, None for a phase; ``features.nesting``) and ``fields``, a
mapping with the kind's extra keys exactly as the contract names them (``position``,
``surface``/``distance``, ``threshold``/``max_speed``, ``speed``, ``axis``/``rate``,
``acceleration``, ``direction``, ``frequency``/``amplitude``, ``orientation``/``tolerance``,
``axis``/``direction``/``tolerance``) plus any additional figures a detector reports. Vectors are
plain lists of floats so that a ``Feature`` maps one-to-one onto its JSON object.

This module knows no kind: the detectors, the ground truth and the files all build on it
(``features.io`` reads and writes whole files).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

FORMAT = "tacit.features"
VERSION = 1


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
