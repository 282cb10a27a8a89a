"""The contract's matching rule (docs/formats.md) and ``tacit evaluate``."""

from __future__ import annotations

import json

import pytest

from tacit.cli import main
from tacit.features.evaluate import confusion_table, evaluate, match_kind, summary_table
from tacit.features.io import Feature, write_features


def f(kind, t0, t1, id=None, optional=False, **fields):
    return Feature(id or f"{kind}-{t0}", kind, t0, t1, 1.0, True, optional, fields)


def test_iou_threshold_is_inclusive_at_one_half():
    truth = [f("constant_speed", 0.0, 2.0, speed=0.1)]
    assert match_kind("constant_speed", truth, [f("constant_speed", 1.0, 2.0)]).tp == 1  # 0.5
    s = match_kind("constant_speed", truth, [f("constant_speed", 1.01, 2.0)])
    assert (s.tp, s.fp, s.fn) == (0, 1, 1)


def test_intermediary_points_also_need_close_positions():
    truth = [f("intermediary_point", 1.0, 3.0, position=[0.5, 0.0, 0.2])]
    near = f("intermediary_point", 1.1, 3.0, position=[0.5, 0.049, 0.2])
    far = f("intermediary_point", 1.1, 3.0, position=[0.5, 0.051, 0.2])
    assert match_kind("intermediary_point", truth, [near]).tp == 1
    s = match_kind("intermediary_point", truth, [far])
    assert (s.tp, s.fp, s.fn) == (0, 1, 1)


def test_matching_is_one_to_one_and_maximal():
    truth = [f("accelerating", 0.0, 1.0, "a"), f("accelerating", 1.0, 2.0, "b")]
    # d1 overlaps a well and b a little; d2 only b: the assignment must pair d1-a, d2-b
    dets = [f("accelerating", 0.0, 1.2, "d1"), f("accelerating", 1.1, 2.0, "d2")]
    s = match_kind("accelerating", truth, dets)
    assert (s.tp, s.fp, s.fn) == (2, 0, 0)
    assert {(m.detection, m.truth) for m in s.matches} == {("d1", "a"), ("d2", "b")}
    # two detections on one truth: one TP and one FP
    s = match_kind(
        "accelerating", truth[:1], [f("accelerating", 0, 1, "x"), f("accelerating", 0, 1, "y")]
    )
    assert (s.tp, s.fp, s.fn) == (1, 1, 0)
    assert s.precision == 0.5 and s.recall == 1.0 and s.f1 == pytest.approx(2 / 3)


def test_kinds_are_matched_separately():
    scores = evaluate([f("accelerating", 0, 1)], [f("decelerating", 0, 1)])
    assert scores["accelerating"].fn == 1 and scores["decelerating"].fp == 1


def test_optional_truth_costs_nothing_and_counts_nothing():
    opt = f("speed_below", 0.0, 2.0, "opt", optional=True)
    req = f("speed_below", 5.0, 7.0, "req")
    # missing optional truth: no false negative
    s = match_kind("speed_below", [opt, req], [f("speed_below", 5.0, 7.0)])
    assert (s.tp, s.fp, s.fn, s.ignored) == (1, 0, 0, 0)
    # a detection matching optional truth is ignored
    s = match_kind("speed_below", [opt], [f("speed_below", 0.1, 2.0)])
    assert (s.tp, s.fp, s.fn, s.ignored) == (0, 0, 0, 1)
    # a detection mostly (> 50 %) inside optional truth, but not matching it, is ignored
    s = match_kind("speed_below", [opt], [f("speed_below", 1.2, 2.6)])  # 0.8 of 1.4 inside
    assert (s.tp, s.fp, s.ignored) == (0, 0, 1)
    # less than half inside: a false positive
    s = match_kind("speed_below", [opt], [f("speed_below", 1.5, 3.0)])  # 0.5 of 1.5 inside
    assert (s.tp, s.fp, s.ignored) == (0, 1, 0)
    assert s.precision == 0.0 and s.recall is None


def test_required_truth_wins_the_assignment():
    req = f("constant_speed", 0.0, 2.0, "req")
    opt = f("constant_speed", 0.0, 1.9, "opt", optional=True)
    s = match_kind("constant_speed", [req, opt], [f("constant_speed", 0.0, 1.9, "d")])
    assert (s.tp, s.fn, s.ignored) == (1, 0, 0) and s.matches[0].truth == "req"


def test_most_matches_win_over_higher_iou():
    # twenty detections each matching their truth at IoU 0.6, or the previous truth at IoU 1:
    # twenty matches beat nineteen perfect ones
    s = 0.25  # (1 - s) / (1 + s) = 0.6
    truth = [f("constant_speed", (i + 1) * s, (i + 1) * s + 1, f"t{i}") for i in range(20)]
    dets = [f("constant_speed", i * s, i * s + 1, f"d{i}") for i in range(20)]
    score = match_kind("constant_speed", truth, dets)
    assert (score.tp, score.fp, score.fn) == (20, 0, 0)
    assert all(m.iou == pytest.approx(0.6) for m in score.matches)


def test_tables_print_counts():
    scores = evaluate([f("shaking", 0, 2)], [f("shaking", 0, 2), f("shaking", 5, 6)])
    text = confusion_table(scores["shaking"])
    assert "predicted +" in text and "precision  50.0 %" in text and "recall 100.0 %" in text
    assert "shaking" in summary_table(scores)


def test_evaluate_cli(tmp_path, capsys):
    truth = [f("shaking", 0.0, 2.0, "shaking-1", frequency=3.0, amplitude=0.02)]
    dets = [
        Feature(
            "shaking-1",
            "shaking",
            0.1,
            2.0,
            0.9,
            None,
            False,
            {"frequency": 3.1, "amplitude": 0.02},
        ),
        Feature(
            "shaking-2",
            "shaking",
            5.0,
            6.0,
            0.6,
            None,
            False,
            {"frequency": 2.0, "amplitude": 0.01},
        ),
    ]
    write_features(tmp_path / "labels.json", truth)
    write_features(tmp_path / "features.json", dets)
    assert (
        main(
            [
                "evaluate",
                "--truth",
                str(tmp_path / "labels.json"),
                str(tmp_path / "features.json"),
                "--json",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["kinds"]["shaking"]["tp"] == 1 and doc["kinds"]["shaking"]["fp"] == 1
    assert doc["kinds"]["shaking"]["precision"] == 0.5
    assert (
        main(["evaluate", "--truth", str(tmp_path / "labels.json"), str(tmp_path / "nope.json")])
        == 2
    )
    assert "nope.json" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text(
        '{"format": "tacit.features", "version": 1, "features": [{"id": "x"}]}'
    )
    assert (
        main(["evaluate", "--truth", str(tmp_path / "bad.json"), str(tmp_path / "features.json")])
        == 2
    )
    assert "bad.json" in capsys.readouterr().err
