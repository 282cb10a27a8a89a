"""Real kinesthetic pouring (data folder ``real/cairo_pouring``: 15 demos, 5 people, the phases
the demonstrators declared): "keep the cup upright" is one feature and never swallows the pour.
Skipped, naming ``TACIT_DATA``, when the data is absent."""

from __future__ import annotations

import json
import math

import numpy as np

from tacit.core.trajectory import Trajectory
from tacit.features.detect import detect
from tacit.features.detectors.common import interval_iou

from data import data_path, needs_data

pytestmark = needs_data("real", "cairo_pouring")
UP = np.array([0.0, 0.0, 1.0])  # the Sawyer's base frame: z up, the table below


def _demos():
    folder = data_path("real", "cairo_pouring")
    for csv in sorted(folder.glob("*.csv")):
        phases = json.loads(csv.with_suffix(".labels.json").read_text())["phases"]
        upright = [p for p in phases if 1 in p["applied"]]  # constraint 1: keep it upright
        yield Trajectory.read(csv), (upright[0]["t_start"], upright[-1]["t_end"])


def _pour(traj: Trajectory, span) -> tuple[float, np.ndarray]:
    """When the cup's upright axis (pointing up over the first half of the span) first tilts
    30 deg from its direction there, and that axis (object frame)."""
    half = (traj.t >= span[0]) & (traj.t <= 0.5 * (span[0] + span[1]))
    mean = traj.rotation[half].as_matrix().mean(axis=0)
    axis = mean.T @ UP
    axis /= np.linalg.norm(axis)
    direction = mean @ axis / np.linalg.norm(mean @ axis)
    tilt = np.degrees(np.arccos(np.clip(traj.rotation.apply(axis) @ direction, -1, 1)))
    return float(traj.t[np.flatnonzero((traj.t >= span[0]) & (tilt > 30.0))[0]]), axis


def test_the_upright_phase_is_one_axis_hold_that_ends_before_the_pour():
    ious = []
    for traj, span in _demos():
        found = detect(traj)
        holds = [f for f in found if f.kind == "axis_hold"]
        t_pour, cup = _pour(traj, span)
        upright = [f for f in holds if abs(np.dot(f["axis"], cup)) >= math.cos(f["tolerance"])]
        assert upright, traj.source
        for f in upright + [f for f in found if f.kind == "orientation_hold"]:
            assert f.t_start >= t_pour or f.t_end <= t_pour + 1.0, (traj.source, f.id)
        iou = interval_iou([[f.t_start, f.t_end] for f in holds], [span])[:, 0]
        ious.append(iou.max())
        best = holds[int(np.argmax(iou))]
        if iou.max() >= 0.5:  # the upright axis, pointing up
            assert best["upright"] and np.dot(best["direction"], UP) > math.cos(math.radians(15))
    # declared, not measured: some people tilted the cup by more than the cone while 'upright'
    # was on; 14 of 15 at the time of writing
    assert sum(i >= 0.5 for i in ious) >= 12, np.round(ious, 2)
