"""Shaking: the motion reverses direction (turns by more than ``reversal_angle``) at least
``min_reversals`` times at ``min_frequency``-``max_frequency`` with an amplitude of at least
``min_amplitude``, for at least ``min_duration``.

Shakes are too fast for the smoothing the other detectors use (a 0.5 s window erases a 3 Hz
oscillation), so this detector works on the uniformly resampled positions directly:

1. band-pass (zero-phase Butterworth, ``0.7 min_frequency`` to ``1.3 max_frequency``, capped
   below Nyquist) leaves the oscillation and removes the slow transport motion;
2. candidate regions: the moving mean of the band-passed energy over one slowest period exceeds
   that of a sinusoid of ``AMPLITUDE_FLOOR min_amplitude`` and ``NOISE_FLOOR`` times the
   band-passed white noise (estimated ``sigma_p`` times the band's share of the spectrum);
   these regions are also "not at rest" for the halt detector (``band_activity``);
3. per region, the principal axis of the band-passed motion (SVD); extrema of the projection are
   ``find_peaks`` (``core.signal``: SciPy's rule) peaks and troughs with a prominence of at
   least the smaller of ``min_amplitude`` and half the region's typical swing, and
   ``PROMINENCE_SIGMAS`` above the band-passed per-axis noise;
4. an extremum is a reversal when the chords of the real 3D motion (not the band-passed one,
   which rings after a fast reach) over the quarter period before and after it turn by more
   than ``reversal_angle`` (a straight shake turns by 180 deg, a circular stir by 90 deg);
   consecutive reversals form a chain while their spacing fits the frequency band and each swing
   is at least ``2 min_amplitude`` peak to peak (one or two bad links within a slowest period,
   a reversal lost in noise, are bridged);
5. a chain of at least ``min_reversals`` reversals lasting ``min_duration`` is reported over its
   first to last reversal, extended by a quarter period at each end (the fade in and out of the
   swing), with ``frequency`` = 1 / (2 mean half period) and ``amplitude`` = median half
   swing.
"""

from __future__ import annotations

import numpy as np

from tacit.core.signal import butter_bandpass, find_peaks, sosfiltfilt
from tacit.features.config import DetectionConfig
from tacit.features.detectors.common import alternating_extrema, margin_score, moving_sum, runs
from tacit.features.detectors.signals import Signals
from tacit.features.feature import Feature

AMPLITUDE_FLOOR = 0.5  # [1] of min_amplitude, candidate energy threshold
NOISE_FLOOR = 2.0  # [1] of the band-passed noise power
PROMINENCE_SIGMAS = 3.0  # [1] extrema stand out of the band-passed per-axis noise by this
PADLEN = 15  # [samples] sosfiltfilt edge padding of the order-2 band-pass
FREQ_SLACK = 0.2  # [1] relative slack on the frequency band for swing spacing


def band_activity(
    s: Signals, config: DetectionConfig
) -> tuple[np.ndarray, np.ndarray, float, float] | None:
    """Band-passed positions (N, 3) [m], their moving energy (N,) [m^2] over one slowest
    period, the candidate threshold [m^2] and the band's per-axis noise variance [m^2]; None
    when the demo is too short or the band lies above Nyquist. Where the energy exceeds the
    threshold the object oscillates (it is not at rest, whether or not the swing qualifies as
    shaking)."""
    sh = config.shaking
    pos = s.position_raw
    n = len(pos)
    nyq = 0.5 * s.rate
    lo = 0.7 * sh.min_frequency
    hi = min(1.3 * sh.max_frequency, 0.9 * nyq)
    if hi <= lo or n < max(3 * int(s.rate / lo), PADLEN + 1):
        return None
    sos = butter_bandpass(2, lo / nyq, hi / nyq)
    r = sosfiltfilt(sos, pos - pos.mean(axis=0))
    half = max(1, int(0.5 * s.rate / sh.min_frequency))
    energy = moving_sum(np.sum(r**2, axis=1), half) / (2 * half + 1)
    noise_axis = s.sigma_p**2 * (hi - lo) / nyq
    thresh = max(0.5 * (AMPLITUDE_FLOOR * sh.min_amplitude) ** 2, NOISE_FLOOR * 3.0 * noise_axis)
    return r, energy, thresh, noise_axis


def detect_shaking(s: Signals, config: DetectionConfig) -> list[Feature]:
    sh = config.shaking
    band = band_activity(s, config)
    if band is None:
        return []
    r, energy, thresh, noise_axis = band
    cand = (energy > thresh) & s.valid
    out = []
    for a, b in zip(*runs(cand), strict=True):
        if (b - a) * s.dt < 0.5 * sh.min_duration:
            continue
        out += _region(s, config, r, a, b, noise_axis)
    return out


def _region(s: Signals, config: DetectionConfig, r: np.ndarray, a: int, b: int, noise_axis):
    sh = config.shaking
    seg = r[a:b]
    _, _, vt = np.linalg.svd(seg - seg.mean(axis=0), full_matrices=False)
    axis = vt[0]
    x = seg @ axis
    swing = 2.0 * np.sqrt(2.0) * np.std(x)  # peak to peak of a sinusoid with this rms
    prominence = max(min(sh.min_amplitude, 0.5 * swing), PROMINENCE_SIGMAS * np.sqrt(noise_axis))
    min_dist = max(1, int(0.8 * s.rate / (2.0 * sh.max_frequency * (1 + FREQ_SLACK))))
    peaks = find_peaks(x, prominence=prominence, distance=min_dist)
    troughs = find_peaks(-x, prominence=prominence, distance=min_dist)
    ext, kind = alternating_extrema(peaks, troughs, x)
    if len(ext) < sh.min_reversals:
        return []
    # 3D turn at each extremum: the chords over the quarter period before and after it
    # (a straight shake turns by 180 deg, a circular stir by 90; chords average the noise)
    gap = np.diff(ext)
    q_before = np.concatenate([[gap[0]], gap]) // 2
    q_after = np.concatenate([gap, [gap[-1]]]) // 2
    i_before = np.clip(ext - np.maximum(q_before, 1), 0, len(seg) - 1)
    i_after = np.clip(ext + np.maximum(q_after, 1), 0, len(seg) - 1)
    # on the real motion, not the band-passed one: a band-pass rings after a fast reach, and
    # that ringing reverses only in the filtered signal
    raw = s.position_raw[a:b]
    v0, v1 = raw[ext] - raw[i_before], raw[i_after] - raw[ext]
    cos = np.einsum("ij,ij->i", v0, v1) / np.maximum(
        np.linalg.norm(v0, axis=1) * np.linalg.norm(v1, axis=1), 1e-12
    )
    reversal = cos < np.cos(sh.reversal_angle)
    half_period = gap * s.dt
    swing_pp = np.abs(np.diff(x[ext]))
    link = (
        (half_period >= 0.5 / (sh.max_frequency * (1 + FREQ_SLACK)))
        & (half_period <= 0.5 / (sh.min_frequency * (1 - FREQ_SLACK)))
        & (swing_pp >= 2.0 * sh.min_amplitude * (1 - FREQ_SLACK))
        & reversal[:-1]
        & reversal[1:]
    )
    out = []
    # chains of good links; one or two bad links (a reversal lost in noise or a dropout) within
    # a slowest period are bridged
    la_all, lb_all = runs(link)
    if len(la_all) > 1:
        t_ext = s.t[a + ext]
        gap_ok = (la_all[1:] - lb_all[:-1] <= 2) & (
            t_ext[la_all[1:]] - t_ext[lb_all[:-1]] <= 1.0 / sh.min_frequency
        )
        group = np.concatenate([[0], np.cumsum(~gap_ok)])
        first = np.flatnonzero(np.concatenate([[True], np.diff(group) > 0]))
        last = np.concatenate([first[1:], [len(la_all)]]) - 1
        la_all, lb_all = la_all[first], lb_all[last]
    for la, lb in zip(la_all, lb_all, strict=True):
        count = int(lb - la + 1)  # extrema la..lb
        if count < sh.min_reversals:
            continue
        good = link[la:lb]
        t_first, t_last = s.t[a + ext[la]], s.t[a + ext[lb]]
        frequency = float(0.5 / np.mean(half_period[la:lb][good]))
        quarter = 0.25 / frequency
        t0 = max(s.t[0], t_first - quarter)
        t1 = min(s.t[-1], t_last + quarter)
        if t1 - t0 < sh.min_duration:
            continue
        amplitude = float(np.median(swing_pp[la:lb][good]) / 2.0)
        if not (sh.min_frequency <= frequency <= sh.max_frequency):
            continue
        if amplitude < sh.min_amplitude:
            continue
        s_a = margin_score(amplitude, sh.min_amplitude, max(np.sqrt(noise_axis), 1e-3))
        s_n = margin_score(count, sh.min_reversals, 1.0)
        s_t = margin_score(t1 - t0, sh.min_duration, 0.1)
        out.append(
            Feature(
                id="",
                kind="shaking",
                t_start=float(t0),
                t_end=float(t1),
                score=float((s_a * s_n * s_t) ** (1 / 3)),
                fields={
                    "frequency": float(frequency),
                    "amplitude": amplitude,
                    "axis": axis.tolist(),
                    "reversals": int(count),
                },
            )
        )
    return out
