"""Detection against ground truth with the contract's matching rule (docs/formats.md).

Per kind, a detection matches a true feature when their time intersection-over-union is at least
``MIN_IOU`` = 0.5 (for ``intermediary_point`` also the positions lie within ``MAX_POSITION_ERROR``
= 5 cm). Matching is one-to-one: ``scipy.optimize.linear_sum_assignment`` on the admissible pairs
maximises first the number of matches with required truth, then the number of all matches, then
the summed IoU. Truth marked ``"optional": true`` costs nothing when missed; a detection matched
to it, or lying mostly (more than half its duration) inside an optional true interval of the same
kind, is neither a true nor a false positive ("ignored"). Every other detection is a false
positive and every unmatched required truth a false negative. The paper's "accuracy" is recall.

Clock times: a demo stamped with clock times is read from t = 0, and its features file keeps
the clock time of that 0 (``parameters.reader.time_origin``). ``align_truth`` puts labels on
the same axis: labels written in clock time (a first time of at least 1e8 s) or with their own
``time_origin`` are shifted by the difference; labels already from 0 are left as they are.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from tacit.features.detectors.common import interval_iou
from tacit.features.io import KINDS, Feature, FeatureSet

MIN_IOU = 0.5  # [1]
MAX_POSITION_ERROR = 0.05  # [m] intermediary points
MOSTLY_INSIDE = 0.5  # [1] fraction of a detection's duration inside optional truth


@dataclass(frozen=True)
class Match:
    detection: str  # id
    truth: str  # id
    iou: float
    optional: bool


@dataclass
class KindScore:
    """Counts for one kind; precision/recall/F1 are None where undefined (0/0)."""

    kind: str
    tp: int = 0
    fp: int = 0
    fn: int = 0
    ignored: int = 0  # detections matching (or mostly inside) optional truth
    truth: int = 0  # required true features
    optional: int = 0  # optional true features
    matches: list[Match] = field(default_factory=list)
    false_positives: list[str] = field(default_factory=list)
    false_negatives: list[str] = field(default_factory=list)

    @property
    def precision(self) -> float | None:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else None

    @property
    def recall(self) -> float | None:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else None

    @property
    def f1(self) -> float | None:
        d = 2 * self.tp + self.fp + self.fn
        return 2 * self.tp / d if d else None

    def add(self, other: KindScore) -> None:
        """Accumulate another demo's counts (for benchmarks)."""
        for name in ("tp", "fp", "fn", "ignored", "truth", "optional"):
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def to_dict(self, details: bool = True) -> dict:
        doc = {
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "ignored": self.ignored,
            "truth": self.truth,
            "optional_truth": self.optional,
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
        }
        if details:
            doc["matches"] = [m.__dict__ for m in self.matches]
            doc["false_positives"] = self.false_positives
            doc["false_negatives"] = self.false_negatives
        return doc


def _position(f: Feature) -> np.ndarray:
    return np.asarray(f.get("position", [np.nan] * 3), dtype=float).reshape(3)


def time_origin(features: FeatureSet) -> float | None:
    """The clock time [s] of t = 0 a features file records (``parameters.reader``), if any."""
    reader = (features.parameters or {}).get("reader") or {}
    value = reader.get("time_origin") if isinstance(reader, dict) else None
    return None if value is None else float(value)


def align_truth(truth: FeatureSet, origin: float | None) -> list[Feature]:
    """``truth``'s features on the time axis of a demo read from ``origin`` (the clock time
    of its t = 0, None: not shifted): labels in clock time (the first one at 1e8 s or later)
    or with their own ``time_origin`` are moved by the difference (module docstring)."""
    from dataclasses import replace

    from tacit.perception.readers.base import CLOCK_MIN

    features = list(truth.features)
    own = time_origin(truth)
    if own is None and features and min(f.t_start for f in features) >= CLOCK_MIN:
        own = 0.0  # written in clock time
    if own is None:
        return features
    shift = own - (origin or 0.0)
    if shift == 0.0:
        return features
    return [replace(f, t_start=f.t_start + shift, t_end=f.t_end + shift) for f in features]


def match_kind(kind: str, truth: Sequence[Feature], detected: Sequence[Feature]) -> KindScore:
    """Score the detections of one kind against the truth of that kind."""
    score = KindScore(kind)
    req = np.array([not f.optional for f in truth], dtype=bool)
    score.truth, score.optional = int(req.sum()), int((~req).sum())
    if not detected:
        score.fn = score.truth
        score.false_negatives = [f.id for f, r in zip(truth, req, strict=True) if r]
        return score
    d_int = np.array([[f.t_start, f.t_end] for f in detected], dtype=float)
    t_int = np.array([[f.t_start, f.t_end] for f in truth], dtype=float).reshape(-1, 2)
    iou = interval_iou(d_int, t_int)
    ok = iou >= MIN_IOU - 1e-12
    if kind == "intermediary_point" and len(truth):
        dp = np.stack([_position(f) for f in detected])
        tp_ = np.stack([_position(f) for f in truth])
        dist = np.linalg.norm(dp[:, None, :] - tp_[None, :, :], axis=-1)
        ok &= dist <= MAX_POSITION_ERROR
    matched_d = np.zeros(len(detected), bool)
    matched_t = np.zeros(len(truth), bool)
    if ok.any():
        # lexicographic: a required match outweighs any number of other matches and IoUs, a
        # match any sum of IoUs (with k possible matches: k + 1 > k + k / (k + 1) > 1 > sum iou)
        k = min(ok.shape) + 1.0
        weight = np.where(ok, k * req[None, :] + 1.0 + iou / k, 0.0)
        rows, cols = linear_sum_assignment(weight, maximize=True)
        for r, c in zip(rows, cols, strict=True):
            if not ok[r, c]:
                continue
            matched_d[r] = matched_t[c] = True
            score.matches.append(
                Match(detected[r].id, truth[c].id, float(iou[r, c]), bool(not req[c]))
            )
            if req[c]:
                score.tp += 1
            else:
                score.ignored += 1
    opt = ~req
    for i in np.flatnonzero(~matched_d):
        d0, d1 = d_int[i]
        dur = d1 - d0
        if opt.any():
            inside = np.clip(
                np.minimum(d1, t_int[opt, 1]) - np.maximum(d0, t_int[opt, 0]), 0.0, None
            )
            frac = (
                inside.sum() / dur
                if dur > 0
                else float(np.any((t_int[opt, 0] <= d0) & (d0 <= t_int[opt, 1])))
            )
            if frac > MOSTLY_INSIDE:
                score.ignored += 1
                continue
        score.fp += 1
        score.false_positives.append(detected[i].id)
    missed = req & ~matched_t
    score.fn = int(missed.sum())
    score.false_negatives = [truth[j].id for j in np.flatnonzero(missed)]
    return score


def evaluate(
    truth: Iterable[Feature], detected: Iterable[Feature], kinds: Sequence[str] = KINDS
) -> dict[str, KindScore]:
    """Per-kind scores of ``detected`` against ``truth`` (both lists of ``Feature``)."""
    truth, detected = list(truth), list(detected)
    return {
        k: match_kind(k, [f for f in truth if f.kind == k], [f for f in detected if f.kind == k])
        for k in kinds
    }


def total(scores: dict[str, KindScore]) -> KindScore:
    out = KindScore("all")
    for s in scores.values():
        out.add(s)
    return out


def _pct(x: float | None) -> str:
    return "   -  " if x is None else f"{100.0 * x:5.1f} %"


def confusion_table(score: KindScore) -> str:
    """A 2x2 confusion matrix like the paper's Tables 1-6 (true negatives are not defined)."""
    w = 10
    lines = [
        f"{score.kind}: {score.truth} true ({score.optional} optional)",
        f"{'':>22}{'actual +':>{w}}{'actual -':>{w}}",
        f"{'predicted +':>22}{score.tp:>{w}}{score.fp:>{w}}",
        f"{'predicted -':>22}{score.fn:>{w}}{'-':>{w}}",
        f"  precision {_pct(score.precision)}  recall {_pct(score.recall)}  "
        f"F1 {_pct(score.f1)}  ignored (optional truth) {score.ignored}",
    ]
    return "\n".join(lines)


def summary_table(scores: dict[str, KindScore]) -> str:
    """One row per kind: TP FP FN precision recall F1."""
    head = (
        f"{'kind':<27}{'TP':>5}{'FP':>5}{'FN':>5}{'ign':>5}{'precision':>11}{'recall':>9}{'F1':>9}"
    )
    rows = [head, "-" * len(head)]
    for s in list(scores.values()) + [total(scores)]:
        rows.append(
            f"{s.kind:<27}{s.tp:>5}{s.fp:>5}{s.fn:>5}{s.ignored:>5}"
            f"{_pct(s.precision):>11}{_pct(s.recall):>9}{_pct(s.f1):>9}"
        )
    return "\n".join(rows)


def report(scores: dict[str, KindScore]) -> str:
    """Confusion tables of every kind that has truth or detections, then the summary."""
    parts = [confusion_table(s) for s in scores.values() if s.truth or s.optional or s.tp or s.fp]
    return "\n\n".join(parts + [summary_table(scores)])


def to_json(scores: dict[str, KindScore]) -> dict:
    return {
        "kinds": {k: s.to_dict() for k, s in scores.items()},
        "total": total(scores).to_dict(details=False),
    }


def truth_oracle(
    truth: Sequence[Feature], detected: Sequence[Feature], kinds: Iterable[str] | None = None
) -> tuple[list[str], list[str]]:
    """The user's answers, played by the ground truth: ``(accepted, rejected)`` detection ids.

    A detection is accepted when it matches (the contract's rule, :func:`evaluate`) a true
    feature that the truth does not reject (``approved`` not false) of a kind in ``kinds``
    (default every kind); every other detection is rejected.
    """
    wanted = set(KINDS if kinds is None else kinds)
    scores = evaluate(truth, detected)
    approved = {f.id for f in truth if f.approved is not False}
    matched = {m.detection for s in scores.values() for m in s.matches if m.truth in approved}
    accept = [f.id for f in detected if f.id in matched and f.kind in wanted]
    chosen = set(accept)
    return accept, [f.id for f in detected if f.id not in chosen]
