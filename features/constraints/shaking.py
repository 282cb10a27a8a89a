"""``shaking``: the object shakes along ``axis`` at ``frequency`` with ``amplitude``.

Made from an approved ``shaking`` feature (its ``frequency`` and ``amplitude``; its ``axis``, else
the main axis of the demonstration's detrended motion in the interval, :func:`shaking_axis`).
Overlapping shakes whose frequencies differ by more than ``shaking_frequency_tolerance`` (the
judge's 20 %) contradict; others merge (length-weighted frequency and amplitude, the axis of the
union).

Judge, on the motion along ``axis`` (:func:`shaking_figures`): ``frequency_error`` [1] and
``amplitude_error`` [1], relative to the spec's, within 20 % and 30 %. A spectral peak is no
smooth row, so the rows ask for a sufficient condition on what the judge measures, the motion
along the axis and nothing across it: ``axis . p(t)`` follows ``c + s t + env(t) (a sin wt + b
cos wt)`` within ``shaking_tolerance`` (10 %) of the amplitude, ``w = 2 pi frequency``, the line
``c + s t`` (the drift the judge removes before it measures) and the phase pair ``(a, b)`` free
(extra variables), ``env`` fading in and out over a quarter period (smoothstep), as a hand
starts shaking, and ``sqrt(a^2 + b^2)`` in ``[1, 1.1]`` times the amplitude. The rows are the
distance to that model in units of its band, ``-1 <= d / band <= 1``: linear in the position
and of order one, so their multipliers stay of the order of the objective's gradient. Over a
long enough interval that keeps the judge's amplitude inside ``margin`` of its tolerance by itself
(:meth:`Shaking.implies_amplitude`, checked for every phase). On a shorter one the fades take
too much of the motion, and the judge's own amplitude (resampled onto its grid, detrended by a
least-squares line whose offset and slope are two more extra variables held by its normal
equations, ``sqrt(2)`` RMS) is a row instead of the fit's bounds. A shake shorter than about
one period cannot be judged at its frequency (the judge looks for a whole period): such a
replay is reported as missing it. The knots are at least ``knots_per_shake`` per period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tacit.core.errors import InputError
from tacit.features.constraints import base
from tacit.features.constraints.base import (
    CompileConfig,
    CompileContext,
    Constraint,
    Draft,
    JudgeConfig,
    Measure,
    ObjectMotion,
    Pace,
    Vec3,
    Verdict,
    rounded,
    unit,
    weighted_mean,
)

if TYPE_CHECKING:
    from tacit.core.trajectory import Trajectory
    from tacit.features.constraints.knots import Aims, KnotContext
    from tacit.features.moves import RigidMove


def shaking_axis(demo: Trajectory, t_start: float, t_end: float) -> np.ndarray:
    """Unit main axis (3,) of the demo's motion on [t_start, t_end] (demo time, s).

    The slow carrying motion is removed by a linear fit in time; the axis is the first principal
    direction of what remains, signed so that its largest component is positive.
    """
    part = demo.between(t_start, t_end)
    if len(part) < 3:
        raise InputError(
            f"too few demo samples in [{t_start:g}, {t_end:g}] s to find a shaking axis",
            demo.source,
        )
    t = part.t - part.t.mean()
    x = part.position - part.position.mean(axis=0)
    slope = (t @ x) / max(t @ t, 1e-12)
    residual = x - np.outer(t, slope)
    _, _, vt = np.linalg.svd(residual, full_matrices=False)
    axis = vt[0]
    return axis if axis[np.argmax(np.abs(axis))] > 0 else -axis


def shaking_figures(t: np.ndarray, x: np.ndarray) -> tuple[float | None, float | None]:
    """Dominant frequency [Hz] and amplitude [m] of a 1-D oscillation ``x`` (M,) at times ``t``.

    The signal is resampled uniformly, its linear trend removed; the frequency is the peak of
    the Hann-windowed, 16x zero-padded spectrum (parabolic interpolation), the amplitude
    ``sqrt(2)`` times the RMS of the detrended signal (exact for a sinusoid). ``(None, None)``
    with fewer than 8 samples.
    """
    if len(t) < 8 or t[-1] <= t[0]:
        return None, None
    grid, dt = _uniform_grid(t)
    y = np.interp(grid, t, x)
    y = y - np.polyval(np.polyfit(grid - grid[0], y, 1), grid - grid[0])
    amplitude = float(np.sqrt(2.0) * np.sqrt(np.mean(y**2)))
    n_fft = 16 * len(y)
    spectrum = np.abs(np.fft.rfft(y * np.hanning(len(y)), n=n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    band = freqs >= 1.0 / (grid[-1] - grid[0] + dt)  # at least one period in the window
    if not band.any():
        return None, amplitude
    k = int(np.flatnonzero(band)[np.argmax(spectrum[band])])
    if 0 < k < len(spectrum) - 1:  # parabolic peak interpolation
        a, b, cc = spectrum[k - 1], spectrum[k], spectrum[k + 1]
        denom = a - 2 * b + cc
        shift = 0.5 * (a - cc) / denom if denom != 0 else 0.0
        frequency = float(freqs[k] + shift * (freqs[1] - freqs[0]))
    else:
        frequency = float(freqs[k])
    return frequency, amplitude


def _uniform_grid(t: np.ndarray) -> tuple[np.ndarray, float]:
    """The uniform grid :func:`shaking_figures` resamples the samples ``t`` (M,) [s] onto, and
    its step [s] (the median sample spacing)."""
    dt = float(np.median(np.diff(t)))
    return np.arange(t[0], t[-1] + 0.5 * dt, dt), dt


_FIT_RANGE = 0.1  # [1] the fitted sinusoid's amplitude within [1, 1 + this] times the spec's


@dataclass(frozen=True, kw_only=True)
class Shaking(Constraint):
    """Shake along ``axis`` (unit, world) at ``frequency`` [Hz] with ``amplitude`` [m]."""

    kind: ClassVar[str] = "shaking"
    feature: ClassVar[str] = "shaking"
    ORDER: ClassVar[int] = 80
    COLOR: ClassVar[tuple[float, float, float]] = (0.55, 0.35, 0.15)
    SCHEMA: ClassVar[dict[str, Any]] = {
        "required": ["frequency", "amplitude", "axis"],
        "properties": {
            "frequency": {"$ref": "#/$defs/positive"},
            "amplitude": {"$ref": "#/$defs/nonnegative"},
            "axis": {"$ref": "#/$defs/vector3"},
        },
    }

    frequency: float  # [Hz]
    amplitude: float  # [m]
    axis: Vec3  # unit, world frame

    def moved_fields(self, move: RigidMove) -> dict[str, Any]:
        return {"axis": move.vector(self.axis)}

    def retime_fields(self, scale: float) -> dict[str, Any]:
        return {"frequency": self.frequency / scale}  # the amplitude is a length: unchanged

    def basis(self, t: np.ndarray) -> np.ndarray:
        """The faded sin/cos pair (2, n) at times ``t`` (n,) [s] inside the interval: ``env(tau)
        (sin w tau, cos w tau)``, ``tau`` from the first of them."""
        tau = np.asarray(t, float) - float(t[0])
        phase = 2.0 * math.pi * self.frequency * tau
        fade = 0.25 / self.frequency  # a quarter period
        env = np.clip(np.minimum(tau, tau[-1] - tau) / fade, 0.0, 1.0)
        env = env**2 * (3.0 - 2.0 * env)
        return env * np.stack([np.sin(phase), np.cos(phase)])

    # ----- compile --------------------------------------------------------------------------
    @classmethod
    def from_feature(cls, feature: dict, draft: Draft, ctx: CompileContext) -> dict[str, Any]:
        axis = feature.get("axis")
        if axis is None:
            axis = shaking_axis(ctx.demo, ctx.t0 + draft.t_start, ctx.t0 + draft.t_end)
        return {
            "frequency": rounded(feature["frequency"]),
            "amplitude": rounded(feature["amplitude"]),
            "axis": unit(axis),
        }

    @classmethod
    def conflict(cls, a: dict, b: dict, config: CompileConfig) -> str | None:
        fa, fb = a["frequency"], b["frequency"]
        rel = abs(fa - fb) / max(fa, fb)
        if rel > config.shaking_frequency_tolerance:
            return (
                f"shaking frequencies {fa:g} and {fb:g} Hz differ by {100 * rel:.0f} %, more "
                f"than the {100 * config.shaking_frequency_tolerance:.0f} % a replay can hold "
                f"at both"
            )
        return None

    @classmethod
    def combine(cls, group: list[Draft], merged: Draft, ctx: CompileContext) -> dict[str, Any]:
        axis = shaking_axis(ctx.demo, ctx.t0 + merged.t_start, ctx.t0 + merged.t_end)
        return {
            "frequency": weighted_mean(group, "frequency"),
            "amplitude": weighted_mean(group, "amplitude"),
            "axis": unit(axis),
        }

    # ----- optimiser ------------------------------------------------------------------------
    def min_knot_rate(self, knots_per_period: float) -> float:
        return knots_per_period * self.frequency

    def rows(self, ctx: KnotContext) -> None:
        import casadi as ca

        index = ctx.knots(self)
        basis_value = self.basis(ctx.t[index])
        axis_value = np.asarray(self.axis)

        # the judge's amplitude: the motion along the axis resampled onto its uniform grid
        # (each grid sample between two knots: weights w0, w1 of knots j, j + 1), detrended by
        # a least-squares line (its offset and slope are two more extra variables, held to the
        # fit by its two normal equations), sqrt(2) RMS; sparse: no row couples two knots
        # except through the line
        grid, _ = _uniform_grid(ctx.t[index])
        local = ctx.t[index]
        j = np.clip(np.searchsorted(local, grid, side="right") - 1, 0, len(local) - 2)
        w1 = np.clip((grid - local[j]) / (local[j + 1] - local[j]), 0.0, 1.0)
        tau = grid - grid[0]
        ctx.owner.structure.append(("resampled at", tuple(int(k) for k in j)))

        # long enough, the tracking rows imply the judge's amplitude; else it is a row too
        exact = not self.implies_amplitude(ctx.t[index], ctx.aims, ctx.judge)
        # the drift the judge removes before it measures: a line in time along the axis,
        # centred on the interval (its offset and slope decouple)
        drift_value = local - 0.5 * (local[0] + local[-1])  # (n,) [s]

        def guess(position: np.ndarray) -> np.ndarray:
            """Line (offset [m], slope [m/s]) and phase pair [m] fitted to the warm start's
            motion along the axis (positions (K, 3)), and the judge's line."""
            y = position[index] @ axis_value
            design = np.column_stack([np.ones(len(index)), drift_value, basis_value.T])
            ab = np.linalg.lstsq(design, y, rcond=None)[0][2:]
            norm = np.linalg.norm(ab)
            ab = self.amplitude * (ab / norm if norm > 1e-9 else np.array([1.0, 0.0]))
            line = np.polyfit(drift_value, y - ab @ basis_value, 1)[::-1]  # offset, slope
            if not exact:
                return np.r_[line, ab]
            on_grid = (1 - w1) * y[j] + w1 * y[j + 1]
            slope, offset = np.polyfit(tau, on_grid, 1)
            return np.r_[line, ab, offset, slope]

        extra = ctx.extra(6 if exact else 4, guess)
        drift, ab = extra[0:2], extra[2:4]
        amplitude = ctx.param("amplitude", self.amplitude)
        tracking = ctx.param("tracking_tolerance", ctx.aims.shaking_tolerance)  # [1]
        aim = ctx.aim("aim", ctx.aims.margin)
        # the amplitude rows' unit is metres too, and a slack below amplitude (1 - aim tol)
        # keeps their lower bound single-branched
        amp_tol = ctx.judge.amplitude_tolerance
        slack = ctx.slack(upper=self.amplitude * (1.0 - ctx.aims.margin * amp_tol))
        basis = ctx.param("basis", basis_value)
        axis = ctx.param("axis", axis_value)
        elapsed = ctx.param("drift_time", drift_value[None, :])  # (1, n) [s]
        along = ca.mtimes(axis.T, ctx.positions(index))  # (1, n) [m]
        # only the motion along the axis, what the judge measures: within the band of the line
        # plus the faded sinusoid, in units of the band (rows of order one, linear in the
        # position); across the axis the object is free
        model = drift[0] + drift[1] * elapsed + ca.mtimes(ab.T, basis)  # (1, n) [m]
        band = aim * tracking * amplitude + slack  # [m]
        ctx.between((along - model) / band, -1.0, 1.0)
        # at least the amplitude: the tracking band and the fades only make the motion smaller
        if not exact:
            ctx.between(ca.sumsqr(ab) / amplitude**2, 1.0, (1 + _FIT_RANGE) ** 2)
            return
        line = extra[4:6]
        # too short for that (the fades take too much of it): the judge's figure itself, which
        # also keeps the shake from shrinking
        weights = ctx.param("resampling", np.stack([1.0 - w1, w1]))  # (2, m)
        on_grid = (
            along[:, [int(k) for k in j]] * weights[0, :]
            + along[:, [int(k) for k in j + 1]] * weights[1, :]
        )  # (1, m)
        tau_sym = ctx.param("grid_time", tau[None, :])  # (1, m) [s]
        residual = on_grid - line[0] - line[1] * tau_sym
        ctx.between(ca.vertcat(ca.sum2(residual), ca.sum2(residual * tau_sym)), 0.0, 0.0)
        # relative to the amplitude, as the judge's figure is (and well scaled for IPOPT)
        measured2 = 2.0 * ca.sumsqr(residual) / len(grid) / amplitude**2
        band = aim * ctx.param("amplitude_tolerance", amp_tol) + slack / amplitude
        ctx.leq(measured2 - (1.0 + band) ** 2)
        ctx.leq((1.0 - band) ** 2 - measured2)

    def implies_amplitude(self, t: np.ndarray, aims: Aims, judge: JudgeConfig) -> bool:
        """Whether, on knots ``t`` (n,) [s] of the interval, the tracking rows alone keep the
        judge's amplitude inside the aimed band: a faded unit sinusoid of any phase, fitted at
        1 to ``1 + _FIT_RANGE`` times the amplitude, off by at most the tracking band at every
        sample (which moves a sqrt(2) RMS by at most sqrt(2) times it), measures within
        ``margin * amplitude_tolerance`` of the amplitude."""
        basis = self.basis(t)
        measured = []
        for phase in np.linspace(0.0, np.pi, 17):
            wave = np.cos(phase) * basis[0] + np.sin(phase) * basis[1]
            measured.append(shaking_figures(t, wave)[1] or 0.0)
        off = np.sqrt(2.0) * aims.margin * aims.shaking_tolerance
        band = aims.margin * judge.amplitude_tolerance
        low = min(measured) - off
        high = (1 + _FIT_RANGE) * max(measured) + off
        return bool(low >= 1.0 - band and high <= 1.0 + band)

    def warm_start_shift(self, t: np.ndarray) -> np.ndarray:
        """The faded sinusoid of the rows along the axis at the knots of the interval."""
        index = np.flatnonzero(base.inside(t, self.t_start, self.t_end))
        shift = np.zeros((len(t), 3))
        # basis row 0 is env * sin(w tau): the sinusoid of amplitude 1 that the rows follow
        shift[index] = self.amplitude * np.outer(self.basis(t[index])[0], self.axis)
        return shift

    def warm_start_window(self) -> float:
        """A quarter period: smoothing the warm start's joints over less keeps the shake."""
        return 0.25 / self.frequency

    def slack_scale(self, config: JudgeConfig) -> float:
        """The slack is a distance [m]: the band is ``amplitude_tolerance * amplitude``."""
        return config.amplitude_tolerance * self.amplitude

    def demands(self, config: JudgeConfig) -> tuple:
        """A sinusoid's peak speed is ``2 pi f A``: at the lowest frequency and amplitude held."""
        f = self.frequency * (1.0 - config.frequency_tolerance)
        a = self.amplitude * (1.0 - config.amplitude_tolerance)
        return (Pace(self.t_start, self.t_end, min_speed=2.0 * math.pi * f * a),)

    # ----- judge ----------------------------------------------------------------------------
    def judge(self, motion: ObjectMotion, inside: np.ndarray, config: JudgeConfig) -> Verdict:
        along = motion.position[inside] @ np.asarray(self.axis)
        frequency, amplitude = shaking_figures(motion.t[inside], along)
        f_err = a_err = None
        if frequency is not None:
            f_err = abs(frequency - self.frequency) / self.frequency
            a_err = abs(amplitude - self.amplitude) / max(self.amplitude, 1e-9)
        return Verdict(
            (
                Measure(
                    "frequency_error",
                    "relative frequency error",
                    f_err,
                    config.frequency_tolerance,
                    "1",
                ),
                Measure(
                    "amplitude_error",
                    "relative amplitude error",
                    a_err,
                    config.amplitude_tolerance,
                    "1",
                ),
            ),
            {
                "frequency": frequency if frequency is not None else None,
                "amplitude": amplitude if frequency is not None else None,
            },
        )
