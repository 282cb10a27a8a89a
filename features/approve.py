"""The oracle: the user approves or rejects detected features (docs/formats.md).

Decisions set each feature's ``approved`` to ``true`` or ``false`` (``null``: not judged yet);
every other field of the file is kept as it was. Two ways:

- ``apply_decisions``: ``accept_all`` first, then kinds (``accept_kinds``/``reject_kinds``), then
  ids (``accept``/``reject``): the more specific decision wins. An id or kind named on both
  sides, an id not in the file or a name that is not a feature kind is an ``InputError``.
- ``Session`` (interactive): walks the phases (features without a ``parent``,
  ``features.nesting``) in file order, each while it or one of its details is undecided,
  printing kind, interval, key figures, its details' count and the path of a small PNG plot of
  what its definition measures (``features.measure``), and reads one answer per line from a
  text stream: ``y`` accept, ``n`` reject, ``a`` accept this and every undecided feature of its
  kind, ``r`` reject them, ``o`` open the phase's details (asked about in turn with the same
  answers, ``b`` going back to the phases; the phase is asked again after, when undecided),
  ``t`` change this feature's tolerance and re-run its detector (``speed_below`` threshold,
  ``constant_speed`` +-%, ``constant_angular_velocity`` axis and rate tolerances,
  ``orientation_hold``, ``axis_hold`` (the cone's half-angle) and ``constant_direction``
  tolerances), ``q`` quit (the rest stay undecided), ``?`` help. End of input is ``q``.
  Approving a phase approves none of its details. A file without ``parent`` keys is nested
  on the fly.

Re-detection (the paper leaves "constant" tolerances to the oracle, per interval) runs the
kind's detector on the whole demonstration with the new setting and keeps the detections that
overlap the candidate's interval: they replace the candidate in the file (ids ``<id>.t<n>``,
undecided, carrying the tolerance used) and are asked about next. When nothing is found the
candidate stays as it was. The document is nested again after a replacement (a replaced
phase's details move to what replaced it). ``replace_feature`` is that step, shared with the
oracle page (``features.oracle``).
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from tacit.core.errors import InputError
from tacit.features.decisions import apply_decisions, counts  # noqa: F401 - the verb's own
from tacit.features.kind import Tolerance, registry
from tacit.features.nesting import nest_dicts
from tacit.features.schemas import validate_features


# ----- key figures -------------------------------------------------------------------------
def key_figures(feature: dict) -> str:
    """The figures that decide a feature of this kind, in the user's units (the kind's own,
    ``FeatureKind.key_figures``), then its score."""
    kind = registry().get(feature["kind"])
    parts = [] if kind is None else kind.key_figures(feature)
    if feature.get("score") is not None:
        parts.append(f"score {feature.get('score'):.2f}")
    return ", ".join(parts)


# ----- tolerances ----------------------------------------------------------------------------
def tolerances() -> dict[str, tuple[Tolerance, ...]]:
    """Kind -> the settings the oracle may change for it (each kind's ``TOLERANCES``)."""
    return {name: kind.TOLERANCES for name, kind in registry().items() if kind.TOLERANCES}


# (demo, feature, {section: {key: value}}, parameters, surfaces) -> re-detected feature dicts
Redetect = Callable[[Any, dict, dict, dict, list], list[dict]]


def detection_config(parameters: dict, changes: dict):
    """The file's detector configuration (defaults where it is silent) with ``changes``."""
    from tacit.features.config import DetectionConfig

    base = {}
    known = DetectionConfig().to_dict()
    for section, table in (parameters or {}).items():
        if section in known and isinstance(table, dict):
            base[section] = {k: v for k, v in table.items() if k in known[section]}
    for section, table in changes.items():
        base.setdefault(section, {}).update(table)
    return DetectionConfig.from_dict(base, "parameters")


def redetect(demo, feature: dict, changes: dict, parameters: dict, surfaces: list) -> list[dict]:
    """Run ``feature``'s detector on ``demo`` with ``changes``; detections overlapping it."""
    from tacit.features.detect import DETECTORS
    from tacit.features.detectors.signals import prepare

    config = detection_config(parameters, changes)
    found = DETECTORS[feature["kind"]](prepare(demo, config, recorded_rate(parameters)), config)
    out = []
    for f in found:
        d = f.to_dict()
        overlap = min(d["t_end"], feature["t_end"]) - max(d["t_start"], feature["t_start"])
        if d["kind"] == feature["kind"] and overlap > 0:
            out.append(d)
    return out


# ----- plots ----------------------------------------------------------------------------------
def plot_signals(demo, parameters: dict):
    """What the detectors saw: their smoothed signals."""
    from tacit.features.detectors.signals import prepare

    return prepare(demo, detection_config(parameters, {}), recorded_rate(parameters))


def recorded_rate(parameters: dict) -> float | None:
    """The resampling rate [Hz] detect used (``parameters.adapted.rate``), None if not recorded."""
    adapted = (parameters or {}).get("adapted")
    rate = adapted.get("rate") if isinstance(adapted, dict) else None
    return float(rate) if isinstance(rate, int | float) and not isinstance(rate, bool) else None


def with_recorded_offset(demo, parameters: dict, where: str = "features"):
    """``demo`` with the tool offset detect applied (``parameters.tool_offset``), if any."""
    offset = (parameters or {}).get("tool_offset")
    if offset is None:
        return demo
    if not (
        isinstance(offset, list)
        and len(offset) == 3
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in offset)
    ):
        raise InputError(
            f"expected 3 numbers (x, y, z) [m], got {offset!r}",
            f"{where}: $.parameters.tool_offset",
        )
    return demo.with_tool_offset(offset)


def plot_feature(
    feature: dict, signals, path: Path, surfaces: list | None = None, parameters: dict | None = None
) -> Path:
    """A small PNG of what the feature's definition measures (``features.measure``: distance to
    the surface for a contact, the angle for a hold, the speed for the speed kinds) around its
    interval, the interval shaded, the deciding limits drawn.

    ``signals``: what the detectors saw (``plot_signals``); ``surfaces``: the file's surfaces;
    ``parameters``: the file's detector parameters (the limits drawn).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from tacit.features.measure import measure

    m = measure(feature, signals, surfaces or [], detection_config(parameters or {}, {}))
    t0, t1 = feature["t_start"], feature["t_end"]
    fig, ax = plt.subplots(figsize=(6.0, 2.4), dpi=80, layout="constrained")
    try:
        ax.plot(m.t, m.y, color="C0", lw=1.2, label=m.quantity)
        ax.axvspan(t0, t1, color="C1", alpha=0.25, label=feature["kind"])
        for i, (name, value) in enumerate(m.lines.items()):
            ax.axhline(value, color=f"C{3 + i}", ls="--", lw=1, label=name)
        if m.band is not None:
            ax.fill_between([t0, t1], *m.band, color="C2", alpha=0.3, label="band")
        if m.ramp is not None:
            (a0, b0), (a1, b1) = m.ramp
            ax.plot([a0, a1], [b0, b1], color="C2", lw=1.5, label="mean rate")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{m.quantity} [{m.unit}]", fontsize=8)
        ax.set_title(f"{feature['id']}: {feature['kind']} {t0:.2f}-{t1:.2f} s", fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
        path.parent.mkdir(parents=True, exist_ok=True)
        from tacit.core.fileio import atomic_open

        with atomic_open(path, "wb") as handle:
            fig.savefig(handle, format="png")
    finally:
        plt.close(fig)
    return path


# ----- interactive -----------------------------------------------------------------------------
HELP = (
    "answers: y accept, n reject, a accept all of this kind, r reject all of this kind, "
    "t change tolerance and re-detect, o open the phase's details, b back to the phases, "
    "q quit (the rest stay undecided), ? help"
)


class Session:
    """An interactive approval session over a features document (see the module docstring).

    ``demo``: the demonstration ``Trajectory`` as read (None: no plots and no re-detection); the
    tool offset and resampling rate that detect recorded in ``parameters`` are applied to it;
    ``plots_dir``: where the PNGs go (None: no plots); ``redetect``: re-runs a detector
    (``features.approve.redetect`` by default; injectable for tests).
    """

    def __init__(
        self,
        doc: dict,
        stdin: TextIO,
        stdout: TextIO,
        demo=None,
        plots_dir: str | os.PathLike | None = None,
        redetect: Redetect | None = None,
        where: str = "features",
    ):
        validate_features(doc, where)
        self.doc = copy.deepcopy(doc)
        if any("parent" not in f for f in self.doc["features"]):
            nest_dicts(self.doc["features"])  # a file without parent keys: nested here
        self.stdin, self.stdout = stdin, stdout
        # what detect saw: the reference point moved by the recorded tool offset
        self.demo = (
            None if demo is None else with_recorded_offset(demo, doc.get("parameters"), where)
        )
        self.plots_dir = None if plots_dir is None else Path(plots_dir)
        self.redetect = redetect if redetect is not None else globals()["redetect"]
        self.where = where
        self._signals = None

    # -- io
    def say(self, text: str = "") -> None:
        self.stdout.write(text + "\n")
        self.stdout.flush()

    def ask(self, prompt: str) -> str | None:
        """One stripped line, or None at end of input."""
        self.stdout.write(prompt)
        self.stdout.flush()
        line = self.stdin.readline()
        if not line:
            self.stdout.write("\n")
            return None
        if not _isatty(self.stdin):
            self.stdout.write(line if line.endswith("\n") else line + "\n")  # readable logs
        return line.strip()

    # -- the walk
    def run(self) -> dict:
        """Walk the phases, opening details on ``o``; returns the edited document."""
        features = self.doc["features"]
        pending = sum(f["approved"] is None for f in features)
        n_phases = sum(f.get("parent") is None for f in features)
        self.say(
            f"{pending} undecided feature(s) in {n_phases} phase(s); details open with o. {HELP}"
        )
        self._walk(lambda f: f.get("parent") is None, phases=True)
        approved, rejected, undecided = counts(self.doc)
        self.say(f"approved {approved}, rejected {rejected}, undecided {undecided}")
        return self.doc

    def _details(self, f: dict) -> list[dict]:
        return [g for g in self.doc["features"] if g.get("parent") == f["id"]]

    def _walk(self, belongs: Callable[[dict], bool], phases: bool) -> str:
        """Ask about the features ``belongs`` selects, in file order (the list may change under
        ``t``); a phase is visited while it or one of its details is undecided. Returns ``q``
        when the user quit, ``b`` when they went back from details, else ``""``."""
        features = self.doc["features"]
        i = 0
        while i < len(features):
            f = features[i]
            details = self._details(f) if phases else []
            open_details = any(g["approved"] is None for g in details)
            if not belongs(f) or (f["approved"] is not None and not open_details):
                i += 1
                continue
            answer = self._ask_about(f, details, phases)
            if answer in ("q", "b"):
                return answer
            if answer in ("y", "n"):
                f["approved"] = answer == "y"
            elif answer in ("a", "r"):
                n = 0
                for g in features:
                    if g["kind"] == f["kind"] and g["approved"] is None:
                        g["approved"] = answer == "a"
                        n += 1
                word = "accepted" if answer == "a" else "rejected"
                self.say(f"  {word} {n} undecided {f['kind']} feature(s)")
            elif answer == "o":
                self.say(f"  {len(details)} detail(s) of {f['id']} (b: back to the phases)")
                if self._walk(lambda g, pid=f["id"]: g.get("parent") == pid, False) == "q":
                    return "q"
                self.say(f"  back to the phases at {f['id']}")
                if f["approved"] is None:
                    continue  # the phase itself is asked about again
            elif answer == "t":
                continue  # the feature (or what replaced it) is asked about again
            i += 1
        return ""

    def _ask_about(self, f: dict, details: list[dict], phase: bool) -> str:
        self.say("")
        where = "phase" if phase else f"detail of {f.get('parent')}"
        state = "" if f["approved"] is None else (" (approved)" if f["approved"] else " (rejected)")
        self.say(
            f"{f['id']}: {f['kind']} {f['t_start']:.2f}-{f['t_end']:.2f} s "
            f"({f['t_end'] - f['t_start']:.2f} s), {where}{state}"
        )
        figures = key_figures(f)
        if figures:
            self.say(f"  {figures}")
        if details:
            undecided = sum(g["approved"] is None for g in details)
            kinds = sorted({g["kind"] for g in details})
            self.say(f"  {len(details)} detail(s), {undecided} undecided: {', '.join(kinds)}")
        plot = self._plot(f)
        if plot is not None:
            self.say(f"  plot: {plot}")
        keys = "y/n/a/r/t" + ("/o" if details else "") + ("" if phase else "/b") + "/q/?"
        while True:
            answer = self.ask(f"  accept? [{keys}] ")
            if answer is None:
                return "q"
            answer = answer.lower()[:1]
            if answer in ("y", "n", "a", "r", "q") or (answer == "o" and details):
                return answer
            if answer == "b" and not phase:
                return answer
            if answer == "t":
                if self._change_tolerance(f):
                    return "t"
                continue
            self.say(f"  {HELP}")

    def _plot(self, f: dict) -> Path | None:
        if self.plots_dir is None or self.demo is None:
            return None
        if self._signals is None:
            self._signals = plot_signals(self.demo, self.doc.get("parameters") or {})
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in f["id"])
        return plot_feature(
            f,
            self._signals,
            self.plots_dir / f"{safe}.png",
            self.doc.get("surfaces", []),
            self.doc.get("parameters") or {},
        )

    def _change_tolerance(self, f: dict) -> bool:
        """Ask for new settings, re-detect; True when ``f`` was replaced."""
        settings = tolerances().get(f["kind"])
        if not settings:
            kinds = ", ".join(tolerances())
            self.say(f"  {f['kind']} has no tolerance to change (those that do: {kinds})")
            return False
        if self.demo is None:
            self.say("  no demonstration loaded: cannot re-detect (pass --demo)")
            return False
        config = detection_config(self.doc.get("parameters") or {}, {})
        changes: dict[str, dict[str, float]] = {}
        for s in settings:
            current = f.get(s.field or s.key)
            if not isinstance(current, int | float):
                current = getattr(getattr(config, s.section), s.key)
            value = self._ask_number(f"  {s.label} [{s.unit}] (now {current / s.scale:g}): ")
            if value is False:
                return False
            if value is not None:
                changes.setdefault(s.section, {})[s.key] = value * s.scale
        if not changes:
            self.say("  unchanged")
            return False
        try:
            found = self.redetect(
                self.demo,
                f,
                changes,
                self.doc.get("parameters") or {},
                self.doc.get("surfaces", []),
            )
        except InputError as err:
            self.say(f"  cannot re-detect: {err}")
            return False
        if not found:
            self.say(
                f"  no {f['kind']} in {f['t_start']:.2f}-{f['t_end']:.2f} s with these "
                "settings; the candidate is unchanged"
            )
            return False
        self._replace(f, found, changes, settings)
        return True

    def _ask_number(self, prompt: str) -> float | None | bool:
        """A positive number, None for 'keep' (empty line), False at end of input."""
        while True:
            text = self.ask(prompt)
            if text is None:
                return False
            if not text:
                return None
            try:
                value = float(text)
            except ValueError:
                value = float("nan")
            if math.isfinite(value) and value > 0:
                return value
            self.say(f"  expected a positive number, got {text!r}")

    def _replace(self, f: dict, found: list[dict], changes: dict, settings) -> None:
        new = replace_feature(self.doc, f, found, changes, settings, self.where)
        names = ", ".join(f"{d['id']} ({d['t_start']:.2f}-{d['t_end']:.2f} s)" for d in new)
        self.say(f"  re-detected: {names} replace {f['id']}")


def replace_feature(
    doc: dict, f: dict, found: list[dict], changes: dict, settings, where: str = "features"
) -> list[dict]:
    """Put the re-detections ``found`` in place of ``f`` in ``doc`` (ids ``<id>.t<n>``,
    undecided, carrying the tolerance used), nest again and validate; the new features."""
    features = doc["features"]
    ids = {g["id"] for g in features}
    new = []
    n = 0
    for d in sorted(found, key=lambda d: d["t_start"]):
        n += 1
        while f"{f['id']}.t{n}" in ids:
            n += 1
        d = dict(d, id=f"{f['id']}.t{n}", approved=None)
        for s in settings:
            if s.field and s.section in changes and s.key in changes[s.section]:
                d[s.field] = changes[s.section][s.key]
        ids.add(d["id"])
        new.append(d)
    at = features.index(f)
    features[at : at + 1] = new
    nest_dicts(features)  # the new features' phase, and the details of a replaced phase
    validate_features(doc, where)
    return new


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def plots_dir_for(out: str | os.PathLike) -> Path:
    """Where the plots of an approval written to ``out`` go: ``<out stem>_plots/`` beside it."""
    out = Path(out)
    return out.parent / f"{out.stem}_plots"
