"""Rates from 10 Hz to 1 kHz: one named phase is one feature at both ends.

At 10 Hz a generated tracker (default noise: jitter, tremor, dropouts, glitches); at 1 kHz a
kinesthetic-like recorder, whose consecutive samples differ by micrometres while the hand
trembles by most of a millimetre at 8-12 Hz: noise that only shows on the samples thinned to a
tracker's rate (``signals.demo_noise``) and that averaging neighbours does not remove.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tacit.features.detect import detect
from tacit.features.detectors.signals import NOISE_RATE, demo_noise, prepare
from tacit.features.evaluate import evaluate
from tacit.features.io import Feature
from tacit.features.truth import label
from tacit.perception.synthetic import TASKS
from tacit.perception.synthetic.noise import NoiseModel, noise_model, observe

# the kinds of phases a person names (ramps at 10 Hz are 3 samples long; shakes above 5 Hz
# cannot be sampled at 10 Hz)
NAMED = (
    "intermediary_point",
    "surface_proximity",
    "speed_below",
    "constant_speed",
    "constant_angular_velocity",
    "orientation_hold",
    "axis_hold",
)
KINESTHETIC = NoiseModel(
    position_sigma=0.00005,  # [m] encoder-level white noise
    orientation_sigma=math.radians(0.02),
    tremor_amplitude=0.0008,  # [m] the hand's tremor, 8-12 Hz
    timing_jitter=0.02,
    dropout_rate=0.0,
    outlier_rate=0.0,
    flip_rate=0.0,
)


def _run(task: str, rate: float, model: NoiseModel, seed: int = 0):
    rng = np.random.default_rng(seed)
    builder, scene = TASKS[task](rng)
    clean = builder.build(task)
    demo = observe(clean, rate, model, rng)
    truth = [Feature.from_dict(f) for f in label(clean, scene.surfaces(), builder.segments)]
    return demo, truth, evaluate(truth, detect(demo, scene.surfaces()))


@pytest.mark.parametrize(
    ("rate", "model"), [(10.0, noise_model("default")), (1000.0, KINESTHETIC)], ids=["10Hz", "1kHz"]
)
@pytest.mark.parametrize("task", ["write_board", "wipe_table", "carry_glass", "write_easel"])
def test_named_phases_are_one_feature_each_at_10_hz_and_1_khz(task, rate, model):
    _, truth, scores = _run(task, rate, model)
    for kind in NAMED:
        s = scores[kind]
        assert (s.fp, s.fn) == (0, 0), (kind, s.matches, s.false_positives, s.false_negatives)
    contacts = [f for f in truth if f.kind == "surface_proximity" and not f.optional]
    assert scores["surface_proximity"].tp == len(contacts)  # one contact per stroke or wipe


def test_tremor_at_1_khz_is_noise_at_a_trackers_scale():
    demo, _, _ = _run("write_board", 1000.0, KINESTHETIC)
    white_p, _, slow_p, _ = demo_noise(demo.reject_glitches())
    assert white_p < 0.0001 < 0.0004 < slow_p  # micrometres sample to sample, tremor thinned
    s = prepare(demo)
    # the velocity window is what a NOISE_RATE tracker of that tremor would need, not the
    # 0.1 s minimum that the per-sample noise alone allows
    assert s.window_v > 2.0 / NOISE_RATE * 2 and s.speed_noise < 0.02 / 4
    # white noise at 1 kHz (the generator's tracker model) is white at every scale
    white = observe(
        *_clean("write_board"), 1000.0, noise_model("default"), np.random.default_rng(1)
    )
    assert demo_noise(white.reject_glitches())[2] == 0.0


def _clean(task: str):
    builder, _ = TASKS[task](np.random.default_rng(0))
    return (builder.build(task),)
