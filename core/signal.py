"""The few ``scipy.signal`` operations the detection uses, in NumPy.

Importing ``scipy.signal`` costs more than a long demo's whole detection (its array-API
decorators rewrite the docstring of every function in the package); the detection needs four of
its functions, with the arguments below, and they are short in NumPy:

- ``savgol_filter``: Savitzky-Golay smoothing and differentiation along the first axis, with
  SciPy's default edge mode ``"interp"`` (the samples within half a window of either end take
  the polynomial fitted to the first or last full window);
- ``butter_bandpass`` and ``sosfiltfilt``: a digital Butterworth band-pass as second-order
  sections (``scipy.signal.butter(order, (low, high), btype="band", output="sos")``, the same
  transfer function) applied forwards and backwards with SciPy's default odd padding and
  steady-state initial conditions;
- ``find_peaks`` with ``prominence`` and ``distance``: the same peaks.

They compute what SciPy computes up to rounding (``tests/test_signal.py`` compares them on random
data). The IIR recursion, a loop over samples in SciPy's C, runs here in blocks of ``BLOCK``
samples: one matrix product gives every block's response from rest, and a prefix scan over the
blocks the state each starts from (``_section``).
"""

from __future__ import annotations

import math

import numpy as np

BLOCK = 32  # [samples] per block of the IIR recursion (each block a row of one product)
DENSE_PEAKS = 1 << 17  # [1] peaks x samples up to which prominences compare all at once


# ----- Savitzky-Golay ----------------------------------------------------------------------
def savgol_weights(window: int, polyorder: int, deriv: int = 0, delta: float = 1.0) -> np.ndarray:
    """(window, window): row ``p`` dotted with ``window`` consecutive samples gives the
    ``deriv``-th derivative (sample spacing ``delta``) at the window's sample ``p`` of the
    least-squares polynomial of order ``polyorder`` through them (``savgol_coeffs(...,
    pos=p, use="dot")``). The polynomial is written about the window's middle, which keeps the
    design matrix well conditioned for long windows."""
    if deriv > polyorder:
        return np.zeros((window, window))
    u = np.arange(window, dtype=float) - (window - 1) / 2.0
    design = u[:, None] ** np.arange(polyorder + 1)  # (window, polyorder + 1)
    fit = np.linalg.pinv(design)  # polynomial coefficients from the samples
    powers = np.arange(polyorder + 1)
    factor = np.array([math.perm(int(o), deriv) for o in powers], dtype=float)
    exponent = np.maximum(powers - deriv, 0)
    value = np.where(powers >= deriv, factor * u[:, None] ** exponent, 0.0)  # d^deriv/du^deriv
    return (value @ fit) / delta**deriv


def savgol_filter(
    x: np.ndarray, window_length: int, polyorder: int, deriv: int = 0, delta: float = 1.0
) -> np.ndarray:
    """``scipy.signal.savgol_filter(x, window_length, polyorder, deriv, delta, axis=0,
    mode="interp")`` for an odd ``window_length`` at most ``len(x)``: (N, ...) float."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if window_length % 2 == 0 or not 0 < window_length <= n:
        raise ValueError(f"expected an odd window_length of at most {n}, got {window_length}")
    if polyorder >= window_length:
        raise ValueError("polyorder must be less than window_length")
    half = window_length // 2
    weights = savgol_weights(window_length, polyorder, deriv, delta)
    flat = x.reshape(n, -1)
    out = np.empty_like(flat)
    middle = weights[half][::-1]  # np.convolve flips its kernel
    for c in range(flat.shape[1]):
        out[half : n - half, c] = np.convolve(flat[:, c], middle, mode="valid")
    out[:half] = weights[:half] @ flat[:window_length]
    out[n - half :] = weights[window_length - half :] @ flat[n - window_length :]
    return out.reshape(x.shape)


# ----- Butterworth band-pass, zero phase ---------------------------------------------------
def butter_bandpass(order: int, low: float, high: float) -> np.ndarray:
    """Second-order sections (order, 6) of the digital Butterworth band-pass of even ``order``
    between ``low`` and ``high`` (fractions of Nyquist, ``0 < low < high < 1``): the filter of
    ``scipy.signal.butter(order, (low, high), btype="band", output="sos")``. The analog
    prototype's poles are moved to the band (``lp2bp_zpk``) after prewarping and into the z
    plane by the bilinear transform (``bilinear_zpk``); each section holds a pair of complex
    conjugate poles and the zeros at z = 1 and z = -1, the first the gain."""
    if order < 2 or order % 2:
        raise ValueError(f"expected an even order of at least 2, got {order}")
    if not 0.0 < low < high < 1.0:
        raise ValueError(f"expected 0 < low < high < 1, got {low}, {high}")
    fs2 = 4.0  # the bilinear transform's 2 fs, for fs = 2 (frequencies as fractions of Nyquist)
    warped = fs2 * np.tan(np.pi * np.array([low, high]) / 2.0)
    bw, wo = warped[1] - warped[0], math.sqrt(warped[0] * warped[1])
    prototype = -np.exp(1j * np.pi * np.arange(-order + 1, order, 2) / (2 * order))
    p_lp = prototype * bw / 2.0
    root = np.sqrt(p_lp**2 - wo**2)
    poles = np.concatenate([p_lp + root, p_lp - root])  # the analog band-pass's 2 order poles
    gain = bw**order * np.real(fs2**order / np.prod(fs2 - poles))
    z_poles = (fs2 + poles) / (fs2 - poles)
    upper = np.sort_complex(z_poles[z_poles.imag > 0])
    sos = np.zeros((order, 6))
    sos[:, 0], sos[:, 2] = 1.0, -1.0  # (1 - z^-1)(1 + z^-1)
    sos[:, 3], sos[:, 4], sos[:, 5] = 1.0, -2.0 * upper.real, np.abs(upper) ** 2
    sos[0, :3] *= gain
    return sos


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """(sections, 2) initial states for the steady state of a unit step
    (``scipy.signal.sosfilt_zi``): each section's state is its own steady state scaled by the
    DC gain of the sections before it."""
    zi = np.empty((len(sos), 2))
    scale = 1.0
    for k, (b0, b1, b2, a0, a1, a2) in enumerate(np.asarray(sos, dtype=float)):
        b0, b1, b2, a1, a2 = b0 / a0, b1 / a0, b2 / a0, a1 / a0, a2 / a0
        # the fixed point of the transposed direct form II with input 1 and output b0 + z0
        z0 = (b1 + b2 - (a1 + a2) * b0) / (1.0 + a1 + a2)
        zi[k] = scale * z0, scale * (b2 - a2 * (b0 + z0))
        scale *= (b0 + b1 + b2) / (1.0 + a1 + a2)
    return zi


def _section(x: np.ndarray, coeffs: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """One second-order section (b0 b1 b2 a0 a1 a2) in transposed direct form II along the rows
    of ``x`` (k, N), from the states ``zi`` (2, k).

    From the third sample on the output obeys ``y_t = u_t - a1 y_(t-1) - a2 y_(t-2)`` with
    ``u_t = b0 x_t + b1 x_(t-1) + b2 x_(t-2)``, which runs in blocks of ``BLOCK`` samples:
    within a block the output is the recursion's impulse response times the block's ``u``
    (one matrix product for all blocks) plus its response to the state before the block, and
    the states before the blocks follow from each other by a prefix scan (``log2(blocks)``
    array steps). The state is kept as the recursion's two first-order stages with the poles
    ``p`` and ``q`` (``v_t = u_t + p v_(t-1)``, ``y_t = v_t + q y_(t-1)``): the pair
    ``(y, v)``, not two consecutive outputs, whose difference would lose digits wherever the
    poles lie near z = 1 (a narrow band at a high rate) and so grow the rounding error from
    block to block.
    """
    b0, b1, b2, a0, a1, a2 = np.asarray(coeffs, dtype=float) / coeffs[3]
    k, n = x.shape
    y = np.empty((k, n))
    z0, z1 = np.asarray(zi, dtype=float).reshape(2, k)
    for t in range(min(n, 2)):  # the two samples that still read the initial state
        y[:, t] = b0 * x[:, t] + z0
        z0, z1 = b1 * x[:, t] - a1 * y[:, t] + z1, b2 * x[:, t] - a2 * y[:, t]
    if n <= 2:
        return y
    size = n - 2
    m = min(BLOCK, size)
    blocks = -(-size // m)
    ub = np.zeros((k, blocks * m))  # u in rows of one block each
    ub[:, :size] = b0 * x[:, 2:] + b1 * x[:, 1:-1] + b2 * x[:, :-2]
    ub = ub.reshape(k * blocks, m)
    # the poles: z^2 + a1 z + a2 = (z - p)(z - q), the larger root first (no cancellation)
    root = np.sqrt(complex(a1 * a1 - 4.0 * a2))
    p = (-a1 - root) / 2.0 if a1 > 0 else (-a1 + root) / 2.0
    q = a2 / p if p != 0 else -a1 - p
    tau = np.arange(m)
    p_pow, q_pow = p ** (tau + 1), q ** (tau + 1)  # p^(t+1), q^(t+1)
    # y's response to a unit u at the block's start, e_t = sum_i q^(t-i) p^i (its recursion),
    # and to a unit v before the block, g_t = p e_t
    e = np.empty(m, complex)
    e[0] = 1.0
    for t in range(1, m):
        e[t] = q * e[t - 1] + p_pow[t - 1]
    g = p * e
    lags = tau[None, :] - tau[:, None]
    upper = np.where(lags >= 0, e.real[np.maximum(lags, 0)], 0.0)  # (m, m): [j, t] = e_(t-j)
    end_weights = np.stack([upper[:, m - 1], (p ** (m - 1 - tau)).real, (p ** (m - 1 - tau)).imag])
    ends = ub @ end_weights.T  # y and v at each block's end from rest, (k blocks, 3)
    # (y, v) before each block: S_0 from the first two outputs, S_(j+1) = J S_j + (block j's
    # own y and v at its end), summed as a prefix scan
    state_y = np.empty((k, blocks), complex)
    state_v = np.empty((k, blocks), complex)
    state_y[:, 0], state_v[:, 0] = y[:, 1], y[:, 1] - q * y[:, 0]
    state_y[:, 1:] = ends[:, 0].reshape(k, blocks)[:, :-1]
    state_v[:, 1:] = (ends[:, 1] + 1j * ends[:, 2]).reshape(k, blocks)[:, :-1]
    jump_y, jump_g, jump_v, shift = q_pow[m - 1], g[m - 1], p_pow[m - 1], 1
    while shift < blocks:
        sy, sv = state_y[:, :-shift], state_v[:, :-shift]
        add_y, add_v = jump_y * sy + jump_g * sv, jump_v * sv
        state_y[:, shift:] += add_y
        state_v[:, shift:] += add_v
        # J^2 of the upper triangular [[q^s, g], [0, p^s]]
        jump_y, jump_g, jump_v = jump_y**2, jump_g * (jump_y + jump_v), jump_v**2
        shift *= 2
    # every block: its u through the impulse response plus Re(q^(t+1) Y + g_t V), one product
    states = np.stack([state_y.real, state_y.imag, state_v.real, state_v.imag], axis=-1)
    inputs = np.concatenate([ub, states.reshape(k * blocks, 4)], axis=1)
    out = inputs @ np.concatenate([upper, [q_pow.real, -q_pow.imag, g.real, -g.imag]])
    y[:, 2:] = out.reshape(k, blocks * m)[:, :size]
    return y


def _sosfilt_rows(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """The sections in turn along the rows of ``x`` (k, N); ``zi`` (sections, 2, k)."""
    for coeffs, z in zip(np.asarray(sos, dtype=float), zi, strict=True):
        x = _section(x, coeffs, z)
    return x


def sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)[0]`` for ``x`` (N, k) and ``zi``
    (sections, 2, k)."""
    x = np.asarray(x, dtype=float)
    return _sosfilt_rows(sos, np.ascontiguousarray(x.T), zi).T


def sosfiltfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x, axis=0)``: forwards then backwards (zero phase), on
    ``x`` (N, ...) extended at both ends by odd reflection over ``3 (2 sections + 1)`` samples
    (fewer by the sections without a z^-2 term), from the steady state of the first (last)
    sample."""
    sos = np.asarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    rows = x.reshape(len(x), -1).T  # (k, N): each channel one contiguous row
    ntaps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    edge = 3 * ntaps
    if len(x) <= edge:
        raise ValueError(f"the signal must be longer than the padding, {edge} samples")
    ext = np.concatenate(
        [
            2 * rows[:, :1] - rows[:, edge:0:-1],
            rows,
            2 * rows[:, -1:] - rows[:, -2 : -(edge + 2) : -1],
        ],
        axis=1,
    )
    zi = sosfilt_zi(sos)[:, :, None]
    y = _sosfilt_rows(sos, ext, zi * ext[:, 0])
    y = _sosfilt_rows(sos, np.ascontiguousarray(y[:, ::-1]), zi * y[:, -1])[:, ::-1]
    return np.ascontiguousarray(y[:, edge:-edge].T).reshape(x.shape)


# ----- peaks -------------------------------------------------------------------------------
def _sparse_table(x: np.ndarray, ufunc: np.ufunc) -> list[np.ndarray]:
    """Level ``k``: ``ufunc`` over the ``2^k`` samples from each index on (range queries)."""
    levels = [x]
    span = 1
    while 2 * span <= len(x):
        prev = levels[-1]
        levels.append(ufunc(prev[:-span], prev[span:]))
        span *= 2
    return levels


def _range(levels: list[np.ndarray], ufunc: np.ufunc, lo: np.ndarray, hi: np.ndarray):
    """``ufunc`` over x[lo..hi] (inclusive, lo <= hi) for arrays of ranges."""
    k = np.floor(np.log2(hi - lo + 1)).astype(int)
    out = np.empty(len(lo))
    for level in np.unique(k):
        at = k == level
        table = levels[level]
        out[at] = ufunc(table[lo[at]], table[hi[at] - (1 << int(level)) + 1])
    return out


def _barrier(maxima: list[np.ndarray], peaks: np.ndarray, value: np.ndarray, sign: int):
    """The nearest index before (``sign`` -1) or after (+1) each peak whose sample is higher
    than the peak (or NaN), -1 or N where there is none: binary lifting over the range maxima,
    jumping over every block of ``2^k`` samples that stays at or below the peak."""
    n = len(maxima[0])
    pos = peaks.copy()  # before: [pos, peak) stays low; after: (peak, pos] stays low
    for level in range(len(maxima) - 1, -1, -1):
        span = 1 << level
        table = maxima[level]
        if sign < 0:
            start = pos - span
            ok = start >= 0
            ok[ok] = table[start[ok]] <= value[ok]
            pos[ok] = start[ok]
        else:
            start = pos + 1
            ok = start + span <= n
            ok[ok] = table[start[ok]] <= value[ok]
            pos[ok] += span
    return pos - 1 if sign < 0 else pos + 1


def peak_prominences(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """(P,) ``scipy.signal.peak_prominences(x, peaks)[0]`` (no window): each peak's height above
    the higher of the lowest samples between it and the nearest higher sample on either side
    (or the end of ``x``; NaN counts as higher). Few peaks in a short signal compare every
    sample with every peak at once; otherwise range-maximum and -minimum tables answer the
    searches in ``log2(N)`` array steps."""
    x = np.asarray(x, dtype=float)
    peaks = np.asarray(peaks, dtype=np.int64)
    if not len(peaks):
        return np.zeros(0)
    value = x[peaks]
    if len(peaks) * len(x) <= DENSE_PEAKS:
        index = np.arange(len(x))
        higher = ~(x[None, :] <= value[:, None])  # (P, N)
        before = index[None, :] < peaks[:, None]
        left = np.where(higher & before, index, -1).max(axis=1) + 1
        right = np.where(higher & (index[None, :] > peaks[:, None]), index, len(x)).min(axis=1) - 1
        inside = (index[None, :] >= left[:, None]) & (index[None, :] <= right[:, None])
        low = np.where(inside, x, np.inf)  # the samples between the two barriers
        left_min = np.minimum(np.where(before, low, np.inf).min(axis=1), value)
        right_min = np.where(before, np.inf, low).min(axis=1)  # from the peak on
        return value - np.maximum(left_min, right_min)
    maxima = _sparse_table(x, np.maximum)
    minima = _sparse_table(x, np.minimum)
    left = _barrier(maxima, peaks, value, -1) + 1
    right = _barrier(maxima, peaks, value, 1) - 1
    left_min = _range(minima, np.minimum, left, peaks)
    right_min = _range(minima, np.minimum, peaks, right)
    return value - np.maximum(left_min, right_min)


def local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of the local maxima of ``x`` (N,): samples (or the middle of a run of equal
    samples, rounded down) with a lower neighbour on either side; not the first or last."""
    x = np.asarray(x, dtype=float)
    if len(x) < 3:
        return np.zeros(0, dtype=np.int64)
    starts = np.flatnonzero(np.concatenate([[True], x[1:] != x[:-1]]))  # runs of equal samples
    ends = np.concatenate([starts[1:], [len(x)]]) - 1
    inner = (starts > 0) & (ends < len(x) - 1)
    starts, ends = starts[inner], ends[inner]
    peak = (x[starts - 1] < x[starts]) & (x[ends + 1] < x[starts])
    return ((starts[peak] + ends[peak]) // 2).astype(np.int64)


def _select_by_distance(peaks: np.ndarray, priority: np.ndarray, distance: float) -> np.ndarray:
    """(P,) bool: the peaks kept when, highest first, each kept peak removes the others closer
    than ``distance`` samples (``scipy.signal.find_peaks``' rule, the same order of ties)."""
    import bisect

    d = math.ceil(distance)
    where = peaks.tolist()
    keep = np.ones(len(peaks), bool)
    for j in np.argsort(priority)[::-1].tolist():
        if not keep[j]:
            continue
        lo = bisect.bisect_left(where, where[j] - d + 1, 0, j)
        hi = bisect.bisect_left(where, where[j] + d, j + 1)
        keep[lo:j] = False
        keep[j + 1 : hi] = False
    return keep


def find_peaks(
    x: np.ndarray, prominence: float | None = None, distance: float | None = None
) -> np.ndarray:
    """Peak indices of ``x`` (N,) as ``scipy.signal.find_peaks(x, prominence=prominence,
    distance=distance)[0]``: local maxima (``local_maxima``), thinned to ``distance`` samples,
    then those with a prominence of at least ``prominence`` (``peak_prominences``)."""
    x = np.asarray(x, dtype=float).reshape(-1)
    if distance is not None and distance < 1:
        raise ValueError("`distance` must be greater or equal to 1")
    peaks = local_maxima(x)
    if distance is not None and len(peaks):
        peaks = peaks[_select_by_distance(peaks, x[peaks], distance)]
    if prominence is not None and len(peaks):
        peaks = peaks[prominence <= peak_prominences(x, peaks)]
    return peaks
