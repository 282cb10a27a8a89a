"""A real kinesthetic demonstration recorded in another robot's frame, replayed on the Panda
(data folder ``real/cairo_pouring``: a Sawyer's base frame, the table below it, the poses the
end effector's own). Its pauses and upright hold approved, ``--base auto --grasp ee`` finds a
base that holds every approved constraint by the independent check. Skipped, naming
``TACIT_DATA``, when the data is absent."""

from __future__ import annotations

import json

import numpy as np

from tacit.cli import main
from tacit.core.trajectory import Trajectory

from data import data_path, needs_data

pytestmark = needs_data("real", "cairo_pouring")


def test_a_pouring_demo_from_a_sawyer_is_held_on_a_panda_with_the_base_chosen(tmp_path):
    demo = data_path("real", "cairo_pouring", "p3_1ba34737.csv")
    features, approved = tmp_path / "features.json", tmp_path / "approved.json"
    spec, out = tmp_path / "spec.json", tmp_path / "rec"
    assert main(["detect", str(demo), "--out", str(features)]) == 0
    argv = ["approve", str(features), "--accept-kind", "speed_below", "axis_hold"]
    assert main([*argv, "--out", str(approved)]) == 0
    assert main(["compile", str(approved), "--out", str(spec)]) == 0
    kinds = {c["kind"] for c in json.loads(spec.read_text())["constraints"]}
    assert {"speed_limit", "axis_hold"} <= kinds
    code = main(["reconstruct", str(spec), "--base", "auto", "--grasp", "ee",
                 "--no-html", "--no-plots", "--out", str(out)])  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["optimized"]["all_held"], metrics["optimized"]["missed"]
    # the base stands on a level under the arm as the IK trial held the task, and the coal
    # judge checks the arm against that support: the replay clears it (exit 0)
    collisions = metrics["optimized"]["collisions"]
    assert code == 0 and collisions["samples"] == 0, collisions
    assert collisions["min_clearance"] >= 0.005  # [m] every link above the plane
    assert metrics["placement"]["trial_clear"]
    assert metrics["optimized"]["held"] == metrics["optimized"]["total"] >= 2
    assert metrics["placement"]["base"] == "auto" and metrics["placement"]["grasp"] == "ee"
    np.testing.assert_allclose(metrics["grasp"], [0, 0, 0, 0, 0, 0, 1], atol=1e-12)
    base = np.asarray(metrics["base"])
    np.testing.assert_allclose(base[3:5], 0.0, atol=1e-9)  # upright: a turn about z only
    traj = Trajectory.read(demo)
    # no surface known: at most level with the lowest point the command knows (the spec's: no
    # --demo here, which the raw demonstration undercuts by its noise only), lowered under the
    # arm: the Panda holds the glass's start with its hand level and its wrist (link 7, 4.4 cm
    # below the hand's axis however joint 7 turns) and forearm below it
    lowest = traj.position[:, 2].min()
    assert lowest - 0.15 <= base[2] <= lowest - 0.045
    assert "below the demonstration's lowest point" in metrics["placement"]["stands_on"]
    horizontal = np.linalg.norm(traj.position[:, :2] - base[:2], axis=1)
    assert horizontal.min() >= 0.15 - 1e-3  # [m] clear of the demonstrated path
