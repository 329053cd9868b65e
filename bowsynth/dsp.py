"""Streaming filters of the render chain: decimation, second-order sections, the body.

:func:`decimation_filter` and :class:`Decimator` (aligned FIR decimation, the
``render`` path), :class:`FirDecimator` (the same filter, causal and summed in a
fixed order, so its output is bit-identical whatever the block size: the MIDI
stream), :class:`SosChain`, :class:`BodyFilter` and :data:`BODY_MODES`.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
from scipy import signal as sps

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
# streaming filters
# ---------------------------------------------------------------------------
def decimation_filter(os_factor: int, *, atten_db: float = 100.0) -> np.ndarray:
    """Kaiser-window lowpass for decimating by ``os_factor``: cutoff at the output
    Nyquist, transition +-0.0465 fs_out, length 2 os K + 1 (linear phase)."""
    if os_factor == 1:
        return np.ones(1)
    width = 2 * 0.093 / os_factor          # transition 0.4535..0.5465 fs_out, in internal-Nyquist units
    beta = sps.kaiser_beta(atten_db)
    n_est = (atten_db - 7.95) / (2.285 * math.pi * width) + 1     # Kaiser's length estimate
    k = int(math.ceil((n_est - 1) / (2 * os_factor)))
    n = 2 * os_factor * k + 1
    return sps.firwin(n, 1.0 / os_factor, window=("kaiser", beta))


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
        full = sps.oaconvolve(b, self.h, mode="valid") if b.size > 4 * N else \
            np.convolve(b, self.h, mode="valid")
        y = full[::self.os]
        self.buf = b[y.size * self.os:]
        return y

    def flush(self) -> np.ndarray:
        if self.os == 1:
            return np.empty(0)
        return self.process(np.zeros(self.D + self.os))


class SosChain:
    """Cascade of second-order sections with state carried between blocks."""

    def __init__(self, sos: np.ndarray):
        self.sos = np.atleast_2d(sos)
        self.zi = np.zeros((self.sos.shape[0], 2))

    def process(self, x):
        y, self.zi = sps.sosfilt(self.sos, x, zi=self.zi)
        return y


class BodyFilter:
    """Tilt, then a direct path plus a parallel bank of band-pass resonators (BODY_MODES)."""

    def __init__(self, kind: str, fs: float):
        if kind not in BODY_MODES:
            raise ParameterError(f"body = {kind!r}; valid: none, {', '.join(BODY_MODES)}")
        spec = BODY_MODES[kind]
        f1, f2 = spec["tilt_hz"]
        w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
        bt, at = sps.bilinear([1.0 / w1, 1.0], [1.0 / w2, 1.0], fs=fs)
        self.tilt = (bt, at)
        self.direct = spec["direct"]
        self.bank = []
        for f, q, g in spec["modes"]:
            if f < 0.45 * fs:
                self.bank.append((g,) + tuple(sps.iirpeak(f, q, fs=fs)))
        h = self.response(np.array([1000.0]), fs, scaled=False)
        self.scale = 1.0 / abs(h[0])

    def response(self, freqs, fs, *, scaled=True):
        """Complex frequency response at ``freqs`` (Hz)."""
        _, ht = sps.freqz(*self.tilt, worN=freqs, fs=fs)
        h = np.full(freqs.shape, self.direct, dtype=complex)
        for g, b, a in self.bank:
            h = h + g * sps.freqz(b, a, worN=freqs, fs=fs)[1]
        return ht * h * (self.scale if scaled else 1.0)

    def process(self, x):
        """Filter a whole signal (starting from rest)."""
        xt = sps.lfilter(*self.tilt, x)
        y = self.direct * xt
        for g, b, a in self.bank:
            y = y + g * sps.lfilter(b, a, xt)
        return self.scale * y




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
    """:class:`BodyFilter` with its state carried between blocks (``lfilter`` with ``zi``),
    for several channels; the same output as ``BodyFilter.process`` on the whole signal."""

    def __init__(self, kind: str, fs: float, channels: int):
        self.f = BodyFilter(kind, fs)
        bt, at = self.f.tilt
        self.zt = np.zeros((channels, max(len(at), len(bt)) - 1))
        self.zb = [np.zeros((channels, max(len(a), len(b)) - 1)) for _, b, a in self.f.bank]

    def process(self, x: np.ndarray) -> np.ndarray:
        xt, self.zt = sps.lfilter(*self.f.tilt, x, axis=1, zi=self.zt)
        y = self.f.direct * xt
        for k, (g, b, a) in enumerate(self.f.bank):
            yk, self.zb[k] = sps.lfilter(b, a, xt, axis=1, zi=self.zb[k])
            y = y + g * yk
        return self.f.scale * y
