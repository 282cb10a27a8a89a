"""``decelerating``: the speed falls at least at ``min_acceleration`` for at least
``min_duration``; a detail of the movement it lies in, or of the halt it settles into. Read off
the same segmentation of the speed profile as ``accelerating``, and tuned with it."""

from __future__ import annotations

from tacit.features.kinds.accelerating import Accelerating


class Decelerating(Accelerating):
    kind = "decelerating"
    ORDER = 70
    COLOR = "#bcbd22"
    TUNE = ()  # the acceleration group's settings are accelerating's
