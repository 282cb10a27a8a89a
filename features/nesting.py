"""Phases and their details: the ``parent`` of every feature (docs/formats.md).

Every feature is reported by its definition; nesting only orders what the oracle sees first. A
feature without a parent is a **phase**, what a person would name. The kinds that are always
phases: ``movement`` ("reach the tap"), ``intermediary_point`` ("hold it there"),
``surface_proximity`` ("wipe the table"), ``shaking`` ("shake it"), ``axis_hold`` ("keep it
upright") and ``constant_angular_velocity`` ("turn it", the pour). The other kinds describe how a
phase is done and are **details** when a phase may hold them (each kind's ``PARENTS``,
``features.kinds``):

- the ramps, straight pieces and speed bands of a motion (``accelerating``, ``decelerating``,
  ``constant_direction``, ``constant_speed``, ``speed_below``) belong to the ``movement`` they lie
  in; a ramp may also belong to a halt (``intermediary_point``: the object settling into it or
  leaving it, while its speed is already below ``v_rest``);
- an ``orientation_hold`` belongs to a longer ``axis_hold`` it lies in (the upright carry held
  the whole orientation for a while).

A phase contains a detail when the detail lies inside the phase's interval widened by ``SLACK``
at either end (a ramp's smoothing may start it a little before the movement's first moving
sample); an axis hold must also be longer than the orientation hold. A detail in several phases
takes the shortest that contains it (the earliest on a tie); one that no phase contains takes
the phase holding the largest share of it, at least ``INSIDE``. A
feature of a detail kind that lies in no phase is a phase itself: nothing is hidden. Nesting is
one level deep: the parent kinds are never details.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace
from typing import Any

from tacit.features.feature import Feature
from tacit.features.kind import registry

INSIDE = 0.5  # [1] share of a detail's duration that lies inside its phase ...
SLACK = 0.2  # [s] ... widened by this at either end (a rest's edge is read where the smoothed
# speed crosses v_rest, a ramp's where its rate does: they differ by a fraction of the window)


def parent_kinds() -> dict[str, tuple[str, ...]]:
    """Detail kind -> the phase kinds it may belong to (each kind's ``PARENTS``)."""
    return {name: kind.PARENTS for name, kind in registry().items() if kind.PARENTS}


def parents(items: Sequence[tuple[str, str, float, float]]) -> list[str | None]:
    """The parent id (or None) of each ``(id, kind, t_start, t_end)`` in ``items``."""
    kinds = registry()
    by_kind: dict[str, list[tuple[str, float, float]]] = {}
    for fid, kind, t0, t1 in items:
        by_kind.setdefault(kind, []).append((fid, t0, t1))
    out: list[str | None] = []
    for _fid, kind, t0, t1 in items:
        own = max(t1 - t0, 1e-9)
        ranked = []
        detail = kinds.get(kind)
        for parent_kind in detail.PARENTS if detail is not None else ():
            for pid, p0, p1 in by_kind.get(parent_kind, ()):
                length = p1 - p0
                share = (min(t1, p1 + SLACK) - max(t0, p0 - SLACK)) / own
                if share < INSIDE or (detail.LONGER and length <= t1 - t0):
                    continue
                # containing phases first (the shortest, the earliest), then the largest share
                contained = share >= 1.0 - 1e-9
                ranked.append((not contained, 0.0 if contained else -share, length, p0, pid))
        out.append(min(ranked)[-1] if ranked else None)
    return out


def nest(features: Iterable[Feature]) -> list[Feature]:
    """``features`` with their ``parent`` set (ids must be assigned)."""
    features = list(features)
    ids = parents([(f.id, f.kind, f.t_start, f.t_end) for f in features])
    return [replace(f, parent=p) for f, p in zip(features, ids, strict=True)]


def nest_dicts(features: list[dict[str, Any]]) -> None:
    """Set ``parent`` in place on feature objects of a features document."""
    items = [(f["id"], f["kind"], f["t_start"], f["t_end"]) for f in features]
    for f, p in zip(features, parents(items), strict=True):
        f["parent"] = p


def children(features: Sequence[Any], parent_id: str) -> list[Any]:
    """The details of the phase ``parent_id`` (features or dicts), in file order."""
    return [f for f in features if _get(f, "parent") == parent_id]


def phases(features: Sequence[Any]) -> list[Any]:
    """The features without a parent (features or dicts), in file order."""
    return [f for f in features if _get(f, "parent") is None]


def _get(f: Any, key: str) -> Any:
    return f.get(key) if isinstance(f, dict) else getattr(f, key)
