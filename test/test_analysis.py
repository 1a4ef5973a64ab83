"""Analysis primitives against closed-form expectations."""
from __future__ import annotations

import numpy as np
import pytest

from wt_drivetrain import analysis


def test_amplitude_spectrum_reads_sinusoid_amplitudes():
    fs, T = 1000.0, 8.0
    t = np.arange(int(fs * T)) / fs
    x = 5.0 + 3.0 * np.sin(2 * np.pi * 2.5 * t) + 0.5 * np.sin(2 * np.pi * 66.5 * t + 1.0)
    f, a = analysis.amplitude_spectrum(x, fs)
    assert f[1] == pytest.approx(1 / T)
    assert a[np.argmin(abs(f - 2.5))] == pytest.approx(3.0, rel=1e-6)  # on-bin
    peaks = analysis.spectral_peaks(f, a, n=2)
    assert [round(p.frequency_hz, 3) for p in peaks] == [2.5, 66.5]
    # off-bin (66.5 is between bins at 0.125 Hz spacing? no: 66.5*8 = 532 on-bin); Hann scalloping <= 15 %
    assert peaks[1].amplitude == pytest.approx(0.5, rel=0.16)
    labelled = analysis.label_peaks(peaks, {"mode 7": 2.51, "mode 6": 66.52}, tolerance_hz=0.2)
    assert [p.label for p in labelled] == ["mode 7", "mode 6"]


def test_parseval_like_energy_of_white_noise_is_bounded():
    rng = np.random.default_rng(1)
    f, a = analysis.amplitude_spectrum(rng.normal(size=4096), 100.0)
    assert np.all(np.isfinite(a)) and a.max() < 0.2


def test_del_of_pure_sine_equals_its_range():
    # a sine of amplitude A at f Hz over T s: f*T cycles of range 2A; DEL at f_eq = f equals 2A for any m
    fs, f0, A, T = 200.0, 2.0, 1.5, 10.0
    t = np.arange(int(fs * T) + 1) / fs
    x = A * np.sin(2 * np.pi * f0 * t)
    for m in (3.0, 4.0, 10.0):
        assert analysis.damage_equivalent_load(x, T, m=m, f_eq_hz=f0) == pytest.approx(2 * A, rel=0.02)
    assert analysis.dynamic_amplification(x + 10.0, 10.0) == pytest.approx(1.15, rel=1e-3)


def test_bad_inputs():
    with pytest.raises(analysis.AnalysisError, match="fs"):
        analysis.amplitude_spectrum(np.ones(10), 0.0)
    with pytest.raises(analysis.AnalysisError, match="1-D"):
        analysis.amplitude_spectrum(np.ones(2), 10.0)
    with pytest.raises(analysis.AnalysisError, match="duration"):
        analysis.damage_equivalent_load(np.ones(10), 0.0)
