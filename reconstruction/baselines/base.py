"""The protocol of a baseline: what researchers would use instead of tacit's optimiser.

A baseline turns the task into an **object trajectory** (object2world over time, the spec's
times) without tacit's constraint rows; :func:`run_baselines` turns every selected baseline's
path into joints by the same damped least-squares IK that naive cloning uses
(``reconstruction.cloning.clone``, ``robots.ik``), on the same robot, base and grasp, each IK
seeded from the same start configuration. The independent checker then judges each like the
optimised replay (``reconstruction.metrics``).

A baseline is one module in this package: a subclass of :class:`Baseline` with a ``name``, an
``ORDER`` (its column among the methods), ``needs_demo`` and ``object_path``. Subclassing
registers it (see :func:`registry`); ``tacit reconstruct --baselines`` and the comparison pick it
up.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.features.spec import TaskSpec

if TYPE_CHECKING:
    from tacit.reconstruction.cloning import CloneResult
    from tacit.robots.registry import Robot


@dataclass(frozen=True, eq=False)
class BaselineInputs:
    """What every baseline may use, all in spec time (seconds from the demonstration's start).

    spec: the task spec (its start, goal and constraints; an edited spec moves them).
    t: (K,) [s] the replay times a baseline is sampled at: the optimised replay's knots, so
       that both are judged on the same samples (naive cloning keeps the demonstration's own).
    demo: the raw demonstration (object2world), or None.
    reference: the smoothed demonstration (``reconstruct.smoothed_reference``), or None.
    """

    spec: TaskSpec
    t: np.ndarray
    demo: Trajectory | None = None
    reference: Trajectory | None = None


_REGISTRY: dict[str, type[Baseline]] = {}


class Baseline:
    """One method beside the optimiser. Class attributes: ``name`` (the method's name in
    ``--baselines``, ``metrics.json`` and ``<name>.csv``), ``ORDER`` (methods are listed in it),
    ``needs_demo`` and ``summary`` (one line for ``--help`` and the README)."""

    name: ClassVar[str] = ""
    ORDER: ClassVar[int] = 1000
    needs_demo: ClassVar[bool] = True
    summary: ClassVar[str] = ""

    def __init__(self, config: Any = None):
        self.config = config  # the baseline's own settings (a frozen dataclass), None: defaults

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if cls.name:
            _REGISTRY[cls.name] = cls

    def object_path(self, inputs: BaselineInputs) -> Trajectory:
        """The object's poses (object2world) at the times the baseline replays them (spec
        time, strictly increasing, at least 20 Hz): usually ``inputs.t``."""
        raise NotImplementedError


def registry() -> dict[str, type[Baseline]]:
    """Every registered baseline, name -> class, in ``ORDER``."""
    import tacit.reconstruction.baselines  # noqa: F401 - imports every baseline module

    return dict(sorted(_REGISTRY.items(), key=lambda item: (item[1].ORDER, item[0])))


ALL = "all"  # --baselines all: every registered baseline
NONE = "none"  # --baselines none: the optimiser alone


def parse_baselines(text: str, where: str = "--baselines") -> tuple[str, ...]:
    """The baselines named by a comma-separated list (``cloned,dmp``, ``all``, ``none``), in
    ``ORDER`` whatever the order given. Raises ``InputError`` (``where``) on an unknown or empty
    name, or on ``all``/``none`` beside other names."""
    known = registry()
    names = [n.strip() for n in str(text).split(",")]
    expected = f"expected a comma-separated list of {', '.join(known)}, or {ALL} or {NONE}"
    if any(not n for n in names):
        raise InputError(f"empty baseline name in '{text}': {expected}", where)
    for special in (ALL, NONE):
        if special in names and len(names) > 1:
            raise InputError(f"'{special}' stands alone, got '{text}'", where)
    if names == [ALL]:
        return tuple(known)
    if names == [NONE]:
        return ()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"unknown baseline '{unknown[0]}': {expected}", where)
    return tuple(n for n in known if n in names)


def check_inputs(names: tuple[str, ...], has_demo: bool, where: str = "--baselines") -> None:
    """Refuse baselines that need a demonstration when there is none (``InputError``)."""
    known = registry()
    missing = [n for n in names if known[n].needs_demo and not has_demo]
    if missing:
        raise InputError(
            f"{', '.join(missing)} need{'s' if len(missing) == 1 else ''} a demonstration (--demo)",
            where,
        )


def run_baselines(
    names: tuple[str, ...],
    robot: Robot,
    inputs: BaselineInputs,
    q_start: np.ndarray,
    configs: Mapping[str, Any] | None = None,
) -> dict[str, CloneResult]:
    """Every named baseline's joint trajectory: its object path, then the cloning IK from
    ``q_start`` (nq,) [rad]. ``configs``: name -> that baseline's settings (e.g. ``"dmp":
    DMPConfig(...)``), defaults for the others. ``solve_time`` [s] of each is its whole wall
    time: the path (fit and roll-out) and the IK."""
    from tacit.reconstruction.cloning import clone

    known = registry()
    check_inputs(names, inputs.demo is not None)
    out: dict[str, CloneResult] = {}
    for name in names:
        start = time.perf_counter()
        path = known[name]((configs or {}).get(name)).object_path(inputs)
        result = clone(robot, path, q_start=q_start)
        out[name] = replace(result, solve_time=time.perf_counter() - start)
    return out
