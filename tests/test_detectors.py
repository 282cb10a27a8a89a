"""Feature detectors against known motions and generator ground truth (docs/formats.md)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.features.config import DetectionConfig
from tacit.features.detect import detect
from tacit.features.detectors import common
from tacit.features.detectors.intermediary_point import grid_parameters, voxel_density
from tacit.features.detectors.signals import choose_half_width, prepare
from tacit.features.evaluate import evaluate
from tacit.features.io import Feature, read_features, write_features
from tacit.features.truth import label
from tacit.perception.synthetic import MotionBuilder, simulate
from tacit.perception.synthetic.noise import noise_model, observe

from data import data_path, needs_data

TABLE = {
    "id": "table",
    "normal": [0.0, 0.0, 1.0],
    "point": [0.5, 0.0, 0.0],
    "axes": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    "extent": [[-0.35, 0.35], [-0.45, 0.45]],
    "points": 1000,
}


def observed(builder: MotionBuilder, rate=60.0, noise="default", seed=0) -> Trajectory:
    clean = builder.build()
    return observe(clean, rate, noise_model(noise), np.random.default_rng(seed))


def of_kind(features, kind):
    return [f for f in features if f.kind == kind]


# ----- interval logic ----------------------------------------------------------------------
def test_runs_and_masks_round_trip():
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)
    start, stop = common.runs(mask)
    assert start.tolist() == [1, 5, 7] and stop.tolist() == [3, 6, 10]
    assert np.array_equal(common.to_mask(start, stop, len(mask)), mask)
    assert common.close_gaps(mask, 1).tolist() == [0, 1, 1, 0, 0, 1, 1, 1, 1, 1]
    assert common.close_gaps(mask, 2).astype(int).tolist() == [0] + [1] * 9
    assert common.drop_short(mask, 2).astype(int).tolist() == [0, 1, 1, 0, 0, 0, 0, 1, 1, 1]
    strong = np.zeros(10, bool)
    strong[8] = True
    assert common.hysteresis(strong, mask).astype(int).tolist() == [0] * 7 + [1, 1, 1]
    s, e = common.merge_close(start, stop, 1)
    assert s.tolist() == [1, 5] and e.tolist() == [3, 10]


def test_run_statistics_and_hysteresis_of_moving():
    values = np.arange(10.0)
    start, stop = np.array([0, 4]), np.array([3, 10])
    np.testing.assert_allclose(common.run_reduce(values, start, stop, "mean"), [1.0, 6.5])
    np.testing.assert_allclose(common.run_reduce(values, start, stop, "max"), [2.0, 9.0])
    np.testing.assert_allclose(common.moving_sum(np.ones(5), 1), [2, 3, 3, 3, 2])
    s, e = common.split_invalid(np.array([0]), np.array([10]), values % 4 != 3)
    assert s.tolist() == [0, 4, 8] and e.tolist() == [3, 7, 10]
    # a slow motion dipping just below v_rest stays moving; noise at rest never becomes motion
    speed = np.array([0.005, 0.03, 0.017, 0.03, 0.012, 0.005, 0.016, 0.005])
    moving = common.moving_mask(speed, 0.02, 0.003)
    assert moving.astype(int).tolist() == [0, 1, 1, 1, 0, 0, 0, 0]


def test_alternating_extrema_keep_the_most_extreme_of_a_run():
    values = np.array([0.0, 3.0, 1.0, 5.0, 0.5, -2.0, 0.0, -1.0, 2.0])
    ext, kind = common.alternating_extrema(np.array([8, 1, 3]), np.array([7, 5]), values)
    assert ext.tolist() == [3, 5, 8] and kind.tolist() == [1, -1, 1]


def test_median_is_numpys():
    rng = np.random.default_rng(3)
    for n in range(1, 120):
        x = rng.normal(size=n)
        for values in (x, np.round(x, 1), np.where(rng.random(n) < 0.1, np.nan, x)):
            np.testing.assert_equal(common.median(values), np.median(values))


def test_interval_iou():
    iou = common.interval_iou([[0, 2], [5, 6]], [[1, 3], [0, 2], [10, 11]])
    np.testing.assert_allclose(iou, [[1 / 3, 1.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-12)


# ----- configuration -----------------------------------------------------------------------
def test_config_file_tables_and_overrides(tmp_path):
    (tmp_path / "c.yaml").write_text(
        "speed_below:\n  threshold: 0.05\nshaking:\n  min_reversals: 6\n"
    )
    config = DetectionConfig.load(tmp_path / "c.yaml").with_overrides(motion__v_rest=0.03)
    assert config.speed_below.threshold == 0.05 and config.shaking.min_reversals == 6
    assert config.motion.v_rest == 0.03 and config.constant_speed.tolerance == 0.15
    for table, message in (
        ({"speed": {}}, "unknown section 'speed': expected one of motion, "),
        ({"speed_below": {"limit": 1}}, "'speed_below.limit' is not a setting: expected one of "),
        ({"shaking": {"min_reversals": 4.5}}, "non-negative integer, got 4.5"),
        ({"shaking": {"min_reversals": True}}, "non-negative integer, got True"),
        ({"motion": {"v_rest": -0.1}}, "non-negative number, got -0.1"),
        ({"motion": {"v_rest": float("nan")}}, "non-negative number, got nan"),
    ):
        with pytest.raises(InputError, match=re.escape(message)):
            DetectionConfig.from_dict(table, "c.toml")


# ----- noise and adaptive thresholds -------------------------------------------------------
def test_noise_estimate_on_known_jitter_irregular_sampling():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.75, 1.25, 3000)) / 60.0
    position = np.column_stack([0.1 * np.sin(t), 0.05 * t, np.zeros_like(t)])
    quat = Rotation.from_rotvec(np.outer(0.3 * t, [0, 0, 1])).as_quat()
    sigma_p, sigma_r = 0.002, math.radians(0.8)
    noisy = Trajectory(
        t,
        position + rng.normal(0, sigma_p, position.shape),
        (
            Rotation.from_rotvec(rng.normal(0, sigma_r, (len(t), 3))) * Rotation.from_quat(quat)
        ).as_quat(),
    )
    est_p, est_r = noisy.noise()
    assert est_p == pytest.approx(sigma_p, rel=0.08)
    assert est_r == pytest.approx(sigma_r, rel=0.08)


def test_glitches_are_isolated_jumps_not_shake_peaks():
    rng = np.random.default_rng(3)
    t = np.arange(300) / 30.0
    shake = np.column_stack([0.03 * np.sin(2 * np.pi * 5.0 * t), np.zeros((300, 2))])
    noisy = shake + rng.normal(0, 0.0015, shake.shape)
    jumped = noisy.copy()
    jumped[[50, 151, 152 + 60]] += [0.0, 0.05, 0.0]  # three isolated 5 cm jumps
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (300, 1))
    kept = Trajectory(t, jumped, quat).reject_glitches()
    assert sorted(set(t) - set(kept.t)) == pytest.approx(t[[50, 151, 212]])
    assert len(Trajectory(t, noisy, quat).reject_glitches()) == 300  # every shake peak stays


def test_smoothing_adapts_to_noise_and_rate():
    # more noise -> longer window; the derivative noise then meets its target
    m_low = choose_half_width(0.0005, 60.0, 0.004)
    m_high = choose_half_width(0.003, 60.0, 0.004)
    assert m_high > m_low
    gain = math.sqrt(3.0 / (m_high * (m_high + 1) * (2 * m_high + 1)))
    assert 0.003 * 60.0 * gain <= 0.004
    # noise-free: central differences (3 samples); noisy: at least MIN_WINDOW
    assert choose_half_width(0.0, 120.0, 0.004) == 1
    assert choose_half_width(1e-5, 120.0, 0.004) == math.ceil(0.1 * 120 / 2)


def test_voxel_grid_derived_from_rate_and_dwell():
    builder = MotionBuilder([0.4, 0.0, 0.2]).dwell(2.0)
    for rate in (30.0, 120.0):
        s = prepare(observed(builder, rate, "none"))
        cell, n_min = grid_parameters(s, DetectionConfig())
        assert cell == pytest.approx(0.02)  # v_rest * min_dwell
        assert n_min == int(0.8 * 1.0 * s.rate)
    # a 1.2 s halt passes the count threshold at any rate, a fast pass does not
    p = np.concatenate([np.zeros((72, 3)), np.linspace([0, 0, 0], [1, 0, 0], 60)])
    counts = voxel_density(p, np.ones(len(p), bool), 0.02)
    assert counts[:72].min() >= 0.8 * 60 and counts[-20:].max() < 0.8 * 60


# ----- each kind on known motions ----------------------------------------------------------
def test_line_speed_direction_and_ramps():
    direction = np.array([0.6, 0.8, 0.0])
    m = MotionBuilder([0.4, -0.1, 0.2]).dwell(1.5)
    m.line(m.position + 0.4 * direction, speed=0.08, ramp=0.5).dwell(1.5)
    found = detect(observed(m, 60.0))
    (cs,) = of_kind(found, "constant_speed")
    assert cs["speed"] == pytest.approx(0.08, rel=0.03)
    (cd,) = of_kind(found, "constant_direction")
    assert math.degrees(math.acos(np.dot(cd["direction"], direction))) < 1.0
    (sb,) = of_kind(found, "speed_below")
    assert sb["max_speed"] == pytest.approx(0.08, abs=0.01)
    (ramp_up,) = of_kind(found, "accelerating")
    (ramp_down,) = of_kind(found, "decelerating")
    assert ramp_up.t_start == pytest.approx(1.5, abs=0.1)
    # one ramp's mean rate at default noise: the estimator's spread is about 12 % (benchmark)
    assert ramp_up["acceleration"] == pytest.approx(0.08 / 0.5, rel=0.3)
    assert ramp_down["acceleration"] == pytest.approx(-0.08 / 0.5, rel=0.3)
    assert ramp_down.t_end == pytest.approx(ramp_down.t_start + 0.5, abs=0.15)
    assert all(0.0 <= f.score <= 1.0 for f in found)


def test_constant_acceleration_value():
    m = MotionBuilder([0.35, -0.2, 0.2]).dwell(1.0)
    m.accelerate([1, 1, 0], acceleration=0.25, duration=0.8).dwell(1.0)
    found = detect(observed(m, 120.0))
    (up,) = of_kind(found, "accelerating")
    (down,) = of_kind(found, "decelerating")
    assert up["acceleration"] == pytest.approx(0.25, rel=0.12)
    assert down["acceleration"] == pytest.approx(-0.25, rel=0.12)
    assert up.t_start == pytest.approx(1.0, abs=0.08) and up.t_end == pytest.approx(1.8, abs=0.1)


def test_rotation_in_place_axis_and_rate():
    axis = np.array([0.0, 0.6, 0.8])
    m = MotionBuilder([0.5, 0.0, 0.25]).dwell(1.2)
    m.rotate(axis, rate=0.6, duration=3.0).dwell(1.2)
    found = detect(observed(m, 60.0))
    (cav,) = of_kind(found, "constant_angular_velocity")
    assert cav["rate"] == pytest.approx(0.6, rel=0.05)
    assert math.degrees(math.acos(np.clip(np.dot(cav["axis"], axis), -1, 1))) < 3.0
    # turning in place is still a halt of the position: one intermediary point... no: the
    # whole demo is one rest from start to goal, so none (start and goal are not reported)
    assert of_kind(found, "intermediary_point") == []


def test_shaking_frequency_and_amplitude():
    m = MotionBuilder([0.5, 0.0, 0.25]).dwell(1.0)
    m.reach([0.5, 0.1, 0.3], 1.5).dwell(0.4)
    m.shake([0, 0, 1], frequency=4.0, amplitude=0.02, duration=2.5).dwell(0.4)
    m.reach([0.45, 0.2, 0.1], 1.5).dwell(1.0)
    found = detect(observed(m, 60.0))
    (sh,) = of_kind(found, "shaking")
    assert sh["frequency"] == pytest.approx(4.0, rel=0.05)
    assert sh["amplitude"] == pytest.approx(0.02, rel=0.15)
    assert abs(np.dot(sh["axis"], [0, 0, 1])) > 0.99
    assert sh.t_start == pytest.approx(2.9, abs=0.15) and sh.t_end == pytest.approx(5.4, abs=0.15)
    # the shake is neither slow motion nor a halt
    assert not any(f.t_end > 3.0 and f.t_start < 5.3 for f in of_kind(found, "speed_below"))


def test_surface_proximity_and_orientation_hold():
    m = MotionBuilder([0.4, -0.2, 0.15]).dwell(1.0)
    m.reach([0.45, -0.1, 0.012], 1.5)
    m.line([0.6, 0.15, 0.012], speed=0.1)
    m.reach([0.6, 0.2, 0.2], 1.5).dwell(1.0)
    found = detect(observed(m, 60.0), [TABLE])
    (sp,) = of_kind(found, "surface_proximity")
    assert sp["surface"] == "table" and sp["distance"] == pytest.approx(0.012, abs=0.002)
    line_start, line_end = 2.5, 2.5 + 0.29 / 0.1 + 0.4
    assert sp.t_start < line_start + 0.2 and sp.t_end > line_end - 0.2
    (hold,) = of_kind(found, "orientation_hold")
    assert hold.t_start == pytest.approx(0.0, abs=0.05) and hold["tolerance"] == pytest.approx(
        math.radians(5)
    )


# ----- edge cases --------------------------------------------------------------------------
def test_no_motion_at_all():
    m = MotionBuilder([0.5, 0.0, 0.2]).dwell(8.0)
    assert detect(observed(m, 30.0, "high")) == []


def test_one_long_pause():
    m = MotionBuilder([0.4, -0.1, 0.2]).dwell(1.0)
    m.reach([0.5, 0.1, 0.3], 1.5).dwell(8.0).reach([0.6, 0.0, 0.1], 1.5).dwell(1.0)
    (ip,) = of_kind(detect(observed(m, 60.0, "high")), "intermediary_point")
    assert ip.t_start == pytest.approx(2.5, abs=0.15) and ip.t_end == pytest.approx(10.5, abs=0.15)
    assert np.linalg.norm(np.subtract(ip["position"], [0.5, 0.1, 0.3])) < 0.005


def test_gap_across_a_feature():
    m = MotionBuilder([0.35, -0.2, 0.2]).dwell(1.0)
    m.line([0.65, 0.2, 0.2], speed=0.07).dwell(1.0)
    demo = observed(m, 60.0)
    mid = 1.0 + 0.5 / 0.07 / 2
    keep = np.abs(demo.t - mid) > 0.3  # a 0.6 s tracking gap in the middle of the line
    gappy = demo.select(keep)
    (cs,) = of_kind(detect(gappy), "constant_speed")
    assert cs.t_start < mid - 2 and cs.t_end > mid + 2
    # a gap longer than signals.MAX_GAP splits the interval instead of bridging it
    keep = np.abs(demo.t - mid) > 1.0
    pieces = of_kind(detect(demo.select(keep)), "constant_speed")
    assert len(pieces) == 2 and all(
        abs(mid - t) > 0.9 for f in pieces for t in (f.t_start, f.t_end)
    )


def test_no_plane_near_the_path():
    far = dict(TABLE, point=[0.5, 0.0, -0.5])
    m = MotionBuilder([0.4, -0.1, 0.2]).dwell(1.0)
    m.line([0.6, 0.1, 0.2], speed=0.1).dwell(1.0)
    assert of_kind(detect(observed(m), [far]), "surface_proximity") == []


def test_too_short_demo_is_input_error():
    traj = Trajectory([0.0, 0.1, 0.2], np.zeros((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1)))
    with pytest.raises(InputError):
        detect(traj)


# ----- generated demos against ground truth ------------------------------------------------
CASES = [
    ("checkout_scan", 30.0, "high", ("intermediary_point", "orientation_hold")),
    ("carry_glass", 60.0, "default", ("speed_below", "constant_speed", "intermediary_point")),
    ("wipe_table", 120.0, "default", ("surface_proximity", "constant_speed")),
    ("pour", 60.0, "default", ("constant_angular_velocity", "intermediary_point")),
    ("shake_bottle", 60.0, "default", ("shaking", "accelerating", "decelerating")),
    ("write_board", 30.0, "default", ("surface_proximity", "constant_direction")),
    ("open_door", 60.0, "none", ("constant_angular_velocity", "constant_direction")),
]


@pytest.mark.parametrize(("task", "rate", "noise", "kinds"), CASES)
def test_generated_demo_matches_truth(task, rate, noise, kinds):
    sim = simulate(task, seed=2, rate=rate, noise=noise)
    truth = [Feature.from_dict(f) for f in label(sim.clean, sim.surfaces, sim.segments)]
    scores = evaluate(truth, detect(sim.demo, sim.surfaces))
    for kind in kinds:
        s = scores[kind]
        assert s.truth > 0, f"{task}: no {kind} truth to test against"
        assert s.fn == 0 and s.fp == 0, f"{task} {rate} Hz {noise}: {kind} {s.to_dict()}"


def test_noise_free_detection_is_exact_per_kind():
    found, truth = [], []
    for task in ("carry_glass", "pour", "shake_bottle"):
        sim = simulate(task, seed=5, rate=120.0, noise="none")
        truth = [Feature.from_dict(f) for f in label(sim.clean, sim.surfaces, sim.segments)]
        found = detect(sim.demo, sim.surfaces)
        for kind, s in evaluate(truth, found).items():
            assert s.fp == 0 and s.fn == 0, f"{task}: {kind} {s.to_dict()}"


def test_features_file_round_trip(tmp_path):
    sim = simulate("wipe_table", seed=0, rate=60.0, noise="default")
    found = detect(sim.demo, sim.surfaces)
    path = tmp_path / "features.json"
    write_features(path, found, demo="demo.csv", parameters={}, surfaces=sim.surfaces)
    back = read_features(path)
    assert [f.to_dict() for f in back.features] == [f.to_dict() for f in found]
    assert back.surfaces[0]["id"] == "table"
    assert [f.id for f in found if f.kind == "constant_speed"][0] == "constant_speed-1"


@needs_data("pointclouds", "pcl")
def test_surface_proximity_on_a_real_cloud():
    from tacit.perception.surfaces import load_scene

    surfaces = load_scene(data_path("pointclouds", "pcl", "table_scene_mug_stereo_textured.pcd"))
    plane = surfaces[0]
    # slide 1.5 cm above the primary plane through its centre, then lift 20 cm off it
    start = plane.point + 0.015 * plane.normal - 0.1 * plane.axes[0]
    m = MotionBuilder(start + 0.2 * plane.normal).dwell(1.0)
    m.reach(start, 1.5).line(start + 0.2 * plane.axes[0], speed=0.08)
    m.reach(start + 0.2 * plane.axes[0] + 0.2 * plane.normal, 1.5).dwell(1.0)
    (sp,) = of_kind(detect(observed(m), surfaces), "surface_proximity")
    assert sp["surface"] == plane.id and sp["distance"] == pytest.approx(0.015, abs=0.003)
    true = [f for f in label(m.build(), [plane.to_dict()], m.segments) if f["kind"] == sp.kind]
    iou = common.interval_iou([[sp.t_start, sp.t_end]], [[true[0]["t_start"], true[0]["t_end"]]])
    assert len(true) == 1 and iou[0, 0] > 0.9


def test_per_kind_detectors_agree_with_detect():
    from tacit.features.detect import DETECTORS, detect_signals

    sim = simulate("shake_bottle", seed=1, rate=60.0, noise="default")
    s = prepare(sim.demo)
    everything = detect_signals(s, sim.surfaces)
    for kind, fn in DETECTORS.items():
        alone = fn(s, DetectionConfig(), sim.surfaces)
        assert [f.to_dict() for f in alone] == [f.to_dict() for f in of_kind(everything, kind)]


def test_short_and_sparse_demos_never_crash():
    rng = np.random.default_rng(0)
    for trial in range(60):
        n = int(rng.integers(2, 60))
        t = np.cumsum(rng.uniform(0.001, 0.6 if trial % 3 == 0 else 0.05, n))
        p = np.cumsum(rng.normal(0, [0.0, 0.001, 0.02][trial % 3], (n, 3)), axis=0)
        q = Rotation.random(n, random_state=trial).as_quat()
        try:
            found = detect(Trajectory(t, p, q), [TABLE])
        except InputError:
            continue
        assert all(f.t_start <= f.t_end and 0.0 <= f.score <= 1.0 for f in found)


def test_circular_stirring_is_not_shaking():
    # six fast 2 cm circles: the velocity turns continuously, never by more than 120 deg at once
    m = MotionBuilder([0.5, 0.0, 0.25]).dwell(1.0)
    m.circle([0.5, 0.02, 0.25], speed=2 * np.pi * 0.02 * 3.0, turns=6, ramp=0.2).dwell(1.0)
    assert of_kind(detect(observed(m, 60.0)), "shaking") == []


def test_slow_line_just_above_v_rest_stays_one_interval():
    m = MotionBuilder([0.4, -0.15, 0.2]).dwell(1.2)
    m.line([0.45, 0.15, 0.22], speed=0.03).dwell(1.2)  # 1.5 v_rest for 10 s
    found = detect(observed(m, 60.0))
    truth = [Feature.from_dict(f) for f in label(m.build(), (), m.segments)]
    for kind in ("speed_below", "constant_speed", "constant_direction"):
        (det,) = of_kind(found, kind)
        (true,) = of_kind(truth, kind)
        iou = common.interval_iou([[det.t_start, det.t_end]], [[true.t_start, true.t_end]])
        assert iou[0, 0] > 0.9, kind


def _blurred(clean: Trajectory, rate: float, rest: float, moving: float, seed: int):
    """A camera tracker whose jitter grows with the tag's speed (motion blur): per-axis sigma
    ``rest`` [m] on a still tag, ``moving`` [m] along x and z (the depth and one image axis) and
    a fifth of it along y once the tag moves at 0.05 m/s or more; orientation likewise."""
    rng = np.random.default_rng(seed)
    t = clean.t[0] + np.arange(int(clean.duration * rate) + 1) / rate
    position, quat = clean.sample(t)
    speed = np.linalg.norm(np.gradient(position, t, axis=0), axis=1)
    blur = np.clip(speed / 0.05, 0.0, 1.0)[:, None] * np.array([1.0, 0.2, 1.0])
    sigma = rest + (moving - rest) * blur
    jitter = Rotation.from_rotvec(rng.normal(size=(len(t), 3)) * sigma / 0.02 * math.radians(1))
    return Trajectory(t, position + rng.normal(size=position.shape) * sigma,
                      (jitter * Rotation.from_quat(quat)).as_quat())  # fmt: skip


def test_noise_that_grows_while_moving_is_measured_where_the_object_moves():
    """A still tag is tracked to 0.1 mm, a moving one to 0.5 mm (motion blur, mostly in two
    axes): the whole demo's MAD is that of its typical (still) sample, the noise the speed
    features see is that of the moving samples. prepare measures both and smooths for the
    larger, so that the slow carry's ramps, just above 0.1 m/s^2, are found and its direction
    is one (with the whole demo's noise, 2 of 8 falls were missed and the direction split in 7
    pieces); a tracker whose noise does not change keeps its one estimate."""
    from tacit.features.detectors.signals import demo_noise, moving_noise

    m = MotionBuilder([0.4, -0.1, 0.2]).dwell(3.0)
    m.line(m.position + np.array([0.0, 0.4, 0.0]), speed=0.064, ramp=0.5).dwell(3.0)
    clean = m.build()
    truth = [Feature.from_dict(f) for f in label(clean)]
    ramps = [f for f in truth if f.kind in ("accelerating", "decelerating")]
    assert len(ramps) == 2 and all(not f["optional"] for f in ramps)
    for seed in range(8):
        demo = _blurred(clean, 30.0, 0.0001, 0.0005, seed)
        white_p = demo_noise(demo.reject_glitches())[0]
        s = prepare(demo)
        moving_p, _ = moving_noise(demo.reject_glitches(), s, 0.02)
        assert white_p < 0.0002 and moving_p > 2.0 * white_p, (white_p, moving_p)
        assert s.sigma_p > 1.5 * white_p  # smoothed for the noise while moving
        score = evaluate(truth, detect(demo))
        for kind in ("accelerating", "decelerating", "constant_direction"):
            got = (score[kind].tp, score[kind].fp, score[kind].fn)
            assert got == (1, 0, 0), (seed, kind, got)
    # the generator's tracker: the same noise everywhere, the same one estimate
    demo = observed(m, 30.0)
    white_p, white_r, _, _ = demo_noise(demo.reject_glitches())
    s = prepare(demo)
    assert (s.sigma_p, s.sigma_r) == (white_p, white_r)
    assert moving_noise(demo.reject_glitches(), s, 0.02)[0] == pytest.approx(white_p, rel=0.25)
