"""``cloned``: naive demonstration cloning, the baseline that knows nothing about the task.

Its object path is the raw demonstration itself: every valid tracked pose, noise, glitches and
all, at the demonstration's own timestamps (a tracker slower than the 20 Hz replay rate is
sampled up, linearly, noise and all, so that ``cloned.csv`` is at least 20 Hz too). An edited
spec cannot change it. The IK is ``reconstruction.cloning.clone``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from tacit.core.trajectory import Trajectory
from tacit.reconstruction.baselines.base import Baseline, BaselineInputs


class Cloned(Baseline):
    """Replay the raw demonstrated poses."""

    name: ClassVar[str] = "cloned"
    ORDER: ClassVar[int] = 10
    needs_demo: ClassVar[bool] = True
    summary: ClassVar[str] = "naive cloning: IK of every raw demonstrated pose"

    def object_path(self, inputs: BaselineInputs) -> Trajectory:
        from tacit.reconstruction.reference import MIN_REPLAY_RATE

        demo = inputs.demo
        if demo is None:
            raise ValueError("cloned needs a demonstration")
        return demo if demo.rate >= MIN_REPLAY_RATE else demo.resample(MIN_REPLAY_RATE, np.inf)
