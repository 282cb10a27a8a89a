"""The summary of ``tacit batch`` over the set: ``summary.json``, ``results.csv`` and
``f1.png`` from the demos' records (docs/formats.md, Batch outputs), and reading them back."""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from tacit.core.errors import InputError
from tacit.core.fileio import atomic_open, read_json

if TYPE_CHECKING:
    from tacit.batch import BatchOptions

FORMAT = "tacit.batch"
VERSION = 1


def pooled_scores(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Per kind, the counts of every scored demo added up (``KindScore``, micro-averaged)."""
    from tacit.features.evaluate import KindScore
    from tacit.features.io import KINDS

    pooled = {k: KindScore(k) for k in KINDS}
    for r in records:
        for kind, s in (r.get("scores") or {}).items():
            pooled[kind].add(
                KindScore(
                    kind,
                    tp=s["tp"],
                    fp=s["fp"],
                    fn=s["fn"],
                    ignored=s["ignored"],
                    truth=s["truth"],
                    optional=s["optional_truth"],
                )
            )
    return pooled


def summarise(
    records: Sequence[Mapping[str, Any]],
    options: BatchOptions,
    dataset: str,
    out: str,
    memory: Mapping[str, float],
    reused: int,
) -> dict[str, Any]:
    """The ``summary.json`` document (docs/formats.md, Batch outputs)."""
    from tacit.features.evaluate import total

    ok = [r for r in records if r["status"] == "ok"]
    scored = [r for r in ok if r.get("scores")]
    pooled = pooled_scores(scored)
    rows = [_row(r) for r in records]
    doc: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "dataset": dataset,
        "out": out,
        "options": options.to_dict(),
        "demos": {
            "total": len(records),
            "ok": len(ok),
            "failed": len(records) - len(ok),
            "scored": len(scored),
            "reused": reused,
        },
        "kinds": {k: s.to_dict(details=False) for k, s in pooled.items()},
        "total": total(pooled).to_dict(details=False),
        "failed": [
            {"demo": r["demo"], "error": r["error"]} for r in records if r["status"] != "ok"
        ],
        "rows": rows,
        "workers": {"count": len(memory), "peak_memory_mb": dict(memory)},
    }
    if options.reconstruct:
        recs = [r["reconstruction"] for r in ok if r.get("reconstruction")]
        doc["reconstruction"] = {
            "demos": len(recs),
            "held": sum(r["held"] for r in recs),
            "total": sum(r["total"] for r in recs),
            "all_held": sum(r["held"] == r["total"] for r in recs),
        }
    return doc


def _row(r: Mapping[str, Any]) -> dict[str, Any]:
    """One demo's line of the summary (and of results.csv)."""
    from tacit.features.evaluate import total

    row: dict[str, Any] = {
        "demo": r["demo"],
        "status": r["status"],
        "reused": bool(r.get("reused", False)),
        "seconds": r.get("seconds"),
        "features": r.get("features"),
    }
    if r.get("scores"):
        t = total(pooled_scores([r])).to_dict(details=False)
        row.update({k: t[k] for k in ("truth", "tp", "fp", "fn", "ignored")})
        row.update({k: t[k] for k in ("precision", "recall", "f1")})
        row["kinds"] = {
            k: {n: s[n] for n in ("tp", "fp", "fn", "f1")}
            for k, s in r["scores"].items()
            if s["tp"] or s["fp"] or s["fn"]
        }
    if r.get("reconstruction"):
        row["held"] = r["reconstruction"]["held"]
        row["constraints"] = r["reconstruction"]["total"]
        row["missed"] = r["reconstruction"]["missed"]
    if r["status"] != "ok":
        row["error"] = r.get("error")
    return row


CSV_COLUMNS = (
    "demo",
    "status",
    "seconds",
    "features",
    "truth",
    "tp",
    "fp",
    "fn",
    "ignored",
    "precision",
    "recall",
    "f1",
    "held",
    "constraints",
    "error",
)


def write_results_csv(path: str | os.PathLike, rows: Sequence[Mapping[str, Any]]) -> None:
    """One line per demo (``CSV_COLUMNS``; empty where a figure does not apply)."""
    with atomic_open(path, "w", encoding="utf-8", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for row in rows:
            writer.writerow(["" if row.get(c) is None else row[c] for c in CSV_COLUMNS])


def plot_f1(path: str | os.PathLike, summary: Mapping[str, Any]) -> None:
    """Bars of precision, recall and F1 per kind over the set (kinds with truth or detections)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    kinds = [k for k, s in summary["kinds"].items() if s["truth"] or s["tp"] or s["fp"] or s["fn"]]
    fig, ax = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    x = np.arange(len(kinds))
    for j, (key, colour) in enumerate(
        (("precision", "#9ecae1"), ("recall", "#fdae6b"), ("f1", "#31a354"))
    ):
        values = [100.0 * (summary["kinds"][k][key] or 0.0) for k in kinds]
        ax.bar(x + (j - 1) * 0.27, values, 0.27, label=key if key != "f1" else "F1", color=colour)
    for i, k in enumerate(kinds):
        ax.text(i, 102, f"n={summary['kinds'][k]['truth']}", ha="center", fontsize=7)
    ax.set_xticks(x, [k.replace("_", "\n") for k in kinds], fontsize=7)
    ax.set_ylim(0, 110)
    ax.set_ylabel("[%]")
    d = summary["demos"]
    ax.set_title(f"{d['scored']} scored demos of {d['total']} ({d['failed']} failed)")
    ax.legend(loc="lower right", fontsize=8)
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=110)
    plt.close(fig)


def read_summary(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``summary.json`` (for tools and tests)."""
    doc = read_json(path)
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"expected a JSON object with format '{FORMAT}'", str(path))
    return doc
