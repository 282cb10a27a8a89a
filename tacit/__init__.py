"""tacit: learn what matters in a task from one demonstration and replay it on a robot arm.

The stages install under this one name: ``tacit.core`` (shared types), ``tacit.perception``
(recordings, tracking, surfaces), ``tacit.features`` (detection, approval, the task spec),
``tacit.robots`` (arms and their kinematics) and ``tacit.reconstruction`` (the optimiser, its
baselines, the judge and the viewer). The pipeline from Python (``tacit.api``)::

    import tacit
    demo = tacit.read_demo("demo.csv")
    features = tacit.detect(demo, scene="scene.ply")
    spec = tacit.compile_spec(features.approve(kinds=["intermediary_point"]), demo)
    result = tacit.reconstruct(spec, demo=demo)
    result.held, result.save("out/")

Names are loaded when first used, so ``import tacit`` imports none of the stages.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tacit.api import compile_spec, detect, read_demo, reconstruct
    from tacit.core.errors import InputError, TacitError

__version__ = "0.1.0"

# public name -> the module that defines it
_LAZY = {
    "read_demo": "tacit.api",
    "detect": "tacit.api",
    "compile_spec": "tacit.api",
    "reconstruct": "tacit.api",
    "InputError": "tacit.core.errors",
    "TacitError": "tacit.core.errors",
}

__all__ = ["InputError", "TacitError", "compile_spec", "detect", "read_demo", "reconstruct"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'tacit' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
