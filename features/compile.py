"""Approved features + the demonstration -> the task spec (the latent task representation).

Only features with ``approved: true`` are used. Each becomes one constraint:

==============================  ==================  ============================================
feature kind                    constraint kind     fields
==============================  ==================  ============================================
``intermediary_point``          ``waypoint``        ``position``; ``tolerance`` from the config;
                                                    ``orientation`` (+ ``orientation_tolerance``)
                                                    when an approved ``orientation_hold`` covers
                                                    at least ``cover_fraction`` of the dwell
``surface_proximity``           ``surface_contact`` ``plane`` of the feature's surface in the
                                                    file's ``surfaces``; ``offset`` = its
                                                    measured ``distance``; ``path``: the demo
                                                    resampled at ``path_rate``, projected onto
                                                    the plane at ``offset``
``speed_below``                 ``speed_limit``     ``max_speed`` = the feature's ``threshold``
``constant_speed``              ``constant_speed``  ``speed``, ``tolerance``
``orientation_hold``            ``orientation_hold`` ``orientation``, ``tolerance``
``constant_angular_velocity``   ``angular_velocity`` ``axis``, ``rate`` + tolerances
``constant_direction``          ``direction``       ``direction``, ``tolerance``
``shaking``                     ``shaking``         ``frequency``, ``amplitude``, ``axis`` (the
                                                    feature's, else the main axis of the demo's
                                                    detrended motion in the interval)
==============================  ==================  ============================================

``accelerating``/``decelerating`` have no constraint kind; approved ones are reported in the
notes and left out. Tolerances a feature does not carry come from the file's ``parameters``
(the detector configuration used), else from the defaults of ``features.config``.

Times in the spec are seconds from the first demo sample; feature intervals are clipped to the
demonstration. ``start``/``goal`` are the mean pose over the first/last ``end_window`` of the
demo, ``duration`` its length.

Constraints of one kind whose intervals overlap by at least ``min_overlap`` are merged into one
over the union of the intervals (values weighted by interval length; a speed limit keeps the
largest limit, so that the demonstration itself satisfies it). Overlaps that cannot both hold
are an ``InputError`` naming both feature ids: waypoints more than ``merge_distance`` apart,
constant speeds, directions, orientations or angular velocities outside each other's
tolerance, shakes whose frequencies differ by more than ``shaking_frequency_tolerance``, and a
speed limit below an overlapping constant speed.

What each kind does here (its fields, how drafts of it merge and when they contradict) lives in
its module of ``features.constraints``; this module only walks the features, groups the
overlapping drafts of each kind and names the contradictions.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.fileio import read_json
from tacit.core.trajectory import Trajectory
from tacit.features.constraints import KINDS
from tacit.features.constraints.base import (
    CompileConfig,
    CompileContext,
    Contradiction,
    Draft,
    overlap,
    rounded,
    unit,
)
from tacit.features.constraints.shaking import shaking_axis
from tacit.features.schemas import validate_features
from tacit.features.spec import SpecPose, TaskSpec

__all__ = [
    "FEATURE_TO_CONSTRAINT",
    "KIND_ORDER",
    "CompileConfig",
    "compile_features",
    "compile_file",
    "resolve_demo",
    "shaking_axis",
]

FEATURE_TO_CONSTRAINT = {cls.feature: name for name, cls in KINDS.items()}
KIND_ORDER = list(KINDS)


# ----- entry points ------------------------------------------------------------------------
def compile_file(
    features_path: str | os.PathLike,
    demo_path: str | os.PathLike | None = None,
    config: CompileConfig | None = None,
    read_options: Any = None,
    notes: list[str] | None = None,
) -> tuple[TaskSpec, list[str]]:
    """Read a features file and its demo (``demo`` field, relative to the file; or ``demo_path``
    read with ``read_options``, a ``perception.readers.ReadOptions``; see ``read_features_demo``).

    Returns the spec and human-readable notes (features left out, and why).
    """
    features_path = Path(features_path)
    doc = read_json(features_path)
    validate_features(doc, str(features_path))
    demo = read_features_demo(doc, features_path, demo_path, read_options, notes)
    offset = (doc.get("parameters") or {}).get("tool_offset")
    if offset is not None:  # detect moved the reference point on load: the spec follows it
        demo = demo.with_tool_offset(offset)
    return compile_features(doc, demo, config, where=str(features_path))


def read_features_demo(
    doc: dict,
    features_path: Path,
    override: str | os.PathLike | None = None,
    options: Any = None,
    notes: list[str] | None = None,
) -> Trajectory:
    """The demonstration of a features file, read as ``detect`` read it.

    ``override`` (``--demo``) is read with ``options`` (the command's reader flags); without it,
    the file's ``demo`` is read with the reader options detect recorded in
    ``parameters.reader``, and reader flags on the command line are refused: the features
    were found in the demo as detect read it.
    """
    from tacit.perception.readers import ReadOptions, read_demo

    path = resolve_demo(doc, features_path, override)
    if override is not None:
        return read_demo(path, options, notes)
    if options is not None and options.given():
        from tacit.perception.readers import FLAGS

        raise InputError(
            "reader flags apply to --demo; the features file's demo is read with the options "
            "detect recorded (parameters.reader)",
            FLAGS[options.given()[0]],
        )
    recorded = (doc.get("parameters") or {}).get("reader")
    where = f"{features_path}: $.parameters.reader"
    return read_demo(path, ReadOptions.from_parameters(recorded, where), notes)


def resolve_demo(doc: dict, features_path: Path, override: str | os.PathLike | None = None) -> Path:
    """The demo file: ``override`` if given, else the file's ``demo`` relative to the file."""
    if override is not None:
        return Path(override)
    if not doc.get("demo"):
        raise InputError(
            "the features file names no demonstration ('demo'): pass --demo DEMO.csv",
            f"{features_path}: $.demo",
        )
    demo = Path(doc["demo"])
    return demo if demo.is_absolute() else features_path.parent / demo


def compile_features(
    doc: dict,
    demo: Trajectory,
    config: CompileConfig | None = None,
    where: str = "features",
) -> tuple[TaskSpec, list[str]]:
    """The task spec of the approved features of ``doc`` over the demonstration ``demo``."""
    config = config or CompileConfig()
    validate_features(doc, where)
    demo = demo.reject_glitches()
    if len(demo) < 2 or demo.duration <= 0:
        raise InputError("the demonstration needs at least 2 samples over time", demo.source)
    t0 = float(demo.t[0])
    duration = rounded(demo.duration)
    ctx = CompileContext(
        demo=demo,
        t0=t0,
        surfaces={s["id"]: s for s in doc.get("surfaces", [])},
        parameters=doc.get("parameters") or {},
        config=config,
        where=where,
    )
    notes: list[str] = []

    drafts: list[Draft] = []
    left_out: dict[str, list[str]] = {}
    for i, feature in enumerate(doc["features"]):
        if feature["approved"] is not True:
            continue
        here = f"{where}: $.features[{i}]"
        kind = FEATURE_TO_CONSTRAINT.get(feature["kind"])
        if kind is None:
            left_out.setdefault(feature["kind"], []).append(feature["id"])
            continue
        t_start = rounded(max(feature["t_start"] - t0, 0.0))
        t_end = rounded(min(feature["t_end"] - t0, demo.duration))
        if t_end < t_start or feature["t_end"] < t0 or feature["t_start"] - t0 > demo.duration:
            raise InputError(
                f"interval [{feature['t_start']:g}, {feature['t_end']:g}] s lies outside the "
                f"demonstration [{t0:g}, {t0 + demo.duration:g}] s ({demo.source})",
                here,
            )
        t_end = min(t_end, duration)
        if t_end <= t_start:
            raise InputError(
                f"expected an interval of positive length inside the demonstration, got "
                f"[{feature['t_start']:g}, {feature['t_end']:g}] s",
                here,
            )
        draft = Draft(kind, t_start, t_end, [feature["id"]], [i])
        draft.fields = KINDS[kind].from_feature(feature, draft, ctx)
        drafts.append(draft)

    for kind, ids in left_out.items():
        notes.append(f"{kind} has no constraint kind; left out {len(ids)}: {', '.join(ids)}")

    merged: list[Draft] = []
    for kind, cls in KINDS.items():
        same = [d for d in drafts if d.kind == kind]
        for key in dict.fromkeys(cls.group_key(d.fields) for d in same):
            group = [d for d in same if cls.group_key(d.fields) == key]
            merged += _merge(group, ctx, doc)
    for cls in KINDS.values():
        found = cls.relate(merged, config)
        if found is not None:
            raise _contradiction(found, where, doc)

    counters: dict[str, int] = {}
    constraints = []
    merged.sort(key=lambda d: (d.t_start, KIND_ORDER.index(d.kind), d.t_end))
    for d in merged:
        counters[d.kind] = counters.get(d.kind, 0) + 1
        cid = f"{d.kind}_{counters[d.kind]}"
        constraints.append(
            KINDS[d.kind](id=cid, t_start=d.t_start, t_end=d.t_end, source=d.source, **d.fields)
        )
    start, goal = _end_poses(demo, config.end_window)
    if not constraints:
        notes.append("no approved feature: the spec holds only start, goal and duration")
    return TaskSpec(duration, start, goal, tuple(constraints)), notes


def _end_poses(demo: Trajectory, window: float) -> tuple[SpecPose, SpecPose]:
    def mean_pose(mask: np.ndarray) -> SpecPose:
        position = demo.position[mask].mean(axis=0)
        quat = Rotation.from_quat(demo.quat[mask]).mean().as_quat()
        quat = quat if quat[3] >= 0 else -quat
        return SpecPose(rounded(position), unit(quat))

    first = demo.t <= demo.t[0] + window
    last = demo.t >= demo.t[-1] - window
    return mean_pose(first), mean_pose(last)


# ----- merging and contradictions ----------------------------------------------------------
def _merge(drafts: list[Draft], ctx: CompileContext, doc: dict) -> list[Draft]:
    """Merge overlapping drafts of one kind (and group): chains overlapping by at least
    ``min_overlap`` become one draft over their union, after a pairwise contradiction test."""
    config = ctx.config
    cls = KINDS[drafts[0].kind] if drafts else None
    drafts = sorted(drafts, key=lambda d: (d.t_start, d.t_end))
    groups: list[list[Draft]] = []
    for d in drafts:
        if groups and max(g.t_end for g in groups[-1]) - d.t_start >= config.min_overlap:
            for other in groups[-1]:
                if overlap(other, d) >= config.min_overlap:
                    why = cls.conflict(other.fields, d.fields, config)
                    if why:
                        raise _contradiction(Contradiction(other, d, why), ctx.where, doc)
            groups[-1].append(d)
        else:
            groups.append([d])
    out = []
    for group in groups:
        if len(group) == 1:
            out.append(group[0])
            continue
        merged = Draft(
            group[0].kind,
            min(d.t_start for d in group),
            max(d.t_end for d in group),
            [s for d in group for s in d.source],
            [i for d in group for i in d.index],
        )
        merged.fields = cls.combine(group, merged, ctx)
        out.append(merged)
    return out


def _contradiction(found: Contradiction, where: str, doc: dict) -> InputError:
    def name(d: Draft) -> str:
        f = doc["features"][d.index[0]]
        return f"{f['id']} ({f['kind']}, {f['t_start']:g}-{f['t_end']:g} s)"

    a, b = found.a, found.b
    return InputError(
        f"contradicting approved features {name(a)} and {name(b)}: {found.why}; reject one of them",
        f"{where}: $.features[{a.index[0]}], $.features[{b.index[0]}]",
    )
