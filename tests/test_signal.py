"""``core.signal``: the NumPy Savitzky-Golay filter, Butterworth band-pass and peak finding give
what ``scipy.signal`` gives, for every argument the detection passes, on random data."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal as sp

from tacit.core import signal

TIGHT = 1e-10  # [1] of the data's scale: what rounding may leave between the two


def close(ours: np.ndarray, theirs: np.ndarray) -> None:
    scale = max(float(np.abs(theirs).max()), 1e-300)
    np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=TIGHT * scale)


@pytest.mark.parametrize("deriv", [0, 1, 2])
@pytest.mark.parametrize(
    "window, polyorder, n",
    [(3, 2, 5), (3, 2, 4), (5, 2, 5), (5, 2, 80), (7, 2, 300), (31, 2, 1000), (121, 2, 4000),
     (241, 2, 2000), (3, 1, 10), (5, 1, 40), (9, 2, 9)],
)  # fmt: skip
def test_savgol_filter_is_scipys_interp_mode(window, polyorder, deriv, n):
    """signals._savgol (polyorder min(2, window - 1), delta the sample period, columns of
    positions and quaternions) and Kinematics (window >= 5, polyorder 2)."""
    rng = np.random.default_rng(window * 1000 + n + deriv)
    for x, delta in [
        (rng.normal(size=(n, 3)), 1.0 / 120.0),
        (np.cumsum(rng.normal(size=(n, 4)), axis=0), 1.0 / 30.0),
        (rng.normal(size=n) * 1e3 + 5.0, 0.7),
    ]:
        theirs = sp.savgol_filter(x, window, polyorder, deriv=deriv, delta=delta, axis=0)
        ours = signal.savgol_filter(x, window, polyorder, deriv=deriv, delta=delta)
        assert ours.shape == theirs.shape
        close(ours, theirs)


def test_savgol_filter_keeps_polynomials_and_refuses_bad_windows():
    t = np.linspace(-1.0, 2.0, 50)
    dt = t[1] - t[0]
    x = 3.0 * t**2 - t + 0.5
    np.testing.assert_allclose(signal.savgol_filter(x, 7, 2), x, atol=1e-12)
    np.testing.assert_allclose(signal.savgol_filter(x, 7, 2, 1, dt), 6.0 * t - 1.0, atol=1e-9)
    np.testing.assert_allclose(signal.savgol_filter(x, 7, 2, 2, dt), 6.0, atol=1e-6)
    np.testing.assert_array_equal(signal.savgol_filter(x, 7, 1, 2, dt), 0.0)
    for window in (4, 51, 0):
        with pytest.raises(ValueError):
            signal.savgol_filter(x, window, 2)


# the shaking detector's bands: 0.7 min_frequency to min(1.3 max_frequency, 0.9 Nyquist)
BANDS = [(rate, 0.7 * lo, min(1.3 * hi, 0.45 * rate))
         for rate in (30.0, 60.0, 120.0, 240.0, 1000.0)
         for lo, hi in ((1.5, 8.0), (0.5, 3.0), (2.0, 12.0))]  # fmt: skip


@pytest.mark.parametrize("rate, lo, hi", BANDS)
def test_butter_bandpass_is_scipys_filter(rate, lo, hi):
    """The same transfer function as scipy's sections (its pairing of poles and zeros differs,
    the product does not): the frequency responses agree, and so do both filters' outputs."""
    nyq = 0.5 * rate
    ours = signal.butter_bandpass(2, lo / nyq, hi / nyq)
    theirs = sp.butter(2, [lo / nyq, hi / nyq], btype="band", output="sos")
    w = np.linspace(0.0, np.pi, 512)
    close(sp.sosfreqz(ours, worN=w)[1], sp.sosfreqz(theirs, worN=w)[1])
    x = np.random.default_rng(int(rate)).normal(size=(max(400, int(8 * rate)), 3))
    close(signal.sosfiltfilt(ours, x), sp.sosfiltfilt(theirs, x, axis=0))


@pytest.mark.parametrize("n", [16, 63, 64, 65, 200, 1000, 7001])
@pytest.mark.parametrize("order", [2, 4])
def test_sosfiltfilt_is_scipys(n, order):
    """Blocks of the IIR recursion (BLOCK samples) on any length, 1-D and (N, k) signals, from
    scipy's own sections, and sosfilt_zi."""
    rng = np.random.default_rng(n + order)
    sos = sp.butter(order, [0.05, 0.3], btype="band", output="sos")
    np.testing.assert_allclose(signal.sosfilt_zi(sos), sp.sosfilt_zi(sos), rtol=0, atol=1e-12)
    padlen = 3 * (2 * len(sos) + 1)
    if n <= padlen:
        with pytest.raises(ValueError):
            signal.sosfiltfilt(sos, rng.normal(size=n))
        return
    for x in (rng.normal(size=n), rng.normal(size=(n, 3)) + 10.0, np.cumsum(rng.normal(size=n))):
        close(signal.sosfiltfilt(sos, x), sp.sosfiltfilt(sos, x, axis=0))
    zi = rng.normal(size=(len(sos), 2, 3))
    x = rng.normal(size=(n, 3))
    close(signal.sosfilt(sos, x, zi), sp.sosfilt(sos, x, axis=0, zi=zi)[0])


def random_profiles(rng: np.random.Generator) -> list[np.ndarray]:
    """Signals with noise, plateaus, ties, -inf ends (as speed_extrema pads) and NaN."""
    n = 3000
    smooth = np.convolve(rng.normal(size=n + 40), np.ones(41) / 41, mode="valid")[:n]
    steps = np.round(rng.normal(size=n).cumsum() / 3.0)  # many plateaus and equal peaks
    ties = rng.integers(0, 4, size=n).astype(float)
    padded = np.concatenate([[-np.inf], np.abs(smooth), [-np.inf]])
    nan = smooth.copy()
    nan[rng.integers(0, n, 20)] = np.nan
    return [smooth, -smooth, steps, ties, padded, nan, rng.normal(size=7), np.ones(50)]


@pytest.mark.parametrize("dense", [0, signal.DENSE_PEAKS, 1 << 40])
@pytest.mark.parametrize("seed", range(4))
def test_find_peaks_finds_scipys_peaks(seed, dense, monkeypatch):
    """Every combination the detectors use: prominence alone (speed_extrema) and prominence with
    a distance (shaking), over a range of thresholds, and the prominences themselves; with the
    prominences from the range tables, from comparing all at once, and as chosen by size."""
    monkeypatch.setattr(signal, "DENSE_PEAKS", dense)
    rng = np.random.default_rng(seed)
    for x in random_profiles(rng):
        local = sp.find_peaks(x)[0]
        np.testing.assert_array_equal(signal.local_maxima(x), local)
        if len(local):
            theirs = sp.peak_prominences(x, local)[0]
            np.testing.assert_array_equal(signal.peak_prominences(x, local), theirs)
        finite = x[np.isfinite(x)]
        spread = float(finite.max() - finite.min()) if len(finite) else 1.0
        for prominence in (0.0, 0.01 * spread, 0.1 * spread, 0.5 * spread, 2.0 * spread):
            for distance in (None, 1, 2.5, 7, 40):
                theirs = sp.find_peaks(x, prominence=prominence, distance=distance)[0]
                ours = signal.find_peaks(x, prominence=prominence, distance=distance)
                np.testing.assert_array_equal(ours, theirs)


def test_find_peaks_edges():
    assert len(signal.find_peaks(np.array([]), prominence=0.1)) == 0
    assert len(signal.find_peaks(np.array([1.0, 2.0]), prominence=0.1)) == 0
    np.testing.assert_array_equal(signal.find_peaks(np.array([0.0, 1.0, 1.0, 0.0]), 0.5), [1])
    with pytest.raises(ValueError):
        signal.find_peaks(np.zeros(5), distance=0.5)


def test_detect_does_not_import_scipy_signal(tmp_path):
    """The command's whole path (reading, smoothing, every detector, the scene's planes) runs
    without scipy.signal, whose import alone costs more than a long demo's detection."""
    from tacit.perception.synthetic import simulate
    from tacit.perception.synthetic.scene import write_ply

    sim = simulate("shake_bottle", seed=0, rate=120.0)
    sim.demo.write(tmp_path / "demo.csv")
    write_ply(tmp_path / "scene.ply", sim.scene_points)
    code = (
        "import sys\n"
        "from tacit.cli import main\n"
        "try:\n"
        "    main(sys.argv[1:])\n"
        "finally:\n"
        "    print('LOADED', 'scipy.signal' in sys.modules)\n"
    )
    args = ["detect", str(tmp_path / "demo.csv"), "--scene", str(tmp_path / "scene.ply")]
    args += ["--out", str(tmp_path / "features.json")]
    done = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "shaking-1" in done.stdout
    assert done.stdout.strip().endswith("LOADED False")
