"""``tacit tune``: a grid search that recovers detector settings from labels, on Dask too."""

from __future__ import annotations

import contextlib
import io
import math
import shutil
from pathlib import Path

import pytest

from tacit.cli import main
from tacit.core.fileio import write_json
from tacit.features.config import DetectionConfig
from tacit.features.io import KINDS
from tacit.features.truth import label, labels_document
from tacit.perception.synthetic import simulate
from tacit.tune import GROUPS, Setting, _pick, split

TASKS = ("checkout_scan", "carry_glass", "pour", "turn_knob", "mixed", "checkout_scan", "pour")
# a starting configuration far from the one the labels were made with (the contract's)
BAD = "[intermediary_point]\nmin_dwell = 4.0\n\n[speed_below]\nthreshold = 0.2\n"


@pytest.fixture(scope="module")
def labelled(tmp_path_factory) -> Path:
    """Seven demos (30 Hz, no scene) labelled by definition with the default settings."""
    root = tmp_path_factory.mktemp("tune")
    config = DetectionConfig()
    for i, task in enumerate(TASKS):
        sim = simulate(task, seed=i, rate=30.0, noise="default")
        folder = root / f"{task}_{i}"
        folder.mkdir()
        sim.demo.write(folder / "demo.csv")
        labels = label(sim.clean, sim.surfaces, sim.segments, config)
        write_json(folder / "labels.json", labels_document(labels, sim.surfaces, config))
    (root / "unlabelled").mkdir()
    sim.demo.write(root / "unlabelled" / "demo.csv")  # left out: nothing to score
    return root


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _tune(labelled: Path, tmp_path: Path, *flags: str) -> tuple[int, str, str, Path]:
    tmp_path.mkdir(parents=True, exist_ok=True)
    start = tmp_path / "start.toml"
    start.write_text(BAD)
    out = tmp_path / "tuned.toml"
    argv = ["tune", str(labelled), "--kinds", "intermediary_point", "speed_below"]
    argv += ["--config", str(start), "--out", str(out), *flags]
    return (*_run(argv), out)


def _f1_rows(printed: str) -> dict[str, list[float | None]]:
    rows = {}
    for line in printed.splitlines():
        parts = line.split()
        if parts and parts[0] in ("intermediary_point", "speed_below", "all") and len(parts) >= 5:
            rows[parts[0]] = [None if p == "-" else float(p) for p in parts[1:5]]
    return rows


def test_tune_recovers_the_settings_of_the_labels(labelled, tmp_path):
    code, printed, errors, out = _tune(labelled, tmp_path, "--workers", "0", "--seed", "1")
    assert code == 0, errors
    assert "on 7 labelled demo(s)" in printed  # the unlabelled demo is left out
    assert "5 training demo(s), 2 held out (seed 1)" in printed
    tuned = DetectionConfig.load(out)  # what `tacit detect --config` reads
    assert tuned.speed_below.threshold == 0.1  # the labels' threshold is on the grid
    # the shortest true dwell of the training demos lasts 2.2 s (and looks shorter through noise)
    assert tuned.intermediary_point.min_dwell < 2.2
    assert tuned.intermediary_point.min_separation == 0.05  # nothing to gain: not moved
    assert tuned.constant_speed == DetectionConfig().constant_speed  # not a tuned kind
    rows = _f1_rows(printed)
    for kind in ("intermediary_point", "speed_below", "all"):
        assert rows[kind][1] == 100.0 and rows[kind][0] < 70.0, kind  # training F1
    held_before, held_after = rows["all"][2:]
    # and on the demos it never saw ("all" also scores the movements between the rests the
    # intermediary-point settings define, most of which the bad start already finds)
    assert held_after == 100.0 and held_before < 80.0
    assert "speed_below.threshold: 0.2 -> 0.1" in printed
    text = out.read_text()
    assert text.startswith("# tacit tune: detector settings fitted to")
    assert "[constant_speed]" not in text
    code, _, _ = _run(["detect", str(labelled / "pour_2" / "demo.csv"), "--config", str(out),
                       "--out", str(tmp_path / "f.json")])  # fmt: skip
    assert code == 0


def test_tune_on_a_local_cluster_gives_the_same_config(labelled, tmp_path):
    code, printed, errors, out = _tune(labelled, tmp_path / "serial", "--workers", "0")
    assert code == 0, errors
    code, printed_dask, errors, out_dask = _tune(labelled, tmp_path / "dask", "--workers", "2")
    assert _f1_rows(printed)["all"][1] == 100.0
    assert code == 0, errors
    assert "(Dask)" in printed_dask
    assert out_dask.read_text().splitlines()[1:] == out.read_text().splitlines()[1:]
    assert _f1_rows(printed_dask) == _f1_rows(printed)


def test_split_and_grid():
    demos = list(range(10))
    train, held = split(demos, 0.3, 0)
    assert len(held) == 3 and sorted(train + held) == demos
    assert split(demos, 0.3, 0) == (train, held)  # seeded
    assert split(demos[:2], 0.3, 0)[1] and split(demos[:2], 0.3, 0)[0]  # one of each
    assert split(demos, 0.0, 0) == (demos, [])
    assert Setting("a", "b").candidates(0.1) == [0.05, 0.07, 0.085, 0.1, 0.12, 0.14, 0.2]
    assert Setting("a", "b", low=2).candidates(4) == [2, 3, 4, 5, 6]
    assert Setting("a", "b", low=2).candidates(3) == [2, 3, 4, 5]
    angle = Setting("s", "r", high=math.radians(175)).candidates(math.radians(120))
    assert max(angle) == pytest.approx(math.radians(175), abs=1e-5)  # 6 digits
    # a tie keeps the current value; else the candidate nearest the start
    assert _pick([1, 2, 3], [0.5, 0.9, 0.9], 3, 1) == 2
    assert _pick([1, 2, 3, 4], [0.9, 0.5, 0.5, 0.9], 2, 3) == 3
    assert _pick([1, 2], [None, None], 2, 1) == 1
    # every tunable setting exists in the config, and each feature kind is tuned exactly once
    defaults = DetectionConfig().to_dict()
    assert all(s.key in defaults[s.section] for g in GROUPS for s in g.settings)
    kinds = [k for g in GROUPS for k in g.kinds]
    assert sorted(kinds) == sorted(KINDS)
    assert not [s for g in GROUPS for s in g.settings if s.section == "motion"]


def test_bad_tune_arguments_exit_2(labelled, tmp_path):
    cases = [
        (["--out", str(tmp_path / "c.yaml")], "expected a .toml output file"),
        (["--out", str(tmp_path / "c.toml"), "--kinds", "wobble"], "unknown kind 'wobble'"),
        (["--out", str(tmp_path / "c.toml"), "--holdout", "1"], "expected a fraction"),
        (["--out", str(tmp_path / "c.toml"), "--rounds", "0"], "expected at least 1 round"),
    ]
    for flags, message in cases:
        code, _, errors = _run(["tune", str(labelled), *flags])
        assert code == 2 and message in errors, flags
    lonely = tmp_path / "lonely"
    (lonely / "a").mkdir(parents=True)
    shutil.copy(labelled / "unlabelled" / "demo.csv", lonely / "a" / "demo.csv")
    code, _, errors = _run(["tune", str(lonely), "--out", str(tmp_path / "c.toml")])
    assert code == 2 and "no demo has a labels.json" in errors
    assert not (tmp_path / "c.toml").exists()


def test_a_corrupt_demo_is_one_line_and_exit_4_as_in_batch(labelled, tmp_path, capfd):
    """The policy of ``tacit batch``: the demo is left out with one line on stderr, no Dask
    worker traceback, the tuning goes on and writes its file, exit 4."""
    root = tmp_path / "set"
    for name in ("checkout_scan_0", "pour_2"):
        shutil.copytree(labelled / name, root / name)
    (root / "broken_8").mkdir()
    (root / "broken_8" / "demo.csv").write_text("t,x,y,z,qx,qy,qz,qw\n0,1,2,3,0,0,0,1\n0.1,1,2\n")
    shutil.copy(labelled / "pour_2" / "labels.json", root / "broken_8")
    out = tmp_path / "tuned.toml"
    argv = ["tune", str(root), "--kinds", "speed_below", "--holdout", "0", "--rounds", "1"]
    for workers in ("0", "1"):
        capfd.readouterr()
        code = main([*argv, "--workers", workers, "--out", str(out)])
        printed, errors = capfd.readouterr()
        assert code == 4, errors
        demo = root / "broken_8" / "demo.csv"
        assert [ln for ln in errors.splitlines() if "broken_8" in ln] == [
            f"tacit tune: broken_8: {demo}: fewer than 2 valid frames (1 with a full pose)"
        ], errors
        assert "Traceback" not in errors and "Compute Failed" not in errors, errors
        assert "left out 1 demo(s) that failed: broken_8" in printed
        assert "2 training demo(s)" in printed and out.is_file()
        out.unlink()
