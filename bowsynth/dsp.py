"""Streaming filters of the render chain: decimation, second-order sections, the body.

:func:`decimation_filter` and :class:`Decimator` (aligned FIR decimation, the
``render`` path), :class:`FirDecimator` (the same filter, causal and summed in a
fixed order, so its output is bit-identical whatever the block size: the MIDI
stream), :class:`SosChain`, :class:`BodyFilter` and :data:`BODY_MODES`.

The few designs and filters the render needs are written here with numpy and
numba (the classical closed forms: Kaiser's window and beta, the bilinear
transform of a first-order shelf, the Butterworth high-pass and the
constant-peak resonator; direct-form-II-transposed recursions with carried
state; FFT convolution), so that rendering does not import scipy.signal,
which took 0.7-0.9 s of every start (``tests/test_dsp.py`` checks each
against scipy.signal).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .errors import ParameterError

#: Body filters: a first-order tilt (+6 dB/octave from ``tilt_hz[0]`` to
#: ``tilt_hz[1]``: the radiated pressure follows the body's velocity rather
#: than the bridge force, so it is brighter than the force's 1/k sawtooth), then
#: a direct path plus a parallel bank of constant-peak band-pass biquads, one
#: per mode (frequency Hz, Q, gain relative to the direct path).  The modes
#: are typical values of the lowest "signature" modes from the
#: violin-acoustics literature: the f-hole air mode A0, the corpus modes CBR,
#: B1-, B1+, and the broad "bridge hill" (e.g. Woodhouse, "The acoustics of
#: the violin: a review", Rep. Prog. Phys. 77 (2014) 115901; Bissinger's
#: signature-mode surveys).  They describe no particular instrument; the
#: cello set is the same pattern at the lower frequencies reported for
#: cellos (A0 ~ 100 Hz, B1 modes ~ 170-220 Hz).  A sketch of a body, not a
#: measured response.  The whole filter is scaled to unit gain at 1 kHz.
BODY_MODES = {
    "violin": {"tilt_hz": (250.0, 4000.0), "direct": 1.0, "modes": [
        (275.0, 15.0, 0.8),     # A0 (f-hole air mode)
        (405.0, 20.0, 0.4),     # CBR
        (470.0, 25.0, 1.0),     # B1-
        (540.0, 25.0, 1.0),     # B1+
        (2500.0, 2.5, 0.8),     # bridge hill
    ]},
    "cello": {"tilt_hz": (100.0, 2000.0), "direct": 1.0, "modes": [
        (100.0, 15.0, 0.8),     # A0
        (145.0, 20.0, 0.4),     # CBR-like
        (175.0, 25.0, 1.0),     # B1-
        (220.0, 25.0, 1.0),     # B1+
        (1000.0, 2.5, 0.8),     # bridge hill
    ]},
}


# ---------------------------------------------------------------------------
# designs and filters (numpy / numba; scipy.signal stays off the render path)
# ---------------------------------------------------------------------------
def kaiser_beta(atten_db: float) -> float:
    """Kaiser's window parameter for a stopband attenuation in dB (Kaiser 1974)."""
    a = float(atten_db)
    if a > 50.0:
        return 0.1102 * (a - 8.7)
    if a > 21.0:
        return 0.5842 * (a - 21.0) ** 0.4 + 0.07886 * (a - 21.0)
    return 0.0


def kaiser_lowpass(n: int, cutoff: float, beta: float) -> np.ndarray:
    """Linear-phase windowed-sinc lowpass of n taps, ``cutoff`` in units of Nyquist,
    Kaiser window ``beta``, scaled to DC gain 1."""
    m = np.arange(n) - 0.5 * (n - 1)
    h = cutoff * np.sinc(cutoff * m) * np.kaiser(n, beta)
    return h / np.sum(h)


def butter2_highpass(fc: float, fs: float) -> np.ndarray:
    """Second-order Butterworth high-pass (bilinear transform, corner prewarped) as one
    second-order section ``[[b0, b1, b2, 1, a1, a2]]``."""
    k = math.tan(math.pi * fc / fs)
    r2 = math.sqrt(2.0)
    norm = 1.0 / (1.0 + r2 * k + k * k)
    return np.array([[norm, -2.0 * norm, norm, 1.0, 2.0 * (k * k - 1.0) * norm,
                      (1.0 - r2 * k + k * k) * norm]])


def shelf1(w1: float, w2: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """First-order tilt H(s) = (1 + s/w1) / (1 + s/w2) by the bilinear transform
    s = 2 fs (1 - 1/z) / (1 + 1/z): (b, a) with a[0] = 1."""
    c1, c2 = 2.0 * fs / w1, 2.0 * fs / w2
    return np.array([(c1 + 1.0) / (c2 + 1.0), (1.0 - c1) / (c2 + 1.0)]), \
        np.array([1.0, (1.0 - c2) / (c2 + 1.0)])


def peak_biquad(f0: float, q: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant-peak resonator: gain 1 at f0, -3 dB bandwidth f0/q, zeros at DC and
    Nyquist (the bilinear transform of s B / (s^2 + s B + w0^2), prewarped)."""
    w0 = 2.0 * math.pi * f0 / fs
    t = math.tan(0.5 * w0 / q)
    g = 1.0 / (1.0 + t)
    return (1.0 - g) * np.array([1.0, 0.0, -1.0]), np.array([1.0, -2.0 * g * math.cos(w0), 2.0 * g - 1.0])


def freq_response(b, a, freqs, fs: float) -> np.ndarray:
    """H(e^{j w}) of b/a at ``freqs`` Hz."""
    zi = np.exp(-2j * math.pi * np.asarray(freqs, float) / fs)
    return np.polyval(np.asarray(b)[::-1], zi) / np.polyval(np.asarray(a)[::-1], zi)


@nb.njit(cache=True, _nrt=False)
def _lfilter_df2t(b, a, x, z, y):
    """y = b/a applied along axis 1 of x (a[0] = 1), direct form II transposed, state z
    (channels, order) carried in place."""
    order = z.shape[1]
    for c in range(x.shape[0]):
        for i in range(x.shape[1]):
            xi = x[c, i]
            yi = b[0] * xi + z[c, 0]
            for k in range(order - 1):
                z[c, k] = b[k + 1] * xi + z[c, k + 1] - a[k + 1] * yi
            z[c, order - 1] = b[order] * xi - a[order] * yi
            y[c, i] = yi


def lfilter(b, a, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """IIR filter b/a (a[0] = 1) along the last axis of x (1-D or (channels, n)), the
    state z of shape (channels, len(a) - 1) carried in place."""
    x2 = np.atleast_2d(np.asarray(x, dtype=np.float64))
    y = np.empty_like(x2)
    _lfilter_df2t(np.asarray(b, float), np.asarray(a, float), np.ascontiguousarray(x2), z, y)
    return y if np.ndim(x) == 2 else y[0]


def convolve_valid(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The 'valid' part of the convolution x * h (len(x) >= len(h)): direct for short
    filters, by FFT for long ones."""
    n, m = x.size, h.size
    if m <= 64 or n * m <= 1 << 18:
        return np.convolve(x, h, mode="valid")
    size = 1 << int(math.ceil(math.log2(n + m - 1)))
    full = np.fft.irfft(np.fft.rfft(x, size) * np.fft.rfft(h, size), size)
    return full[m - 1:n]


# ---------------------------------------------------------------------------
# streaming filters
# ---------------------------------------------------------------------------
def decimation_filter(os_factor: int, *, atten_db: float = 100.0) -> np.ndarray:
    """Kaiser-window lowpass for decimating by ``os_factor``: cutoff at the output
    Nyquist, transition +-0.0465 fs_out, length 2 os K + 1 (linear phase)."""
    if os_factor == 1:
        return np.ones(1)
    width = 2 * 0.093 / os_factor          # transition 0.4535..0.5465 fs_out, in internal-Nyquist units
    beta = kaiser_beta(atten_db)
    n_est = (atten_db - 7.95) / (2.285 * math.pi * width) + 1     # Kaiser's length estimate
    k = int(math.ceil((n_est - 1) / (2 * os_factor)))
    n = 2 * os_factor * k + 1
    return kaiser_lowpass(n, 1.0 / os_factor, beta)


class Decimator:
    """Streaming FIR decimation by an integer factor with the group delay removed.

    Output sample m is sum_j h[j] x[m os + D - j], D = (len(h) - 1) / 2; the
    input before the start is zero (the string at rest).  ``flush`` feeds the
    D zeros that the last outputs need.
    """

    def __init__(self, os_factor: int, h: np.ndarray | None = None):
        self.os = int(os_factor)
        self.h = decimation_filter(self.os) if h is None else np.asarray(h, float)
        self.D = (self.h.size - 1) // 2
        self.buf = np.zeros(self.D)          # pending input, buf[0] = x[m_next os - D]

    def process(self, x: np.ndarray) -> np.ndarray:
        if self.os == 1:
            return np.asarray(x, float)
        b = np.concatenate((self.buf, x))
        N = self.h.size
        if b.size < N:
            self.buf = b
            return np.empty(0)
        y = np.empty((1, (b.size - N) // self.os + 1))
        _fir_decimate(self.h, b[None, :], self.os, y.shape[1], N - 1, y)   # only the kept outputs
        y = y[0]
        self.buf = b[y.size * self.os:]
        return y

    def flush(self) -> np.ndarray:
        if self.os == 1:
            return np.empty(0)
        return self.process(np.zeros(self.D + self.os))


class SosChain:
    """Cascade of second-order sections with state carried between blocks
    (1-D signals, or ``channels`` rows filtered alike)."""

    def __init__(self, sos: np.ndarray, channels: int = 1):
        self.sos = np.atleast_2d(sos)
        self.zi = np.zeros((self.sos.shape[0], channels, 2))

    def process(self, x):
        y = np.asarray(x, dtype=np.float64)
        for k, sec in enumerate(self.sos):
            y = lfilter(sec[:3], sec[3:], y, self.zi[k])
        return y


class BodyFilter:
    """Tilt, then a direct path plus a parallel bank of band-pass resonators (BODY_MODES)."""

    def __init__(self, kind: str, fs: float):
        if kind not in BODY_MODES:
            raise ParameterError(f"body = {kind!r}; valid: none, {', '.join(BODY_MODES)}")
        spec = BODY_MODES[kind]
        f1, f2 = spec["tilt_hz"]
        w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
        bt, at = shelf1(w1, w2, fs)
        self.tilt = (bt, at)
        self.direct = spec["direct"]
        self.bank = []
        for f, q, g in spec["modes"]:
            if f < 0.45 * fs:
                self.bank.append((g,) + peak_biquad(f, q, fs))
        h = self.response(np.array([1000.0]), fs, scaled=False)
        self.scale = 1.0 / abs(h[0])

    def response(self, freqs, fs, *, scaled=True):
        """Complex frequency response at ``freqs`` (Hz)."""
        ht = freq_response(*self.tilt, freqs, fs)
        h = np.full(freqs.shape, self.direct, dtype=complex)
        for g, b, a in self.bank:
            h = h + g * freq_response(b, a, freqs, fs)
        return ht * h * (self.scale if scaled else 1.0)

    def process(self, x):
        """Filter a whole signal (starting from rest)."""
        return BodyFilterStream(self, 1).process(x)




@nb.njit(cache=True, _nrt=False)
def _fir_decimate(h, buf, os_factor, n_out, hist, y):
    """y[c, m] = sum_j h[j] buf[c, hist + m os - j], summed in j order (fixed)."""
    nt = h.size
    for c in range(buf.shape[0]):
        for m in range(n_out):
            base = hist + m * os_factor
            acc = 0.0
            for j in range(nt):
                acc += h[j] * buf[c, base - j]
            y[c, m] = acc


class FirDecimator:
    """Causal streaming FIR decimation of several channels, bit-identical for any block size.

    The filter is :func:`decimation_filter`; output sample m is
    sum_j h[j] x[m os - j] (the input before the start is zero), i.e. the
    aligned output of :class:`Decimator` delayed by ``latency`` = (len(h) - 1) /
    (2 os) output samples.  The sum runs in a fixed order in a numba loop
    (no FFT), so cutting the input into other blocks cannot change a bit.
    Input blocks must be multiples of ``os`` samples.
    """

    def __init__(self, os_factor: int, channels: int):
        self.os = int(os_factor)
        self.h = decimation_filter(self.os)
        self.latency = (self.h.size - 1) // (2 * self.os)
        self.hist = np.zeros((channels, self.h.size - 1))

    def process(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, float))
        n_in = x.shape[1]
        if n_in % self.os:
            raise ParameterError(f"FirDecimator: a block of {n_in} samples is not a multiple of {self.os}")
        if self.os == 1:
            return x.copy()
        n_out = n_in // self.os
        buf = np.concatenate((self.hist, x), axis=1)
        y = np.empty((x.shape[0], n_out))
        _fir_decimate(self.h, buf, self.os, n_out, self.hist.shape[1], y)
        self.hist = buf[:, buf.shape[1] - self.hist.shape[1]:].copy()
        return y


class BodyFilterStream:
    """A :class:`BodyFilter` (or the kind of one, at ``fs``) with its state carried between
    blocks, for ``channels`` rows (a 1-D block when there is one): cutting a signal into
    blocks does not change a sample."""

    def __init__(self, kind: "str | BodyFilter", fs: float | None = None, channels: int = 1):
        self.f = kind if isinstance(kind, BodyFilter) else BodyFilter(kind, fs)
        bt, at = self.f.tilt
        self.zt = np.zeros((channels, max(len(at), len(bt)) - 1))
        self.zb = [np.zeros((channels, max(len(a), len(b)) - 1)) for _, b, a in self.f.bank]

    def process(self, x: np.ndarray) -> np.ndarray:
        xt = lfilter(*self.f.tilt, x, self.zt)
        y = self.f.direct * xt
        for k, (g, b, a) in enumerate(self.f.bank):
            y = y + g * lfilter(b, a, xt, self.zb[k])
        return self.f.scale * y
