"""The generator: determinism, noise levels, scripts, and labels that obey the definitions."""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.fileio import read_json
from tacit.core.pose import rotation_angle_between
from tacit.core.trajectory import Trajectory
from tacit.features.config import DetectionConfig
from tacit.features.schemas import validate_features
from tacit.features.truth import label
from tacit.perception.synthetic import TASKS, simulate

CFG = DetectionConfig()


def exact(clean: Trajectory):
    """Speed, angular velocity (world) of the dense noise-free motion by central differences."""
    v = np.gradient(clean.position, clean.t, axis=0)
    rot = clean.rotation
    w = (rot[2:] * rot[:-2].inv()).as_rotvec() / (clean.t[2:] - clean.t[:-2])[:, None]
    return np.linalg.norm(v, axis=1), np.vstack([w[:1], w, w[-1:]])


def inside(clean, f, pad=0.03):
    """Mask of dense samples inside a feature's interval, shrunk by ``pad`` s at both ends."""
    return (clean.t >= f["t_start"] + pad) & (clean.t <= f["t_end"] - pad)


@pytest.fixture(scope="module")
def sims():
    return {task: simulate(task, seed=3, rate=60.0) for task in TASKS}


@pytest.fixture(scope="module")
def labels(sims):
    return {task: label(s.clean, s.surfaces, s.segments) for task, s in sims.items()}


def test_same_seed_same_demo_other_seed_other_demo():
    a, b, c = (simulate("mixed", seed=s) for s in (5, 5, 6))
    np.testing.assert_array_equal(a.demo.position, b.demo.position)
    np.testing.assert_array_equal(a.scene_points, b.scene_points)
    assert label(a.clean, a.surfaces, a.segments) == label(b.clean, b.surfaces, b.segments)
    assert len(a.demo) != len(c.demo) or not np.allclose(a.demo.position, c.demo.position)


def test_noise_levels(sims):
    clean = simulate("carry_glass", seed=1, rate=30.0, noise="none")
    assert np.allclose(np.diff(clean.demo.t), 1 / 30)
    truth, _ = clean.clean.sample(clean.demo.t)
    np.testing.assert_allclose(clean.demo.position, truth, atol=1e-12)
    high = simulate("carry_glass", seed=1, rate=30.0, noise="high")
    err = np.linalg.norm(high.demo.position - high.clean.sample(high.demo.t)[0], axis=1)
    assert 0.002 < np.median(err) < 0.01  # millimetre jitter
    assert (err > 0.03).sum() >= 1  # rare outliers
    assert np.diff(high.demo.t).max() > 2.5 / 30  # dropouts
    assert len(high.demo) < 0.99 * clean.demo.duration * 30


def test_scene_has_true_planes_largest_first(sims):
    surfaces = sims["write_board"].surfaces
    assert [s["id"] for s in surfaces] == ["table", "board"]
    assert surfaces[0]["normal"] == [0.0, 0.0, 1.0] and surfaces[1]["normal"] == [-1.0, 0.0, 0.0]
    pts = sims["write_board"].scene_points
    on_table = np.abs(pts[:, 2]) < 0.01
    assert on_table.mean() > 0.5


def test_every_task_shows_its_skills(labels):
    def kinds(task, required=True):
        return {f["kind"] for f in labels[task] if not f["optional"] or not required}

    assert "intermediary_point" in kinds("checkout_scan")
    assert {"intermediary_point", "speed_below", "constant_speed", "orientation_hold"} <= kinds(
        "carry_glass"
    )
    assert {"surface_proximity", "constant_speed"} <= kinds("wipe_table")
    board = [f for f in labels["write_board"] if f["kind"] == "surface_proximity"]
    assert len(board) == 3 and all(f["surface"] == "board" for f in board)
    assert [f["kind"] for f in labels["pour"]].count("constant_angular_velocity") == 2
    assert "shaking" in kinds("shake_bottle")
    assert {"constant_angular_velocity", "intermediary_point"} <= kinds("turn_knob")
    assert {"constant_angular_velocity", "constant_speed"} <= kinds("open_door")
    for task in TASKS:
        assert {"accelerating", "decelerating", "constant_direction"} <= kinds(task, False)
    # the full glass is carried upright: one upright axis hold over the carry, the glass's z
    (carry,) = [f for f in labels["carry_glass"] if f["kind"] == "axis_hold" and not f["optional"]]
    np.testing.assert_allclose(carry["axis"], [0, 0, 1], atol=0.01)  # the reach tilts it a bit
    assert carry["upright"] and carry["t_end"] - carry["t_start"] > 10.0
    # what the oracle of tacit demo and the reconstruction benchmark approve is there to
    # approve, in every table task
    from tacit.perception.synthetic import RELEVANT, TABLE_TASKS

    for task in TABLE_TASKS:
        assert set(RELEVANT[task]) <= kinds(task), (task, set(RELEVANT[task]) - kinds(task))
    assert "axis_hold" in RELEVANT["carry_glass"]  # "don't spill it": upright, not a fixed pose


def test_labels_obey_the_definitions(sims, labels):
    """Recompute each kind from the clean motion inside every labelled interval."""
    for task, sim in sims.items():
        speed, omega = exact(sim.clean)
        rate = np.linalg.norm(omega, axis=1)
        for f in labels[task]:
            m = inside(sim.clean, f)
            where = f"{task} {f['id']}"
            dur = f["t_end"] - f["t_start"]
            if not f["optional"]:
                assert dur >= _min_duration(f["kind"]) - 0.05, where
            if f["kind"] == "intermediary_point":
                assert speed[m].max() < CFG.motion.v_rest, where
                assert f["t_start"] > sim.clean.t[0] and f["t_end"] < sim.clean.t[-1], where
            elif f["kind"] == "speed_below":
                assert speed[m].min() >= CFG.motion.v_rest - 1e-3, where
                assert speed[m].max() < f["threshold"], where
            elif f["kind"] == "constant_speed":
                assert speed[m].max() <= 1.15 * speed[m].mean() + 1e-3, where
                assert speed[m].min() >= 0.85 * speed[m].mean() - 1e-3, where
            elif f["kind"] == "constant_angular_velocity":
                axis = np.asarray(f["axis"])
                ang = np.arccos(np.clip(omega[m] @ axis / rate[m], -1, 1))
                assert ang.max() <= math.radians(15) + 0.02, where
                assert np.abs(rate[m] / f["rate"] - 1).max() <= 0.2 + 0.02, where
            elif f["kind"] in ("accelerating", "decelerating"):
                sign = 1 if f["kind"] == "accelerating" else -1
                assert np.all(sign * np.diff(speed[m]) >= -1e-6), where
                assert sign * f["acceleration"] >= 0.1 * (0.85 if f["optional"] else 1.0), where
            elif f["kind"] == "constant_direction":
                v = np.gradient(sim.clean.position, sim.clean.t, axis=0)[m]
                ang = np.arccos(np.clip(v @ f["direction"] / np.linalg.norm(v, axis=1), -1, 1))
                assert ang.max() <= math.radians(10) + 0.01, where
            elif f["kind"] == "orientation_hold":
                ang = rotation_angle_between(sim.clean.quat[m], np.asarray(f["orientation"]))
                assert ang.max() <= math.radians(5) + 0.01, where
                whole = inside(sim.clean, f, pad=-0.01)
                travel = np.linalg.norm(np.diff(sim.clean.position[whole], axis=0), axis=1).sum()
                assert travel >= 0.05 * (0.85 if f["optional"] else 1.0), where
            elif f["kind"] == "axis_hold":
                axis = Rotation.from_quat(sim.clean.quat[m]).apply(f["axis"])
                ang = np.arccos(np.clip(axis @ np.asarray(f["direction"]), -1, 1))
                assert ang.max() <= math.radians(15) + 0.01, where
                whole = inside(sim.clean, f, pad=-0.01)
                travel = np.linalg.norm(np.diff(sim.clean.position[whole], axis=0), axis=1).sum()
                assert travel >= 0.05 * (0.85 if f["optional"] else 1.0), where
                if f["upright"]:  # the axis that points up (the contract's world is z up)
                    assert f["direction"][2] > math.cos(math.radians(15)), where
            elif f["kind"] == "surface_proximity":
                s = next(s for s in sim.surfaces if s["id"] == f["surface"])
                d = (sim.clean.position[m] - s["point"]) @ np.asarray(s["normal"])
                assert d.max() <= 0.03 and d.min() >= -0.005, where
            elif f["kind"] == "shaking":
                assert 1.5 <= f["frequency"] <= 8 and f["amplitude"] >= 0.005, where
            elif f["kind"] == "movement":  # from rest to rest: moving, no halt or pause inside
                assert speed[m].max() >= CFG.motion.v_rest, where
                still = speed[m] < CFG.motion.v_rest
                t = sim.clean.t[m]
                edges = np.flatnonzero(np.diff(np.concatenate([[0], still, [0]]).astype(int)))
                pauses = [t[b - 1] - t[a] for a, b in zip(edges[::2], edges[1::2], strict=True)]
                assert max(pauses, default=0.0) < CFG.intermediary_point.min_dwell, where
                for h in labels[task]:
                    if h["kind"] == "intermediary_point":
                        gap = min(f["t_end"], h["t_end"]) - max(f["t_start"], h["t_start"])
                        assert gap <= 0.01, where
            if f.get("parent") is not None:  # a detail's phase is a phase of the same labels
                phase = next(g for g in labels[task] if g["id"] == f["parent"])
                assert phase.get("parent") is None, where


def _min_duration(kind):
    return {
        "intermediary_point": CFG.intermediary_point.min_dwell,
        "surface_proximity": CFG.surface_proximity.min_duration,
        "speed_below": CFG.speed_below.min_duration,
        "constant_speed": CFG.constant_speed.min_duration,
        "constant_angular_velocity": CFG.constant_angular_velocity.min_duration,
        "accelerating": CFG.acceleration.min_duration,
        "decelerating": CFG.acceleration.min_duration,
        "constant_direction": CFG.constant_direction.min_duration,
        "shaking": CFG.shaking.min_duration,
        "orientation_hold": CFG.orientation_hold.min_duration,
        "axis_hold": CFG.axis_hold.min_duration,
        "movement": 0.0,  # no length of its own: from one rest to the next
    }[kind]


def test_a_script_of_primitives():
    script = {
        "start": {"position": [0.4, 0.0, 0.2]},
        "steps": [
            {"dwell": 1.0},
            {"line": {"to": [0.6, 0.0, 0.2], "speed": 0.05}},
            {"dwell": {"duration": 1.5}},
            {"rotate": {"axis": [0, 0, 1], "rate": 0.5, "duration": 2.5}},
            {"accelerate": {"direction": [0, 1, 0], "acceleration": 0.2, "duration": 0.8}},
            {"dwell": 1.0},
        ],
    }
    sim = simulate(script, seed=0, rate=100.0, noise="none")
    found = label(sim.clean, sim.surfaces, sim.segments)
    ips = [f for f in found if f["kind"] == "intermediary_point"]
    assert len(ips) == 1 and np.allclose(ips[0]["position"], [0.6, 0.0, 0.2], atol=1e-4)
    assert ips[0]["t_end"] - ips[0]["t_start"] == pytest.approx(1.5 + 2.5, abs=0.3)
    acc = [f for f in found if f["kind"] == "accelerating" and f["t_start"] > 8]
    assert len(acc) == 1 and acc[0]["acceleration"] == pytest.approx(0.2, rel=0.02)
    cs = [f for f in found if f["kind"] == "constant_speed"]
    assert len(cs) == 1 and cs[0]["speed"] == pytest.approx(0.05, rel=0.02)
    with pytest.raises(InputError, match=r"steps\[1\]"):
        simulate({"start": {"position": [0, 0, 0]}, "steps": [{"dwell": 1}, {"fly": {}}]})
    with pytest.raises(InputError, match="rotate"):
        simulate(
            {
                "start": {"position": [0, 0, 0]},
                "steps": [{"rotate": {"axis": [0, 0, 0], "rate": 1, "duration": 1}}],
            }
        )


def test_cli_writes_the_three_files(tmp_path):
    out = tmp_path / "sim"
    cmd = [sys.executable, "-m", "tacit", "simulate", "pour", "--out", str(out), "--seed", "2"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    demo = Trajectory.read(out / "demo.csv")
    assert demo.duration > 5
    doc = read_json(out / "labels.json")
    assert doc["format"] == "tacit.features" and doc["version"] == 1
    assert all(f["approved"] is True for f in doc["features"])
    validate_features(doc, str(out / "labels.json"))
    import open3d as o3d

    assert len(o3d.io.read_point_cloud(str(out / "scene.ply")).points) > 10000
    bad = subprocess.run(cmd[:4] + ["nope", "--out", str(out)], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "unknown task" in bad.stderr
