"""The files of a reconstruction folder (docs/formats.md, Reconstruction outputs)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from tacit.reconstruction.io import write_joint_csv
from tacit.reconstruction.metrics import write_metrics
from tacit.reconstruction.resume import STATE_FILE, write_state

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.reconstruct import Reconstruction, ReconstructionConfig
    from tacit.robots.registry import Robot


def write_outputs(
    out: Path,
    run: Reconstruction,
    arm: Robot,
    spec: TaskSpec,
    demo: Trajectory | None,
    surfaces: Any,
    config: ReconstructionConfig,
) -> None:
    """Write optimized.csv, every baseline's <method>.csv, the solver state, metrics.json,
    replay.html and the plots into ``out`` (``demo`` in spec time, as ``Reconstruction.demo``)."""
    for name, replay in run.replays().items():  # optimized.csv, cloned.csv, ...
        write_joint_csv(out / f"{name}.csv", replay.t, replay.q, arm.joint_names)
    if run.result.lam_g is not None:  # what --warm-start of a later run starts from
        write_state(out / STATE_FILE, run.result.problem.structure, run.result)
    write_metrics(out / "metrics.json", run.metrics)
    if config.replay_html:
        from tacit.reconstruction.viewer import write_replay_html

        write_replay_html(
            out,
            arm,
            run.replays(),
            spec=spec,
            demo=demo,
            surfaces=surfaces,
            obstacles=run.metrics.get("world", {}).get("obstacles"),
            collisions={m: run.metrics[m].get("collisions") for m in run.replays()},
        )
    if config.plots:
        from tacit.reconstruction.plots import plot_reconstruction

        plot_reconstruction(
            out,
            arm,
            run.replays(),
            spec=spec,
            demo=demo,
            metrics=run.metrics,
        )
