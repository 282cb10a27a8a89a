"""The knot layout: where the optimiser's joint-position knots lie over a spec's duration.

The knots are as sparse as the replay allows everywhere (``OptimizerOptions.rate``, 20 Hz by
default: ``optimized.csv`` is written at the knots, and a replay must be at least 20 Hz
everywhere) and finer only over the interval of a constraint that needs it
(``Constraint.min_knot_rate``: a shake's ``knots_per_shake`` knots per period), with a short
geometric blend between the two: a short shake in a long task costs fine knots over the shake
and its blends only, not its rate over the whole task.

The rule (:func:`refined_times`). Each constraint ``c`` that needs a rate ``r_c`` above the base
rate ``r`` asks for a spacing of at most ``h_c = 1 / r_c`` over its interval ``[a_c, b_c]``; away
from it the spacing may grow by ``growth`` (``OptimizerOptions.knot_growth``) per knot, i.e.
linearly with the distance ``d`` to the interval. The target spacing is

    h(t) = min(1 / r, min_c (h_c + (growth - 1) d_c(t)))

and the knots equidistribute its density: with ``n(t) = integral_0^t ds / h(s)``, there are
``M = ceil(n(T))`` intervals and ``n(t_i) = i n(T) / M``. Every step holds ``n(T) / M <= 1`` of
the density, so it is at most the target spacing over it: every spacing is at most ``1 / r``
(the replay's rate everywhere), the knots inside a constraint's interval are uniform at most
``h_c`` apart (the density is constant there, so the shake's judge, which resamples onto the
median spacing, sees the knots themselves), and neighbouring spacings differ by at most about
``growth``. Without such a constraint the knots are uniform at ``r``; with ``knots`` given, ``K``
uniform knots; with ``refine_knots`` off, uniform at the highest rate any constraint needs (for
comparison: ``benchmarks/reconstruction.py`` runs both).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tacit.core.errors import InputError

if TYPE_CHECKING:
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.problem import OptimizerOptions

_SUBSTEPS = 16  # [1] integration samples per target spacing of the density n(t)


def knot_times(spec: TaskSpec, options: OptimizerOptions) -> np.ndarray:
    """Knot times (K,) [s] over ``[0, duration]``, increasing, both ends included.

    ``options.knots``: that many uniform knots. Otherwise ``options.rate`` everywhere, finer over
    the interval of each constraint that needs more (``Constraint.min_knot_rate`` with
    ``options.knots_per_shake``), blended by ``options.knot_growth`` (:func:`refined_times`);
    ``options.refine_knots`` off: uniform at the highest of those rates."""
    duration = float(spec.duration)
    if not duration > 0:
        raise InputError(f"duration must be positive, got {duration}", "duration")
    if options.knots is not None:
        return np.linspace(0.0, duration, max(int(options.knots), 3))
    demands = [
        (float(c.t_start), float(c.t_end), rate)
        for c in spec.constraints
        if (rate := float(c.min_knot_rate(options.knots_per_shake))) > options.rate
    ]
    if not options.refine_knots:
        rate = max([options.rate] + [d[2] for d in demands])
        return uniform_times(duration, rate)
    return refined_times(duration, options.rate, demands, options.knot_growth)


def uniform_times(duration: float, rate: float) -> np.ndarray:
    """Uniform knots (K,) [s] over ``[0, duration]`` at least ``rate`` [Hz] (at least 3)."""
    k = int(math.ceil(duration * rate - 1e-9)) + 1
    return np.linspace(0.0, duration, max(k, 3))


def target_spacing(
    t: np.ndarray, rate: float, demands: list[tuple[float, float, float]], growth: float
) -> np.ndarray:
    """The target spacing ``h(t)`` (M,) [s] at times ``t`` (M,) [s] (see the module docstring):
    ``1 / rate`` [Hz], tightened by every demand ``(t_start, t_end, rate_c)`` to ``1 / rate_c``
    over its interval and by ``growth - 1`` per second of distance from it."""
    h = np.full(len(t), 1.0 / rate)
    for t_start, t_end, rate_c in demands:
        distance = np.maximum(np.maximum(t_start - t, t - t_end), 0.0)
        h = np.minimum(h, 1.0 / rate_c + (growth - 1.0) * distance)
    return h


def refined_times(
    duration: float,
    rate: float,
    demands: list[tuple[float, float, float]],
    growth: float,
) -> np.ndarray:
    """Knots (K,) [s] over ``[0, duration]``: at most ``1 / rate`` [Hz] apart, at most ``1 /
    rate_c`` apart over each demand ``(t_start [s], t_end [s], rate_c [Hz])``, the spacing
    growing by at most about ``growth`` [1] per knot in between (the module docstring's rule).
    Uniform (exactly :func:`uniform_times`) when no demand exceeds ``rate``."""
    demands = [(max(a, 0.0), min(b, duration), r) for a, b, r in demands if r > rate]
    demands = [(a, b, r) for a, b, r in demands if b >= a]
    if not demands:
        return uniform_times(duration, rate)
    if not growth > 1.0:
        raise InputError(f"knot_growth must be above 1, got {growth}", "knot_growth")
    # the density 1 / h integrated on a grid that samples every target spacing _SUBSTEPS times:
    # the base spacing over the whole duration, each demand's over its interval and blend
    h_base = 1.0 / rate
    pieces = [np.linspace(0.0, duration, int(math.ceil(duration / h_base * _SUBSTEPS)) + 1)]
    for a, b, r in demands:
        blend = (h_base - 1.0 / r) / (growth - 1.0)  # [s] where the blend reaches h_base
        lo, hi = max(a - blend, 0.0), min(b + blend, duration)
        pieces.append(np.linspace(lo, hi, int(math.ceil((hi - lo) * r * _SUBSTEPS)) + 2))
        pieces.append(np.array([a, b]))
    grid = np.unique(np.concatenate(pieces))
    density = 1.0 / target_spacing(grid, rate, demands, growth)  # [1/s]
    # n(t) by trapezoids; every step below holds n(T) / M <= 1 of it, and the density is at
    # least 1 / h_base everywhere, so no step is longer than h_base
    n = np.r_[0.0, np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(grid))]
    intervals = max(int(math.ceil(n[-1] - 1e-9)), 2)
    t = np.interp(np.linspace(0.0, n[-1], intervals + 1), n, grid)
    t[0], t[-1] = 0.0, duration
    return t


def max_spacing(t: np.ndarray) -> float:
    """The largest knot spacing [s] of knots ``t`` (K,): ``1 / max_spacing`` is the lowest rate
    of the replay written at them."""
    return float(np.max(np.diff(np.asarray(t, float))))
