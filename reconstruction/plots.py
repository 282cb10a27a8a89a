"""PNG plots of a reconstruction, written beside ``metrics.json`` (matplotlib, Agg backend).

- ``speed.png``: the object's speed over spec time (seconds from the start of the
  demonstration) for the demonstration and every method (``reconstruction.methods``), with each
  constraint's interval as a band in its kind's colour and the speed lines its drawing asks for
  (speed limits dashed, constant speeds dotted). The replays' speeds come from the robot's
  Pinocchio forward kinematics (``Robot.object_placements``) differentiated on their own time
  axes as the judge differentiates them; the demonstration's from its Savitzky-Golay kinematics
  (the raw samples are noise-dominated).
- ``errors.png``: one group of bars per measure that decides ``held`` (from ``metrics.json``),
  one bar per method, in the measure's unit (log scale), the measure's tolerance dashed over its
  group, missed ones edged red: no constraint fails by a figure that is not drawn.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import atomic_open
from tacit.features.constraints.base import velocity
from tacit.features.spec import TaskSpec, drawable
from tacit.reconstruction.methods import DEMO_COLOR, Replay, hex_color, style
from tacit.reconstruction.metrics import MetricsConfig, method_names

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.robots.registry import Robot


@dataclass(frozen=True)
class PlotConfig:
    """Plot sizes; the tolerances drawn where a constraint gives none are the judge's."""

    width: float = 9.0  # [in]
    height: float = 4.0  # [in]
    dpi: int = 100
    demo_window: float = 0.3  # [s] Savitzky-Golay window of the demonstration's speed
    error_floor: float = 1e-6  # errors below this (or zero) are drawn at this height
    metrics: MetricsConfig = field(default_factory=MetricsConfig)  # what decides ``held``


def object_speed(robot: Robot, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Speed (N,) [m/s] of the held object along a joint trajectory ``q`` (N, nq) at ``t`` (N,)
    [s]: the robot's forward kinematics (its base and grasp applied), then the judge's finite
    differences on the (any-spaced) time axis."""
    position = robot.object_placements(q)[:, :3, 3]
    return np.linalg.norm(velocity(np.asarray(t, dtype=float), position), axis=1)


def _spec(spec: TaskSpec | dict | str | os.PathLike | None) -> list:
    """The spec's constraints (``Constraint`` objects) from a spec, its dict or its path."""
    return drawable(spec)[0]


def _constraint(c: dict):
    """A constraint from a (possibly partial, hand-made) dict."""
    return drawable({"constraints": [c]})[0][0]


def _figure(width: float, height: float, dpi: int) -> Any:
    """A figure on its own Agg canvas: no pyplot, no figure manager, the caller's backend left
    as it is."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _fit(fig: Any, ax: Any, pad: float = 1.08) -> None:
    """Subplot margins that hold what lies outside the axes, ``pad`` font sizes from the
    figure's edges: the tick labels, axis labels and offset texts of both axes and the title
    (what ``tight_layout`` fits, measured once; the legend and the drawing stay inside the
    axes)."""
    from matplotlib import rcParams
    from matplotlib.font_manager import FontProperties

    renderer = fig.canvas.get_renderer()
    boxes = [ax.xaxis.get_tightbbox(renderer), ax.yaxis.get_tightbbox(renderer)]
    if ax.title.get_text():
        boxes.append(ax.title.get_window_extent(renderer))
    inner = ax.bbox
    boxes = [b for b in boxes if b is not None and b.width > 0 and b.height > 0]
    width, height = fig.bbox.width, fig.bbox.height
    gap = pad * FontProperties(size=rcParams["font.size"]).get_size_in_points() / 72 * fig.dpi
    left = max([inner.x0 - b.x0 for b in boxes] + [0.0]) + gap
    right = max([b.x1 - inner.x1 for b in boxes] + [0.0]) + gap
    bottom = max([inner.y0 - b.y0 for b in boxes] + [0.0]) + gap
    top = max([b.y1 - inner.y1 for b in boxes] + [0.0]) + gap
    if left + right < width and bottom + top < height:
        fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                            top=1 - top / height)  # fmt: skip


def _save(fig: Any, path: Path) -> Path:
    """Write the figure as a PNG (zlib level 1: a third of the encoding time of the default
    level, the file a fifth larger)."""
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=fig.dpi, pil_kwargs={"compress_level": 1})
    return path


def _bands(ax: Any, constraints: list) -> None:
    """Constraint intervals as translucent bands, one legend entry per kind, and their speeds."""
    seen: set[str] = set()
    for c in constraints:
        d = c.drawing()
        color = d.color
        ax.axvspan(d.t_start, d.t_end, color=color, alpha=0.15, lw=0,
                   label=None if d.label in seen else d.label)  # fmt: skip
        seen.add(d.label)
        for line in d.speed_lines:
            dashes = "--" if line.style == "limit" else ":"
            ax.hlines(line.speed, d.t_start, d.t_end, colors=[color], linestyles=dashes, lw=1.6,
                      zorder=5)  # fmt: skip


def plot_speed(
    path: str | os.PathLike,
    robot: Robot,
    replays: Mapping[str, Replay | tuple],
    spec: Any = None,
    demo: Trajectory | None = None,
    config: PlotConfig | None = None,
) -> Path:
    """Write the speed profiles (see the module docstring). ``replays``: method name -> its
    joint trajectory, in display order. Times: the replays' are spec times; the
    demonstration's are shifted to start at 0."""
    config = config or PlotConfig()
    fig = _figure(config.width, config.height, config.dpi)
    ax = fig.add_subplot()
    curves: list[np.ndarray] = []
    names = list(replays)
    if demo is not None:
        kin = demo.preprocess().kinematics(config.demo_window)
        ok = np.asarray(kin.valid, bool)
        speed = np.where(ok, kin.speed, np.nan)
        ax.plot(kin.t - kin.t[0], speed, color=DEMO_COLOR, lw=3.0, alpha=0.5,
                label="demo (smoothed)", zorder=2)  # fmt: skip
        curves.append(speed)
    # the first method (the subject) on top, the others under it
    for rank, name in reversed(list(enumerate(names))):
        replay = Replay.of(replays[name])
        speed = object_speed(robot, replay.t, replay.q)
        ax.plot(replay.t, speed, color=hex_color(style(name, names).color),
                lw=1.6 if rank == 0 else 0.9, label=name, zorder=4 - min(rank, 1))  # fmt: skip
        curves.append(speed)
    _bands(ax, _spec(spec))
    ax.set_xlabel("time since the demonstration's start [s]")
    ax.set_ylabel("object speed [m/s]")
    # a few tracker glitches in the clone must not flatten everything else
    top = 1.3 * max(np.nanpercentile(c, 99) for c in curves)
    peak = max(np.nanmax(c) for c in curves)
    if peak > 1.5 * top:
        ax.set_ylim(0.0, top)
        ax.text(0.01, 0.97, f"clipped: peaks up to {peak:.2f} m/s", transform=ax.transAxes,
                va="top", fontsize=8)  # fmt: skip
    else:
        ax.set_ylim(bottom=0.0)
    ax.set_title("object speed: demonstration and replays, constraint intervals as bands")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    _fit(fig, ax)
    return _save(fig, Path(path))


def constraint_tolerance(entry: dict, constraint: Any, config: PlotConfig) -> float | None:
    """The tolerance on a metrics entry's ``error`` (its main measure, in its unit) under which
    it is held: the entry's own ``tolerance``, else the judge's for that constraint."""
    if entry.get("tolerance") is not None:
        return float(entry["tolerance"])
    c = constraint or entry
    if isinstance(c, dict):
        c = _constraint({**entry, **c})
    return float(c.tolerances(config.metrics)[0].tolerance)


def _measures(entry: dict, constraint: Any, config: PlotConfig) -> list[dict]:
    """The measures of a metrics entry (``measures``; an entry without them: its one
    ``error``)."""
    if entry.get("measures"):
        return list(entry["measures"])
    return [{"what": "error", "value": entry.get("error"), "unit": entry.get("unit", ""),
             "tolerance": constraint_tolerance(entry, constraint, config),
             "held": bool(entry.get("held"))}]  # fmt: skip


_SUPERSCRIPT = str.maketrans(
    "-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079"
)


def _power_of_ten(value: float, _pos: Any = None) -> str:
    """A decade's tick label, 10 and the exponent in superscript digits (no mathtext)."""
    return "10" + str(round(math.log10(value))).translate(_SUPERSCRIPT)


def _log_axis(ax: Any, low: float, high: float) -> None:
    """A log y axis over [low, high]: labelled decades as matplotlib's log locator places them,
    and the minor ticks and their grid lines (2 to 9 times each decade) as one line collection
    and one marker line, not one tick artist (two labels, three lines) each."""
    from matplotlib import rcParams
    from matplotlib.lines import Line2D
    from matplotlib.markers import TICKLEFT, TICKRIGHT
    from matplotlib.ticker import FuncFormatter, NullLocator

    ax.set_yscale("log")
    ax.set_ylim(low, high)
    ax.yaxis.set_major_formatter(FuncFormatter(_power_of_ten))
    ax.yaxis.set_minor_locator(NullLocator())
    decades = range(math.floor(math.log10(low)), math.ceil(math.log10(high)) + 1)
    minor = [m * 10.0**e for e in decades for m in range(2, 10) if low <= m * 10.0**e <= high]
    if not minor:
        return
    below = rcParams["axes.axisbelow"]
    zorder = 0.5 if below is True else 1.5 if below == "line" else 2.5
    ax.hlines(minor, 0, 1, transform=ax.get_yaxis_transform(), colors=rcParams["grid.color"],
              linestyles=rcParams["grid.linestyle"], linewidths=rcParams["grid.linewidth"],
              alpha=0.3, zorder=zorder)  # fmt: skip
    inward = rcParams["ytick.direction"] == "in"
    ax.add_line(Line2D(np.zeros(len(minor)), minor, transform=ax.get_yaxis_transform(),
                       linestyle="none", marker=TICKRIGHT if inward else TICKLEFT,
                       markersize=rcParams["ytick.minor.size"], color=rcParams["ytick.color"],
                       markeredgewidth=rcParams["ytick.minor.width"], clip_on=False,
                       zorder=zorder))  # fmt: skip


def plot_errors(
    path: str | os.PathLike,
    metrics: dict,
    spec: Any = None,
    config: PlotConfig | None = None,
) -> Path | None:
    """Write one bar group per measure of ``metrics`` (a ``metrics.json`` document), a bar per
    method; None when it lists no constraint."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    config = config or PlotConfig()
    present = method_names(metrics)
    if not present or not metrics[present[0]].get("constraints"):
        return None
    by_id = {c.id: c for c in _spec(spec)}
    refs = metrics[present[0]]["constraints"]
    for method in present:
        if len(metrics[method]["constraints"]) != len(refs):
            raise InputError(
                f"{method} lists {len(metrics[method]['constraints'])} constraints, "
                f"{present[0]} lists {len(refs)}",
                f"metrics.{method}.constraints",
            )
    # one group per (constraint, measure)
    groups = []
    for i, ref in enumerate(refs):
        per_method = [
            _measures(metrics[m]["constraints"][i], by_id.get(str(ref.get("id"))), config)
            for m in present
        ]
        for j, measure in enumerate(per_method[0]):
            groups.append((ref, measure, [ms[j] for ms in per_method]))
    n, width = len(groups), 0.8 / len(present)
    fig = _figure(max(config.width, 0.9 * n + 2), config.height + 0.8, config.dpi)
    ax = fig.add_subplot()
    x = np.arange(n)
    for k, method in enumerate(present):
        values = [g[2][k]["value"] for g in groups]
        errors = np.array([np.nan if v is None else float(v) for v in values])
        shown = np.where(np.isfinite(errors), np.maximum(errors, config.error_floor), np.nan)
        held = [bool(g[2][k]["held"]) for g in groups]
        bars = ax.bar(
            x + (k - (len(present) - 1) / 2) * width,
            shown,
            width * 0.95,
            color=hex_color(style(method, present).color),
            edgecolor=["none" if h else "red" for h in held],
            linewidth=1.5,
        )
        for bar, err in zip(bars, errors, strict=True):
            # not measurable (too few samples), or exactly zero on a log axis: say so
            label = "n/a" if not np.isfinite(err) else "0" if err <= 0 else None
            if label:
                ax.text(bar.get_x() + bar.get_width() / 2, config.error_floor * 1.15, label,
                        ha="center", va="bottom", fontsize=8)  # fmt: skip
    for i, (_, measure, _) in enumerate(groups):
        tol = measure.get("tolerance")
        if tol is not None and tol > 0:
            ax.hlines(tol, i - 0.45, i + 0.45, colors="k", linestyles="--", lw=1.2)
    drawn = [float(m["value"]) for g in groups for m in g[2] if m["value"] is not None]
    drawn += [float(g[1]["tolerance"]) for g in groups if g[1].get("tolerance")]
    top = max([v for v in drawn if np.isfinite(v) and v > 0] + [10 * config.error_floor])
    _log_axis(ax, 0.5 * config.error_floor, 3.0 * top)  # also when nothing was measurable
    ax.set_xticks(x)
    ax.set_xticklabels(
        [f"{ref.get('id')}\n{m['what']} [{m.get('unit', '')}]" for ref, m, _ in groups],
        fontsize=7,
        rotation=30 if n > 6 else 0,
    )
    ax.set_ylabel("measure (its own unit, log)")
    ax.set_title("every measure that decides held (0: none); dashed: its tolerance; "
                 "red edge: missed", fontsize=10)  # fmt: skip
    handles = [Patch(color=hex_color(style(m, present).color), label=m) for m in present]
    handles.append(Line2D([], [], color="k", ls="--", label="tolerance"))
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    ax.grid(axis="y", alpha=0.3)
    _fit(fig, ax)
    return _save(fig, Path(path))


def plot_reconstruction(
    out_dir: str | os.PathLike,
    robot: Robot,
    replays: Mapping[str, Replay | tuple],
    spec: Any = None,
    demo: Trajectory | None = None,
    metrics: dict | None = None,
    config: PlotConfig | None = None,
) -> list[Path]:
    """Write ``speed.png`` and (with metrics) ``errors.png`` into ``out_dir``, beside
    ``metrics.json``; ``metrics`` defaults to ``out_dir/metrics.json`` when it exists.
    ``replays``: method name -> joint trajectory, in display order. Returns the paths written."""
    config = config or PlotConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if metrics is None and (out / "metrics.json").is_file():
        from tacit.core.fileio import read_json

        metrics = read_json(out / "metrics.json")
    written = [plot_speed(out / "speed.png", robot, replays, spec, demo, config)]
    if metrics is not None:
        errors = plot_errors(out / "errors.png", metrics, spec, config)
        if errors is not None:
            written.append(errors)
    return written
