"""Re-solving after an edit (``--warm-start``) and the wall-time line the command ends with.

A solve writes its solution and multipliers (``solver_state.npz``); a later run of the same
structure (a tolerance changed) starts IPOPT from them and still holds every constraint, one of
another structure (a longer task: more knots) is told in one line that the state does not apply
and solves as usual; a folder without the state is a bad input naming ``--warm-start``.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from test_problem import _tilted_spec

from tacit.cli import main
from tacit.core.errors import InputError
from tacit.features.spec import save_spec
from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct
from tacit.reconstruction.resume import STATE_FILE, read_state
from tacit.reconstruction.timing import Stopwatch

CONFIG = ReconstructionConfig(show_progress=False, replay_html=False, plots=False)


@pytest.fixture(scope="module")
def first(robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("first")
    run = reconstruct(_tilted_spec(20.0), robot, None, CONFIG).save(out / "run")
    return run, out / "run"


def test_the_state_written_is_the_solution_and_its_multipliers(first):
    run, folder = first
    state = read_state(folder)
    assert state.structure == run.result.problem.structure and len(state.structure) == 16
    np.testing.assert_array_equal(state.x, run.result.x)
    assert len(state.lam_g) == len(run.result.problem.g_lb)
    assert np.any(state.lam_g != 0.0)  # the active rows carry multipliers


def test_a_changed_tolerance_starts_from_the_previous_solution(robot, first):
    _, folder = first
    config = replace(CONFIG, warm_start_from=folder)
    run = reconstruct(_tilted_spec(10.0), robot, None, config)
    assert run.metrics["optimized"]["solver"]["warm_start"] == "previous solution"
    assert run.metrics["optimized"]["all_held"], run.metrics["optimized"]
    assert run.notes == ()
    assert run.timings.notes["solve"] == "from the previous solution"


def test_another_structure_is_told_and_solved_as_usual(robot, first):
    _, folder = first
    longer = replace(_tilted_spec(20.0), duration=5.0)
    run = reconstruct(longer, robot, None, replace(CONFIG, warm_start_from=folder))
    assert run.metrics["optimized"]["solver"]["warm_start"] == "inverse kinematics"
    assert len(run.notes) == 1 and "structure changed" in run.notes[0]
    assert run.metrics["optimized"]["all_held"]


def test_a_folder_without_a_state_is_a_bad_input(robot, tmp_path):
    with pytest.raises(InputError) as err:
        reconstruct(_tilted_spec(20.0), robot, None, replace(CONFIG, warm_start_from=tmp_path))
    assert err.value.where == "--warm-start" and STATE_FILE in err.value.reason
    (tmp_path / STATE_FILE).write_bytes(b"not an npz")
    with pytest.raises(InputError, match="is not a solver state"):
        read_state(tmp_path)


def test_the_command_ends_with_its_wall_time_in_parts(first, tmp_path, capsys):
    _, folder = first
    spec = tmp_path / "spec.json"
    save_spec(_tilted_spec(15.0), spec)
    argv = ["reconstruct", str(spec), "--no-html", "--no-plots", "--out", str(tmp_path / "o"),
            "--warm-start", str(folder)]  # fmt: skip
    assert main(argv) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("wall time ")
    for part in ("start ", "build ", "solve ", "metrics ", "outputs "):
        assert part in last
    assert "(from the previous solution)" in last
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["optimized"]["solver"]["warm_start"] == "previous solution"


def test_the_line_adds_up_to_the_wall_time():
    watch = Stopwatch()
    watch.add("build", 1.0)
    watch.add("solve", 0.5)
    watch.add("build", 0.25)
    watch.notes["build"] = "solver built"
    assert watch.line(2.0, 0.125) == (
        "wall time 2.00 s: start 0.12 s, build 1.25 s (solver built), solve 0.50 s, other 0.12 s"
    )
    assert watch.line() == "wall time 1.75 s: build 1.25 s (solver built), solve 0.50 s"
