"""``tacit tune``: fit the detector settings of a config file to a labelled dataset.

What is tuned: per group of kinds (:func:`groups`, read off the kinds' ``TUNE`` and
``TUNE_GROUP``), the settings of ``features.config.DetectionConfig`` that define those kinds
alone (thresholds, tolerances, minimum durations: the kinds' own ``SETTINGS``).
``motion.v_rest`` is not tuned (every kind reads it: no single kind's F1 may move it), nor
``truth`` (labelling only).

The search is a coordinate (pattern) search on a grid: every setting's candidates are its
current value times :data:`FACTORS` (integers: plus :data:`INT_STEPS`), clipped to the
setting's bounds. Groups are tuned one after another, each setting in turn: every candidate
(the current configuration with that one setting changed) is scored on the training demos, and
the candidate with the best F1 of the group's kinds (TP/FP/FN pooled over the training demos)
wins; a tie keeps the current value (else the candidate nearest the start), so a setting moves
only when the data says so. ``rounds`` passes over all settings (default 3; a pass that changes
nothing ends the search); each pass centres the grids on the values so far, so a setting can
travel 0.5 ** rounds to 2 ** rounds times its start. Each step's evaluations are Dask tasks,
one per training demo (:func:`score_configs`, a pure function of a demo's files and the
candidate configurations; each worker keeps the demos it read, so a scene is segmented once per
worker).

Overfitting: the demos are split once (seeded) into training and held-out demos; the search
sees only the training demos, and the before / after F1 of both are reported.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from tacit.batch import DemoInputs
from tacit.core.errors import InputError, TacitError
from tacit.features.kind import Setting as KindSetting
from tacit.features.kind import registry

FACTORS = (0.5, 0.7, 0.85, 1.0, 1.2, 1.4, 2.0)  # [1] candidates: current value times these
INT_STEPS = (-2, -1, 0, 1, 2)  # integer settings: current value plus these


class Setting(KindSetting):
    """One tunable setting: ``section.key`` of ``DetectionConfig``, with its bounds (declared by
    the kinds, ``FeatureKind.TUNE``), and the grid of candidates around a value."""

    def candidates(self, value: float) -> list[float]:
        """The grid around ``value``, sorted, without repeats."""
        if isinstance(value, int):
            values = {int(min(max(value + d, self.low, 1), self.high)) for d in INT_STEPS}
            return sorted(values)
        values = {_round(min(max(value * f, self.low), self.high)) for f in FACTORS}
        return sorted(v for v in values if v > 0)


@dataclass(frozen=True)
class Group:
    """Kinds scored together and the settings that define them."""

    name: str
    kinds: tuple[str, ...]
    settings: tuple[Setting, ...]


def groups() -> tuple[Group, ...]:
    """The kinds' tune groups (``FeatureKind.TUNE_GROUP``, in the order of each group's first
    kind), each with its kinds and their settings (``FeatureKind.TUNE``, without repeats)."""
    kinds: dict[str, list[str]] = {}
    settings: dict[str, list[Setting]] = {}
    for name, kind in registry().items():
        kinds.setdefault(kind.tune_group, []).append(name)
        own = settings.setdefault(kind.tune_group, [])
        for s in kind.TUNE:
            setting = Setting(s.section, s.key, s.low, s.high)
            if setting not in own:
                own.append(setting)
    return tuple(Group(g, tuple(kinds[g]), tuple(settings[g])) for g in kinds if settings[g])


def __getattr__(name: str) -> Any:
    if name == "GROUPS":  # read off the registered kinds when asked for
        return groups()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _round(value: float) -> float:
    """Six significant digits: grid values that read well in a config file."""
    return float(f"{value:.6g}")


def groups_for(kinds: Sequence[str]) -> list[Group]:
    """The groups that score any of ``kinds``, in :func:`groups` order."""
    return [g for g in groups() if set(g.kinds) & set(kinds)]


# ----------------------------------------------------------------------------- the task


def _stamp(path: str | None) -> tuple | None:
    if path is None:
        return None
    st = os.stat(path)
    return (path, st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=256)
def _load(demo: tuple, scene: tuple | None, labels: tuple, source: str) -> tuple[Any, list, list]:
    """A demo's trajectory, surfaces and truth; cached per worker (keys carry mtime and size,
    and the reader options as JSON)."""
    import json

    from tacit.features.evaluate import align_truth
    from tacit.features.io import read_features
    from tacit.perception.readers import ReadOptions, read_recording

    surfaces = []
    if scene is not None:
        from tacit.perception.surfaces import load_scene

        surfaces = load_scene(scene[0])
    reader = ReadOptions.from_parameters(json.loads(source) or None, "reader flags")
    recording = read_recording(demo[0], reader)
    truth = align_truth(read_features(labels[0]), recording.t_origin)  # clock-time labels
    return recording.trajectory, surfaces, truth


def score_configs(
    inputs: DemoInputs,
    configs: Sequence[Mapping[str, Any]],
    kinds: Sequence[str],
    source: Mapping[str, Any] | None = None,
) -> list[dict[str, list[int]]]:
    """Per configuration (``DetectionConfig.to_dict()``), per kind: ``[tp, fp, fn]``.

    Detection as ``tacit detect`` runs it (the demo's own rate; the demo read with the reader
    options ``source``, ``ReadOptions.to_parameters()``), scored as ``tacit evaluate``.
    """
    import json

    from tacit.features.config import DetectionConfig
    from tacit.features.detect import detect_signals
    from tacit.features.detectors.signals import prepare
    from tacit.features.evaluate import evaluate

    traj, surfaces, truth = _load(
        _stamp(inputs.demo),
        _stamp(inputs.scene),
        _stamp(inputs.labels),
        json.dumps(dict(source or {}), sort_keys=True),
    )
    out = []
    for doc in configs:
        config = DetectionConfig.from_dict(dict(doc), "config")
        found = detect_signals(prepare(traj, config), surfaces, config)
        scores = evaluate(truth, found, kinds)
        out.append({k: [s.tp, s.fp, s.fn] for k, s in scores.items()})
    return out


# ----------------------------------------------------------------------------- the search


def f1(counts: Mapping[str, Sequence[int]], kinds: Sequence[str]) -> float | None:
    """F1 of the counts of ``kinds`` added up (None when there is nothing to score)."""
    tp = sum(counts[k][0] for k in kinds if k in counts)
    fp = sum(counts[k][1] for k in kinds if k in counts)
    fn = sum(counts[k][2] for k in kinds if k in counts)
    d = 2 * tp + fp + fn
    return 2 * tp / d if d else None


@dataclass
class Step:
    """One coordinate step: a setting, its candidates' F1, and the value kept."""

    setting: str
    group: str
    values: list[float]
    scores: list[float | None]
    before: float
    after: float


@dataclass
class TuneResult:
    start: dict[str, dict[str, Any]]  # the starting configuration (to_dict)
    tuned: dict[str, dict[str, Any]]  # the fitted configuration
    kinds: list[str]
    train: list[str]  # demo names
    held_out: list[str]
    before: dict[str, dict[str, list[int]]]  # "train"/"held_out" -> kind -> [tp, fp, fn]
    after: dict[str, dict[str, list[int]]]
    steps: list[Step] = field(default_factory=list)
    left_out: dict[str, str] = field(default_factory=dict)  # demo -> why it could not be used
    evaluations: int = 0  # detections run (demos x configurations)

    def changed(self) -> list[tuple[str, Any, Any]]:
        """``(section.key, start, tuned)`` of every setting that moved."""
        return [
            (f"{s}.{k}", self.start[s][k], v)
            for s, table in self.tuned.items()
            for k, v in table.items()
            if v != self.start[s][k]
        ]


def split(
    demos: Sequence[DemoInputs], holdout: float, seed: int
) -> tuple[list[DemoInputs], list[DemoInputs]]:
    """Seeded split into (training, held-out); at least one of each when ``holdout > 0``."""
    import numpy as np

    if not 0.0 <= holdout < 1.0:
        raise InputError(f"expected a fraction in [0, 1), got {holdout!r}", "--holdout")
    n = len(demos)
    k = 0 if holdout == 0 else min(n - 1, max(1, round(holdout * n)))
    order = np.random.default_rng(seed).permutation(n)
    held = sorted(int(i) for i in order[:k])
    train = sorted(int(i) for i in order[k:])
    return [demos[i] for i in train], [demos[i] for i in held]


def _with(config: Mapping[str, Mapping[str, Any]], setting: Setting, value: Any) -> dict:
    doc = {s: dict(t) for s, t in config.items()}
    doc[setting.section][setting.key] = value
    return doc


def _sum(per_demo: Sequence[Mapping[str, Sequence[int]]]) -> dict[str, list[int]]:
    total: dict[str, list[int]] = {}
    for counts in per_demo:
        for k, c in counts.items():
            t = total.setdefault(k, [0, 0, 0])
            for j in range(3):
                t[j] += c[j]
    return total


def evaluate_configs(
    client: Any,
    demos: Sequence[DemoInputs],
    configs: Sequence[Mapping[str, Any]],
    kinds: Sequence[str],
    desc: str,
    source: Mapping[str, Any] | None = None,
) -> tuple[list[list[dict[str, list[int]]] | None], dict[str, str]]:
    """Per demo, the counts of every configuration (one Dask task per demo), and the one-line
    error of every demo that failed (by name; its counts are None)."""
    from tacit.batch import _one_line
    from tacit.cluster import run_tasks

    per_demo: list[list[dict[str, list[int]]] | None] = [None] * len(demos)
    errors: dict[str, str] = {}
    tasks = [(d, list(configs), list(kinds), dict(source or {})) for d in demos]
    for i, result, error in run_tasks(client, _score_task, tasks, desc):
        if error is None and isinstance(result, str):
            errors[demos[i].name] = result  # the task's own one-line error
        elif error is not None:  # the worker died, or the cluster went away
            errors[demos[i].name] = _one_line(error)
        else:
            per_demo[i] = result
    return per_demo, errors


def _score_task(*args: Any) -> list[dict[str, list[int]]] | str:
    """``score_configs`` as a Dask task: a demo's failure comes back as its one-line error
    (``batch._one_line``) instead of an exception, so that no worker logs a traceback (as
    ``tacit batch`` keeps a demo's error in its record)."""
    from tacit.batch import _one_line

    try:
        return score_configs(*args)
    except Exception as err:  # noqa: BLE001 - every failure of one demo is that demo's alone
        return _one_line(err)


def _summed(per_demo: Sequence[list | None], n_configs: int) -> list[dict[str, list[int]]]:
    return [_sum([p[j] for p in per_demo if p is not None]) for j in range(n_configs)]


def tune(
    demos: Sequence[DemoInputs],
    start: Mapping[str, Mapping[str, Any]],
    kinds: Sequence[str],
    client: Any = None,
    holdout: float = 0.3,
    seed: int = 0,
    rounds: int = 3,
    log: Callable[[str], None] = lambda line: None,
    source: Mapping[str, Any] | None = None,
) -> TuneResult:
    """Coordinate search of the settings of ``kinds`` (module docstring); ``start`` is the
    starting ``DetectionConfig.to_dict()``; ``demos`` must all have labels; ``source``: the
    reader options every demo is read with (``ReadOptions.to_parameters()``)."""
    groups = groups_for(kinds)
    all_kinds = sorted({k for g in groups for k in g.kinds} | set(kinds))
    current = {s: dict(t) for s, t in start.items()}
    # the starting configuration on every demo: a demo that cannot be read is left out
    first, errors = evaluate_configs(client, demos, [current], all_kinds, "tune: start", source)
    if errors:
        log(f"left out {len(errors)} demo(s) that failed: {', '.join(errors)} (errors below)")
    usable = [d for d, r in zip(demos, first, strict=True) if r is not None]
    if len(usable) < (2 if holdout > 0 else 1):
        raise InputError(
            f"{len(usable)} usable labelled demo(s); tuning needs at least "
            f"{2 if holdout > 0 else 1} (training and held-out)",
            "DATASET",
        )
    start_counts = {d.name: r[0] for d, r in zip(demos, first, strict=True) if r is not None}
    train, held = split(usable, holdout, seed)
    result = TuneResult(
        start={s: dict(t) for s, t in start.items()},
        tuned=current,
        kinds=all_kinds,
        train=[d.name for d in train],
        held_out=[d.name for d in held],
        before={},
        after={},
        left_out=errors,
    )
    result.evaluations += len(demos)
    base = _sum([start_counts[d.name] for d in train])
    result.before["train"] = base
    if held:
        result.before["held_out"] = _sum([start_counts[d.name] for d in held])
    counts = base
    for round_ in range(1, rounds + 1):
        moved = False
        for group in groups:
            for setting in group.settings:
                value = current[setting.section][setting.key]
                grid = setting.candidates(value)
                if value not in grid:
                    grid = sorted(set(grid) | {value})
                configs = [_with(current, setting, v) for v in grid]
                per_demo, errors = evaluate_configs(
                    client, train, configs, all_kinds, f"tune {setting.name}", source
                )
                if errors:  # it was read before: an internal failure
                    name, error = next(iter(errors.items()))
                    raise TacitError(f"{name}: {error}")
                results = _summed(per_demo, len(configs))
                result.evaluations += len(train) * len(configs)
                scores = [f1(r, group.kinds) for r in results]
                best = _pick(grid, scores, value, start[setting.section][setting.key])
                before = f1(counts, group.kinds)
                step = Step(
                    setting.name,
                    group.name,
                    list(grid),
                    scores,
                    -1.0 if before is None else before,
                    -1.0 if scores[best] is None else scores[best],
                )
                result.steps.append(step)
                if grid[best] != value:
                    moved = True
                    current[setting.section][setting.key] = grid[best]
                    log(
                        f"round {round_}: {setting.name} {value:g} -> {grid[best]:g}: "
                        f"F1 of {'+'.join(group.kinds)} {_pct(before)} -> {_pct(scores[best])}"
                    )
                counts = results[best]
        if not moved:
            break
    result.after["train"] = counts
    if held:
        per_demo, errors = evaluate_configs(
            client, held, [current], all_kinds, "tune: held out", source
        )
        if errors:
            name, error = next(iter(errors.items()))
            raise TacitError(f"{name}: {error}")
        result.after["held_out"] = _summed(per_demo, 1)[0]
        result.evaluations += len(held)
    return result


def _pick(grid: Sequence[Any], scores: Sequence[float | None], value: Any, start: Any) -> int:
    """Index of the best F1; ties keep ``value``, else the candidate nearest ``start``."""
    best = max((s for s in scores if s is not None), default=None)
    if best is None:
        return list(grid).index(value)
    tied = [i for i, s in enumerate(scores) if s is not None and s >= best - 1e-12]
    if list(grid).index(value) in tied:
        return list(grid).index(value)

    def distance(i: int) -> float:
        v = float(grid[i])
        return abs(math.log(v / start)) if v > 0 and start > 0 else abs(v - start)

    return min(tied, key=distance)


def _pct(x: float | None) -> str:
    return "  -  " if x is None or x < 0 else f"{100.0 * x:5.1f}"


def table(result: TuneResult) -> str:
    """Per kind (and over the tuned kinds): F1 before and after, training and held out."""
    has_held = "held_out" in result.before
    head = f"{'kind':<27}{'train F1 before':>16}{'after':>8}"
    if has_held:
        head += f"{'held-out F1 before':>20}{'after':>8}"
    lines = [head, "-" * len(head)]
    for kind in [*result.kinds, "all"]:
        ks = result.kinds if kind == "all" else [kind]
        cells = [f1(result.before["train"], ks), f1(result.after["train"], ks)]
        if has_held:
            cells += [f1(result.before["held_out"], ks), f1(result.after["held_out"], ks)]
        row = f"{kind:<27}{_pct(cells[0]):>16}{_pct(cells[1]):>8}"
        if has_held:
            row += f"{_pct(cells[2]):>20}{_pct(cells[3]):>8}"
            if cells[3] is not None and cells[2] is not None and cells[3] < cells[2]:
                row += "  worse on held-out demos"
        lines.append(row)
    return "\n".join(lines)


def config_toml(result: TuneResult, dataset: str, seed: int) -> str:
    """The fitted configuration as a TOML file ``tacit detect --config`` reads.

    Every setting of the tuned groups is written, and any other setting that differs from the
    contract's defaults (from a starting ``--config``); a comment header says where it came from.
    """
    from tacit.features.config import DetectionConfig

    defaults = DetectionConfig().to_dict()
    tuned_sections = {s.section for g in groups_for(result.kinds) for s in g.settings}
    lines = [
        f"# tacit tune: detector settings fitted to {dataset}",
        f"# {len(result.train)} training demos, {len(result.held_out)} held out (seed {seed}); "
        "coordinate search over a grid, maximising F1 per kind",
        "# F1 [%] before -> after: " + "; ".join(_f1_note(result, part) for part in result.before),
    ]
    for section, table_ in result.tuned.items():
        keys = [
            k for k, v in table_.items() if section in tuned_sections or v != defaults[section][k]
        ]
        if not keys:
            continue
        lines += ["", f"[{section}]"]
        lines += [f"{k} = {_toml_value(table_[k])}" for k in keys]
    return "\n".join(lines) + "\n"


def _f1_note(result: TuneResult, part: str) -> str:
    return (
        f"{part.replace('_', '-')} {_pct(f1(result.before[part], result.kinds)).strip()} -> "
        f"{_pct(f1(result.after[part], result.kinds)).strip()}"
    )


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    text = repr(_round(float(value)))
    return text if any(c in text for c in ".en") else text + ".0"


def write_config(path: str | os.PathLike, text: str) -> None:
    from tacit.core.fileio import atomic_open

    with atomic_open(Path(path), "w", encoding="utf-8") as handle:
        handle.write(text)
