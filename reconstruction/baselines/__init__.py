"""The methods tacit's optimiser is compared with: one module per baseline, one protocol.

``base.py`` holds the protocol (:class:`~reconstruction.baselines.base.Baseline`: a name and an
object path in the spec's time), the parsing of ``--baselines`` and :func:`run_baselines`, which
turns every baseline's path into joints by naive cloning's IK on the same robot, base and grasp.
Every other module here is one baseline and registers itself on import:

- ``cloned``: the raw demonstration, noise and all (``reconstruction.cloning``);
- ``dmp``: a Cartesian dynamic movement primitive of the smoothed demonstration, configured
  with the spec's start and goal (``movement_primitives``);
- ``keyframes``: keyframe LfD, minimum-jerk segments through start, waypoints and goal.

``BASELINES`` maps each name to its class, in ``ORDER`` (the order of the methods' columns).
"""

from __future__ import annotations

import importlib
import pkgutil

_NOT_BASELINES = {"base"}

for _module in pkgutil.iter_modules(__path__):
    if _module.name not in _NOT_BASELINES:
        importlib.import_module(f"{__name__}.{_module.name}")

from tacit.reconstruction.baselines.base import (  # noqa: E402
    ALL,
    NONE,
    Baseline,
    BaselineInputs,
    check_inputs,
    parse_baselines,
    registry,
    run_baselines,
)

BASELINES: dict[str, type[Baseline]] = registry()
DEFAULT = ("cloned",)  # with a demonstration; the optimiser alone without one

__all__ = [
    "ALL",
    "BASELINES",
    "DEFAULT",
    "NONE",
    "Baseline",
    "BaselineInputs",
    "check_inputs",
    "parse_baselines",
    "registry",
    "run_baselines",
]
