"""The oracle's decisions applied to a features document, as ``tacit approve`` applies them
without asking (``features.approve`` has the interactive session, ``features.oracle`` the page).

``accept_all`` first, then kinds (``accept_kinds``/``reject_kinds``), then ids
(``accept``/``reject``): the more specific decision wins. An id or kind named on both sides, an
id not in the file or a name that is not a feature kind is an ``InputError``.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable

from tacit.core.errors import InputError
from tacit.features.kind import names
from tacit.features.schemas import validate_features


def apply_decisions(
    doc: dict,
    accept_all: bool = False,
    accept: Iterable[str] = (),
    reject: Iterable[str] = (),
    accept_kinds: Iterable[str] = (),
    reject_kinds: Iterable[str] = (),
    where: str = "features",
) -> dict:
    """A copy of ``doc`` with the decisions applied (see the module docstring)."""
    validate_features(doc, where)
    accept, reject = list(accept), list(reject)
    accept_kinds, reject_kinds = list(accept_kinds), list(reject_kinds)
    ids = {f["id"] for f in doc["features"]}
    for name in accept_kinds + reject_kinds:
        if name not in names():
            raise InputError(
                f"unknown feature kind {name!r}: expected one of {', '.join(names())}", where
            )
    for fid in accept + reject:
        if fid not in ids:
            raise InputError(f"no feature with id {fid!r} in the file", where)
    for both, what in (
        (set(accept) & set(reject), "id"),
        (set(accept_kinds) & set(reject_kinds), "kind"),
    ):
        if both:
            raise InputError(f"{what} {sorted(both)[0]!r} is both accepted and rejected", where)
    out = copy.deepcopy(doc)
    for f in out["features"]:
        if accept_all:
            f["approved"] = True
        if f["kind"] in accept_kinds:
            f["approved"] = True
        if f["kind"] in reject_kinds:
            f["approved"] = False
        if f["id"] in accept:
            f["approved"] = True
        if f["id"] in reject:
            f["approved"] = False
    return out


def counts(doc: dict) -> tuple[int, int, int]:
    """(approved, rejected, undecided) feature counts."""
    values = [f["approved"] for f in doc["features"]]
    return values.count(True), values.count(False), sum(v is None for v in values)
