"""A picture of what the detectors found (matplotlib, Agg backend, written atomically as PNG).

Left: the smoothed speed with its thresholds (``v_rest``, the speed_below threshold) and the
linear-motion features shaded; the angular speed with constant angular velocity shaded; a
timeline of the phases, one lane per phase kind, each followed by lanes of its phases' details
(``features.nesting``), drawn lighter and indented ("accelerating in" under "movement").
Tracking gaps are tinted red. Right: the 3D path coloured by time, the intermediary points and
the scene's surfaces (their extent rectangles).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from tacit.core.fileio import atomic_open
from tacit.features.config import DetectionConfig
from tacit.features.detectors.signals import Signals
from tacit.features.detectors.surface_proximity import _plane
from tacit.features.feature import Feature
from tacit.features.kind import names, registry


def colors() -> dict[str, str]:
    """Kind -> its colour (each kind's ``COLOR``)."""
    return {name: kind.COLOR for name, kind in registry().items()}


def axis_kinds(axis: str) -> tuple[str, ...]:
    """The kinds shaded on the speed (``"linear"``) or angular speed (``"angular"``) panel; the
    kinds drawn as points on the path last (the legend's order)."""
    kinds = registry()
    on = [name for name, kind in kinds.items() if kind.PLOT_AXIS == axis]
    return tuple(sorted(on, key=lambda name: kinds[name].POINT is not None))


def timeline_lanes(features: Sequence[Feature]) -> list[tuple[str, list[Feature], bool]]:
    """The timeline's lanes (label, features, is a detail lane): one lane per phase kind, each
    followed by one lane per kind of the details of those phases (indented, "<kind> in")."""
    by_id = {f.id: f for f in features}
    lanes: list[tuple[str, list[Feature], bool]] = []
    kinds = names()
    for kind in kinds:
        phases = [f for f in features if f.parent is None and f.kind == kind]
        if not phases:
            continue
        lanes.append((kind.replace("_", " "), phases, False))
        for detail in kinds:
            members = [
                f
                for f in features
                if f.kind == detail and f.parent in by_id and by_id[f.parent].kind == kind
            ]
            if members:
                lanes.append((f"  {detail.replace('_', ' ')} in", members, True))
    return lanes


def plot_features(
    path: str | os.PathLike,
    s: Signals,
    features: Sequence[Feature],
    surfaces: Sequence[Any] = (),
    config: DetectionConfig | None = None,
    title: str | None = None,
) -> None:
    """Draw ``features`` over the signals ``s`` and write a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    config = config or DetectionConfig()
    kinds, color = registry(), colors()
    linear, angular = axis_kinds("linear"), axis_kinds("angular")
    fig = plt.figure(figsize=(15, 8.5), dpi=100)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.6, 1.0), height_ratios=(1.0, 1.0, 0.9))
    ax_v = fig.add_subplot(grid[0, 0])
    ax_w = fig.add_subplot(grid[1, 0], sharex=ax_v)
    ax_k = fig.add_subplot(grid[2, 0], sharex=ax_v)
    ax_3 = fig.add_subplot(grid[:, 1], projection="3d")
    t = s.t - s.t[0]
    t0 = s.t[0]

    ax_v.plot(t, s.speed, color="k", lw=0.9, label="speed (smoothed)")
    ax_v.axhline(config.motion.v_rest, color="0.5", ls=":", lw=0.8, label="v_rest")
    ax_v.axhline(config.speed_below.threshold, color=color["speed_below"], ls="--", lw=0.8)
    ax_v.set_ylabel("speed [m/s]")
    ax_w.plot(t, s.angular_speed, color="k", lw=0.9)
    ax_w.axhline(config.constant_angular_velocity.min_rate, color="0.5", ls=":", lw=0.8)
    ax_w.set_ylabel("angular speed [rad/s]")
    for f in features:
        ax = ax_v if f.kind in linear else ax_w if f.kind in angular else None
        if ax is not None:
            ax.axvspan(f.t_start - t0, f.t_end - t0, color=color[f.kind], alpha=0.18, lw=0)
    lanes = timeline_lanes(features)
    for lane, (_, members, detail) in enumerate(lanes):
        spans = [(f.t_start - t0, f.t_end - t0) for f in members]
        ax_k.broken_barh(
            [(a, b - a) for a, b in spans],
            (lane - 0.4, 0.8),
            color=color[members[0].kind],
            alpha=0.5 if detail else 0.9,
            edgecolor="k" if not detail else "none",
            lw=0.5,
        )
    labels = [label for label, _, _ in lanes]
    ax_k.set_yticks(range(len(lanes)), labels, fontsize=6 if len(lanes) > 14 else 7)
    ax_k.set_ylim(len(lanes) - 0.5, -0.5)
    ax_k.set_xlabel("time [s]")
    ax_k.set_xlim(t[0], t[-1])
    ax_v.legend(
        handles=[Patch(color=color[k], alpha=0.4, label=k.replace("_", " ")) for k in linear],
        fontsize=7,
        loc="upper right",
    )
    invalid = ~s.valid
    if invalid.any():
        for ax in (ax_v, ax_w):
            ax.fill_between(
                t, 0, 1, where=invalid, transform=ax.get_xaxis_transform(), color="r", alpha=0.08
            )

    p = s.position
    ax_3.scatter(p[:, 0], p[:, 1], p[:, 2], c=t, cmap="viridis", s=2, lw=0)
    for f in features:
        point = kinds[f.kind].POINT if f.kind in kinds else None
        if point is not None:
            x, y, z = f[point]
            ax_3.scatter([x], [y], [z], color=color[f.kind], s=60, marker="o")
            ax_3.text(x, y, z, f" {f.id}", fontsize=7)
    lo, hi = p.min(axis=0), p.max(axis=0)
    for surface in surfaces:
        sid, normal, point, axes, extent = _plane(surface)
        if axes is None:
            continue
        (u0, u1), (v0, v1) = extent
        uv = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1], [u0, v0]])
        corners = point + uv @ axes
        ax_3.plot(corners[:, 0], corners[:, 1], corners[:, 2], color=color["surface_proximity"])
        ax_3.text(*point, sid, fontsize=7, color=color["surface_proximity"])
        lo, hi = np.minimum(lo, corners.min(axis=0)), np.maximum(hi, corners.max(axis=0))
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.05)
    ax_3.set_xlim(centre[0] - half, centre[0] + half)
    ax_3.set_ylim(centre[1] - half, centre[1] + half)
    ax_3.set_zlim(centre[2] - half, centre[2] + half)
    ax_3.set_xlabel("x [m]")
    ax_3.set_ylabel("y [m]")
    ax_3.set_zlabel("z [m]")
    ax_3.set_title("path (colour: time), intermediary points, surfaces", fontsize=9)
    fig.suptitle(title or f"{len(features)} features", fontsize=11)
    fig.tight_layout()
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format="png")
    plt.close(fig)
