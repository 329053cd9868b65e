"""bowsynth.dsp's designs and filters against scipy.signal (an independent implementation)."""
import numpy as np
import pytest
from scipy import signal as sps

from bowsynth import dsp


@pytest.mark.parametrize("atten", [30.0, 60.0, 100.0])
def test_kaiser_beta(atten):
    assert dsp.kaiser_beta(atten) == pytest.approx(sps.kaiser_beta(atten), rel=1e-14)


@pytest.mark.parametrize("os_factor", [2, 3, 8, 32])
def test_decimation_filter_is_scipys_firwin(os_factor):
    h = dsp.decimation_filter(os_factor)
    ref = sps.firwin(h.size, 1.0 / os_factor, window=("kaiser", sps.kaiser_beta(100.0)))
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-14 * np.max(np.abs(ref)))


@pytest.mark.parametrize("fc,fs", [(10.0, 48000.0), (20.0, 44100.0), (500.0, 8000.0)])
def test_butterworth_highpass(fc, fs):
    ref = sps.butter(2, fc, "highpass", fs=fs, output="sos")
    np.testing.assert_allclose(dsp.butter2_highpass(fc, fs), ref, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("f0,q,fs", [(100.0, 15.0, 48000.0), (2500.0, 2.5, 44100.0), (540.0, 25.0, 96000.0)])
def test_peak_biquad_is_iirpeak(f0, q, fs):
    b, a = dsp.peak_biquad(f0, q, fs)
    rb, ra = sps.iirpeak(f0, q, fs=fs)
    np.testing.assert_allclose(b, rb, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(a, ra, rtol=1e-12, atol=1e-16)


def test_shelf_is_the_bilinear_transform():
    w1, w2, fs = 2 * np.pi * 250.0, 2 * np.pi * 4000.0, 48000.0
    b, a = dsp.shelf1(w1, w2, fs)
    rb, ra = sps.bilinear([1.0 / w1, 1.0], [1.0 / w2, 1.0], fs=fs)
    np.testing.assert_allclose(b, rb, rtol=1e-12)
    np.testing.assert_allclose(a, ra, rtol=1e-12)
    f = np.array([50.0, 1000.0, 9000.0])
    np.testing.assert_allclose(dsp.freq_response(b, a, f, fs), sps.freqz(rb, ra, worN=f, fs=fs)[1], rtol=1e-12)


def test_streamed_filters_equal_scipy_on_the_whole_signal():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((2, 9000))
    b, a = dsp.peak_biquad(175.0, 25.0, 48000.0)
    z = np.zeros((2, 2))
    y = np.concatenate([dsp.lfilter(b, a, x[:, i:i + 1000], z) for i in range(0, 9000, 1000)], axis=1)
    np.testing.assert_allclose(y, sps.lfilter(b, a, x, axis=1), rtol=1e-12, atol=1e-13)
    sos = dsp.butter2_highpass(10.0, 48000.0)
    ch = dsp.SosChain(sos, 2)
    y = np.concatenate([ch.process(x[:, i:i + 777]) for i in range(0, 9000, 777)], axis=1)
    # poles at 1 - 1.3e-3: rounding differences of the two recursions are amplified ~1/(1-|p|)
    np.testing.assert_allclose(y, sps.sosfilt(sos, x, axis=1), rtol=0, atol=3e-11)


@pytest.mark.parametrize("n,m", [(100, 7), (5000, 40), (30000, 301)])
def test_convolve_valid(n, m):
    rng = np.random.default_rng(1)
    x, h = rng.standard_normal(n), rng.standard_normal(m)
    np.testing.assert_allclose(dsp.convolve_valid(x, h), np.convolve(x, h, "valid"), rtol=0,
                               atol=1e-12 * np.sum(np.abs(h)) * np.max(np.abs(x)))


def test_render_does_not_import_scipy_signal():
    import subprocess
    import sys
    code = ("import sys, bowsynth.cli, bowsynth.audio, bowsynth.midi; "
            "print('scipy.signal' in sys.modules, 'scipy.stats' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.split() == ["False", "False"]
