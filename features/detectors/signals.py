"""From a raw demonstration to the smoothed signals every detector reads.

The definitions (docs/formats.md) speak of the TRUE motion. A 30 Hz tracker with 2.5 mm
jitter has a raw finite-difference speed noise of about 0.15 m/s, seven times ``v_rest``, so the
detectors never look at raw differences. ``prepare`` does, in order:

1. glitch rejection (``isolated_glitches``: a sample that jumps away from both neighbours and
   back, by more than 2 cm or 15 deg and 8 noise sigmas; unlike a running median this keeps
   the peaks of a fast shake at 30 Hz) and uniform resampling at the demo's median rate
   (samples inside gaps longer than ``MAX_GAP`` are marked invalid and detectors split there);
2. noise estimation on the glitch-free raw samples: each sample's residual from the linear
   interpolation of its two neighbours (valid for irregular sampling, where plain second
   differences would mistake timing jitter for noise), normalised by its own noise gain
   ``sqrt(1 + w^2 + (1-w)^2)``, and a MAD over all residual components gives the position sigma
   ``sigma_p`` [m]; the same on rotation vectors gives the orientation sigma ``sigma_r`` [rad].
   On a recording faster than ``NOISE_RATE`` the same is measured on the samples thinned to that
   rate (``demo_noise``): what shows only there is slow, correlated noise (tremor, vibration at
   1 kHz), which averaging neighbours does not reduce; it is smoothed as a ``NOISE_RATE``
   tracker would need (``sigma_p`` and ``sigma_r`` are the totals). The MAD over the whole demo
   is the noise of its typical sample; a camera tracker is far more precise on a still tag than
   on a moving, motion-blurred one, and speed features live where the object moves. So the noise
   is also measured on the moving samples alone (``moving_noise``: residuals against the cubic
   through the two neighbours on either side, so that the motion's own curvature does not count,
   per axis, outside shakes); what exceeds the whole-demo noise by more than ``MOVING_MARGIN``
   (the estimators' spread on a tracker whose noise does not change) is added to it, and the
   demo is smoothed again with the total;
3. adaptive smoothing: a Savitzky-Golay filter (order 2) of half-width ``m`` samples has a
   per-axis derivative noise ``sigma f sqrt(3 / (m (m+1) (2m+1)))`` for white noise ``sigma``
   at rate ``f``. The velocity window is the smallest ``m`` whose speed noise is at most
   ``v_rest / K_SPEED`` and the angular window the smallest whose rate noise is at most
   ``min_rate * rate_tolerance / K_RATE``, and the band window (constant speed and direction)
   the smallest whose speed noise is at most ``v_rest / K_BAND``, all at least ``MIN_WINDOW``
   and at most ``MAX_WINDOW`` (exact data: central differences). Noise-free demos therefore
   keep the sharpest time resolution, noisy and slow trackers get just enough smoothing for the
   thresholds to be meaningful;
4. an oscillation mask: where the raw positions swing about the smoothed ones by more than
   ``OSC_SIGMAS`` noise sigmas (and ``OSC_MIN``), the smoothing has erased real motion (a
   shake) and the smoothed speed is not the true one.

World-frame angular velocity comes from the smoothed quaternion derivative,
``omega = 2 vec(dq/dt conj(q))``, so position and orientation share one filter design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tacit.core.errors import InputError
from tacit.core.pose import make_continuous, quat_conjugate, quat_multiply, quat_rotvec
from tacit.core.signal import savgol_filter
from tacit.core.trajectory import Trajectory
from tacit.features.config import DetectionConfig
from tacit.features.detectors.common import moving_sum

K_SPEED = 5.0  # [1] v_rest over the per-axis speed noise after smoothing
K_BAND = 12.0  # [1] v_rest over the per-axis speed noise with the band window
K_RATE = 2.0  # [1] the rate band (min_rate * rate_tolerance) over the angular-rate noise
MIN_WINDOW = 0.1  # [s] shortest smoothing window (and at least 5 samples)
MAX_WINDOW = 1.0  # [s] longest smoothing window
NOISE_FREE = 1e-6  # [m] or [rad]: below this estimated noise the data is exact (3-sample filter)
OSC_SIGMAS = 2.5  # [1] raw-minus-smoothed rms beyond this many noise sigmas is oscillation
OSC_MIN = 0.003  # [m] ... and beyond this (model error of the smoothing on fast reaches)
MAX_GAP = 1.0  # [s] tracking gaps longer than this split features (shorter: interpolated)
NOISE_RATE = 30.0  # [Hz] the noise is also measured on the samples thinned to this rate
SLOW_MARGIN = 1.1  # [1] thinned noise within 10 % of the white noise is the white noise
MOVING_MARGIN = 1.3  # [1] noise while moving within 30 % of the whole demo's is the same noise


@dataclass(frozen=True, eq=False)
class Signals:
    """Uniformly sampled, smoothed kinematics of one demonstration, all (N, ...).

    t [s]; valid: False inside long tracking gaps; position_raw (N,3) [m] resampled, unsmoothed;
    position (N,3) [m] smoothed, world frame;
    velocity (N,3) [m/s]; speed (N,) [m/s]; acceleration (N,3) [m/s^2]; speed_rate (N,) [m/s^2]
    d|v|/dt; quat (N,4) smoothed object2world, scalar last; omega (N,3) [rad/s] world frame;
    angular_speed (N,) [rad/s]; oscillating (N,) bool: the raw positions swing about the smoothed
    ones by more than noise (a shake the smoothing erased: its smoothed speed is not the true
    one). sigma_p [m], sigma_r [rad]: estimated tracker noise;
    speed_noise [m/s], rate_noise [rad/s]: per-axis noise of velocity and omega after smoothing;
    window_v, window_w [s]: the smoothing windows used. velocity_b, speed_b, speed_noise_b,
    window_b: the same with the longer band window, for the band criteria (constant speed and
    direction) whose tolerances are relative and would otherwise drown in noise. band_active (N,)
    bool: oscillation energy in the shaking band above noise (set by ``features.detect``).
    """

    t: np.ndarray
    dt: float
    valid: np.ndarray
    position_raw: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    speed: np.ndarray
    acceleration: np.ndarray
    speed_rate: np.ndarray
    quat: np.ndarray
    omega: np.ndarray
    angular_speed: np.ndarray
    oscillating: np.ndarray
    sigma_p: float
    sigma_r: float
    speed_noise: float
    rate_noise: float
    window_v: float
    window_w: float
    velocity_b: np.ndarray
    speed_b: np.ndarray
    speed_noise_b: float
    window_b: float
    band_active: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def rate(self) -> float:
        return 1.0 / self.dt

    def samples(self, seconds: float) -> int:
        """A duration [s] as a whole number of samples (rounded, at least 1)."""
        return max(1, int(round(seconds / self.dt)))


def _gain(m: np.ndarray | int) -> np.ndarray:
    """Derivative noise gain of a Savitzky-Golay filter of half-width m, per unit sigma*rate."""
    m = np.asarray(m, dtype=float)
    return np.sqrt(3.0 / (m * (m + 1.0) * (2.0 * m + 1.0)))


def choose_half_width(sigma: float, rate: float, target: float) -> int:
    """Smallest SG half-width whose derivative noise is at most ``target``, within bounds."""
    if sigma <= NOISE_FREE or target <= 0.0:
        return 1  # exact data: central differences, the sharpest time resolution
    m_min = max(2, int(math.ceil(MIN_WINDOW * rate / 2.0)))
    m_max = max(m_min, int(MAX_WINDOW * rate / 2.0))
    m = np.arange(m_min, m_max + 1)
    ok = np.flatnonzero(sigma * rate * _gain(m) <= target)
    return int(m[ok[0]]) if len(ok) else m_max


def demo_noise(
    clean: Trajectory, white: tuple[float, float] | None = None
) -> tuple[float, float, float, float]:
    """Noise of a demo at two time scales: ``(white_p [m], white_r [rad], slow_p, slow_r)``.

    ``white``: per-sample noise at the demo's own rate (``Trajectory.noise``). ``slow``: the
    part that only shows when the samples are thinned to ``NOISE_RATE`` (each of the offsets,
    median), i.e. noise correlated over several samples of a fast recording (hand tremor at
    8-12 Hz, a kinesthetic arm's vibration): a 1 kHz recording whose consecutive samples differ
    by micrometres can still tremble by a millimetre, which averaging neighbouring samples does
    not remove. Counted when it exceeds ``SLOW_MARGIN`` of the white noise (estimation spread).
    Pass ``white`` when ``clean.noise()`` is already known (``Trajectory.reject_glitches_noise``).
    """
    white_p, white_r = clean.noise() if white is None else white
    step = int(round(clean.rate / NOISE_RATE)) if len(clean) > 1 else 1
    if step < 2 or len(clean) < 10 * step:
        return white_p, white_r, 0.0, 0.0
    thin = np.median(
        [clean.select(np.arange(o, len(clean), step)).noise() for o in range(step)], axis=0
    )
    slow = np.sqrt(np.maximum(thin**2 - (SLOW_MARGIN * np.array([white_p, white_r])) ** 2, 0.0))
    return white_p, white_r, float(slow[0]), float(slow[1])


MIN_MOVING = 50  # [samples] fewer moving samples than this: no noise-while-moving estimate


def cubic_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For windows of five sample times ``t`` (n, 5) [s] (any spacing): the Lagrange weights
    (n, 4) of the cubic through the outer four samples at the middle time, and the white-noise
    gain ``sqrt(1 + sum w^2)`` (n, 1) of the middle sample's residual against it."""
    t_near, t_mid = t[:, [0, 1, 3, 4]], t[:, 2]
    w = np.ones_like(t_near)
    for j in range(4):
        for k in range(4):
            if j != k:
                w[:, j] *= (t_mid - t_near[:, k]) / (t_near[:, j] - t_near[:, k])
    return w, np.sqrt(1.0 + np.sum(w**2, axis=1))[:, None]


def cubic_residuals(
    t: np.ndarray, x: np.ndarray, weights: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """The middle sample's residual (n, k) against the cubic through the other four, for
    windows of five samples: times ``t`` (n, 5) [s] (any spacing) and values ``x`` (n, 5, k),
    divided by its white-noise gain (``cubic_weights``, or ``weights`` as it returned them for
    these times). Exact for motion up to cubic in time: a moving object's curvature and jerk
    leave no residual, only noise does."""
    w, gain = cubic_weights(t) if weights is None else weights
    return (x[:, 2] - np.einsum("ij,ijk->ik", w, x[:, [0, 1, 3, 4]])) / gain


def _axis_rms_mad(residual: np.ndarray) -> float:
    """Per-axis MADs of residuals (n, 3), as one per-axis sigma of the same total variance."""
    mad = 1.4826 * np.median(np.abs(residual - np.median(residual, axis=0)), axis=0)
    return float(np.sqrt(np.mean(mad**2)))


def moving_noise(clean: Trajectory, s: Signals, v_rest: float) -> tuple[float, float]:
    """Per-axis noise of position [m] and orientation [rad] on the samples of ``clean`` (the
    glitch-free raw samples) where the object moves: smoothed speed (``s``) at least
    ``v_rest``, valid, not oscillating (a shake's motion is not noise). Residuals against the
    cubic through the two neighbours on either side (``cubic_residuals``; orientations as
    rotation vectors relative to the sample), per-axis MAD, as one sigma of the same total
    variance (a camera's depth axis is noisier than its image axes). ``(0, 0)`` when fewer than
    ``MIN_MOVING`` samples move."""
    n = len(clean)
    if n < 5:
        return 0.0, 0.0
    index = np.arange(2, n - 2)
    k = np.clip(np.rint((clean.t[index] - s.t[0]) / s.dt).astype(int), 0, len(s.t) - 1)
    index = index[(s.speed[k] >= v_rest) & s.valid[k] & ~s.oscillating[k]]
    if len(index) < MIN_MOVING:
        return 0.0, 0.0
    window = np.add.outer(index, np.arange(-2, 3))  # (n, 5) sample indices
    times = clean.t[window]
    weights = cubic_weights(times)
    res_p = cubic_residuals(times, clean.position[window], weights)
    # the outer orientations of each window relative to its middle sample, conj(q_i) q_w, as
    # rotation vectors (what SciPy's Rotation computes, without its per-rotation loops); the
    # middle sample is the origin of its own frame
    here = quat_conjugate(clean.quat[index])[:, None, :]
    local = np.zeros((len(index), 5, 3))
    local[:, [0, 1, 3, 4]] = quat_rotvec(quat_multiply(here, clean.quat[window[:, [0, 1, 3, 4]]]))
    res_r = cubic_residuals(times, local, weights)
    return _axis_rms_mad(res_p), _axis_rms_mad(res_r)


def _with_moving(white: float, moving: float) -> float:
    """The noise ``white`` plus what the noise while moving shows beyond ``MOVING_MARGIN`` of
    it, in quadrature (as the slow noise of ``demo_noise``)."""
    return math.sqrt(white**2 + max(moving**2 - (MOVING_MARGIN * white) ** 2, 0.0))


def _half_width(white: float, slow: float, rate: float, target: float) -> int:
    """Smallest half-width [samples at ``rate``] that brings both noise parts to ``target``:
    the white part averages down at the demo's rate, the slow part only at ``NOISE_RATE``."""
    m = choose_half_width(white, rate, target)
    if slow > NOISE_FREE and rate > NOISE_RATE:
        m_slow = choose_half_width(slow, NOISE_RATE, target)
        m = max(m, int(round(m_slow * rate / NOISE_RATE)))
    return m


def _derivative_noise(white: float, slow: float, rate: float, m: int) -> float:
    """Per-axis noise of the smoothed derivative [unit/s] for half-width ``m`` at ``rate``."""
    noise = white * rate * float(_gain(m))
    if slow > 0.0 and rate > NOISE_RATE:
        noise = math.hypot(noise, slow * NOISE_RATE * float(_gain(max(m * NOISE_RATE / rate, 1))))
    return float(noise)


def _savgol(x: np.ndarray, m: int, deriv: int, dt: float) -> np.ndarray:
    n = len(x)
    win = min(2 * m + 1, n if n % 2 else n - 1)
    return savgol_filter(x, win, min(2, win - 1), deriv=deriv, delta=dt)


def prepare(
    traj: Trajectory, config: DetectionConfig | None = None, rate: float | None = None
) -> Signals:
    """Preprocess, estimate the noise and smooth adaptively (see the module docstring).

    ``rate`` [Hz]: the uniform resampling rate, by default the demo's median sampling rate.
    """
    config = config or DetectionConfig()
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise InputError(f"expected a positive rate in Hz, got {rate!r}", "rate")
    clean, white = traj.reject_glitches_noise()
    if len(clean) < 2:
        raise InputError("fewer than 2 valid frames", traj.source)
    uniform = clean.resample(rate, MAX_GAP)
    if len(uniform) < 5:
        raise InputError(
            f"too short: {len(uniform)} samples after resampling, need at least 5", traj.source
        )
    white_p, white_r, slow_p, slow_r = demo_noise(clean, white)
    s = _smooth(uniform, white_p, white_r, slow_p, slow_r, config)
    moving_p, moving_r = moving_noise(clean, s, config.motion.v_rest)
    more_p = _with_moving(white_p, moving_p) if white_p > NOISE_FREE else white_p
    more_r = _with_moving(white_r, moving_r) if white_r > NOISE_FREE else white_r
    if more_p > white_p or more_r > white_r:  # noisier while moving: smooth for that noise
        s = _smooth(uniform, more_p, more_r, slow_p, slow_r, config)
    return s


def _smooth(
    uniform: Trajectory,
    white_p: float,
    white_r: float,
    slow_p: float,
    slow_r: float,
    config: DetectionConfig,
) -> Signals:
    """The signals of the resampled demo ``uniform`` smoothed for white noise ``white_p`` [m],
    ``white_r`` [rad] and slow noise ``slow_p``, ``slow_r`` (see the module docstring)."""
    sigma_p, sigma_r = math.hypot(white_p, slow_p), math.hypot(white_r, slow_r)
    rate = uniform.rate
    dt = 1.0 / rate
    v_rest = config.motion.v_rest
    m_v = _half_width(white_p, slow_p, rate, v_rest / K_SPEED)
    m_b = max(m_v, _half_width(white_p, slow_p, rate, v_rest / K_BAND))
    cav = config.constant_angular_velocity
    target_w = cav.min_rate * cav.rate_tolerance / K_RATE / 2.0
    m_w = _half_width(white_r / 2.0, slow_r / 2.0, rate, target_w)
    position = _savgol(uniform.position, m_v, 0, dt)
    velocity = _savgol(uniform.position, m_v, 1, dt)
    acceleration = _savgol(uniform.position, m_v, 2, dt)
    speed = np.linalg.norm(velocity, axis=-1)
    velocity_b = _savgol(uniform.position, m_b, 1, dt) if m_b > m_v else velocity
    with np.errstate(invalid="ignore", divide="ignore"):
        speed_rate = np.einsum("ij,ij->i", velocity, acceleration) / np.maximum(speed, 1e-9)
    # oscillation the smoothing erased: local rms of raw minus smoothed beyond the noise
    res2 = np.sum((uniform.position - position) ** 2, axis=1)
    half = max(2, m_v)
    rms = np.sqrt(moving_sum(res2, half) / moving_sum(np.ones_like(res2), half))
    oscillating = rms > max(OSC_SIGMAS * math.sqrt(3.0) * sigma_p, OSC_MIN)
    q = make_continuous(uniform.quat)
    q_s = _savgol(q, m_w, 0, dt)
    q_s /= np.linalg.norm(q_s, axis=-1, keepdims=True)
    dq = _savgol(q, m_w, 1, dt)
    omega = 2.0 * quat_multiply(dq, quat_conjugate(q_s))[:, :3]
    return Signals(
        t=uniform.t,
        dt=dt,
        valid=uniform.valid,
        position_raw=uniform.position,
        position=position,
        velocity=velocity,
        speed=speed,
        acceleration=acceleration,
        speed_rate=speed_rate,
        quat=q_s,
        omega=omega,
        angular_speed=np.linalg.norm(omega, axis=-1),
        oscillating=oscillating,
        sigma_p=sigma_p,
        sigma_r=sigma_r,
        speed_noise=_derivative_noise(white_p, slow_p, rate, m_v),
        rate_noise=_derivative_noise(white_r, slow_r, rate, m_w),
        window_v=(2 * m_v + 1) * dt,
        window_w=(2 * m_w + 1) * dt,
        velocity_b=velocity_b,
        speed_b=np.linalg.norm(velocity_b, axis=-1),
        speed_noise_b=_derivative_noise(white_p, slow_p, rate, m_b),
        window_b=(2 * m_b + 1) * dt,
    )
