"""How much non-harmonic energy the exact model's cell representation makes by itself.

Issue 11, item 3: at 1x the band-limited bridge force of the default note has -48 dB of
non-harmonic energy (``benchmarks/aliasing.py``), against -55 dB at 2x.  This script
takes the loop out and asks the static question: a periodic signal with sub-sample
corners, stored as cells and read back through the engine's own reconstruction
(``_kernels.recon_cell``: PPM with the Colella-Woodward limiter, Harten's sub-cell jump),
then band-limited exactly — how far from periodic is what comes out?

The signal is a pulse train of duty ``xi`` at the default note's f0 / fs (the velocity
wave of Helmholtz motion, to first order), each jump rounded by the Poisson kernel of
half-width ``a`` samples (the shape the |w| loss law of the modal damping gives a corner).
Two ways of making the cells:

* ``exact``: the exact cell means of the rounded signal (what an ideal line would hold);
* ``filtered``: the cell means of the sharp pulse train, filtered by the band-limited
  Poisson taps of half-width ``a`` (``_kernels.poisson_taps``: what a line's loss core does
  to a jump written at the bow).

The reconstruction is evaluated on a grid of 16 points per cell; its error against the
rounded signal is band-limited (Kaiser FIR, cutoff 0.42 fs as the engine's output) and
added to the band-limited signal (Fourier series), and the non-harmonic / harmonic energy
is measured as in ``aliasing.py``.  A periodic signal would give the window's floor
(about -93 dB).

Run: ``PYTHONPATH=. python benchmarks/cell_aliasing.py [a ...]`` (a in samples; about 20 s
per value).
"""
from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit
from scipy.signal import firwin, freqz

from aliasing import aliasing_db
from bowsynth import _kernels as K

FS = 48000.0
F0 = 219.73          # the default note's pitch at 48 kHz
XI = 0.1249          # its bow position: the pulse's duty
FINE = 16            # evaluation points per cell
SECONDS = 2.3


def rounded_step_integral(t, a):
    """An antiderivative of the step rounded by the Poisson kernel of half-width a (only its
    differences are used: cell means); at a = 0 the sharp step's, t_+."""
    if a == 0.0:
        return np.maximum(t, 0.0)
    return 0.5 * t + (t * np.arctan(t / a) - 0.5 * a * np.log(a * a + t * t)) / np.pi


def rounded_step(t, a):
    return (t >= 0.0).astype(float) if a == 0.0 else 0.5 + np.arctan(t / a) / np.pi


def jumps(n):
    """(time, sign) of the pulse train's jumps covering cells 0 .. n - 1 with margin."""
    period = FS / F0
    out = []
    for m in range(-60, int(n / period) + 60):
        out.append((m * period, 1.0))
        out.append((m * period + XI * period, -1.0))
    return out


N_CELLS = int(SECONDS * FS)


def truth_of(a):
    """The rounded pulse train at FINE points per cell."""
    k = np.arange(N_CELLS, dtype=float)
    fine_t = np.repeat(k, FINE) + np.tile((np.arange(FINE) + 0.5) / FINE, N_CELLS)
    truth = np.zeros(N_CELLS * FINE)
    for t0, s in jumps(N_CELLS):
        truth += s * rounded_step(fine_t - t0, a)
    return truth


def cells_of(a, filtered):
    """The cells: exact cell means of the rounded pulse train, or (``filtered``) the sharp
    train's cell means through the Poisson taps of half-width a."""
    k = np.arange(N_CELLS, dtype=float)
    cells = np.zeros(N_CELLS)
    a_cells = 0.0 if filtered else a
    for t0, s in jumps(N_CELLS):
        cells += s * (rounded_step_integral(k + 1 - t0, a_cells) - rounded_step_integral(k - t0, a_cells))
    if filtered and a > 0.0:
        m = int(math.ceil(6.0 * a))
        taps = np.zeros(2 * m + 1)
        K.poisson_taps(a, m, 2.0 * math.pi * F0 / FS, taps)
        cells = np.convolve(cells, taps, mode="same")
    return cells


@njit(cache=True)
def reconstruct(cells, fine):
    """The engine's reconstruction of every cell, at ``fine`` points per cell."""
    n = cells.size
    size = 1
    while size < n + 8:
        size *= 2
    buf = np.zeros((1, size))
    buf[0, :n] = cells
    out = np.zeros(n * fine)
    for i in range(2, n - 2):
        kind, p0, p1, p2, q0, q1, th = K.recon_cell(buf, 0, i, size - 1)
        for j in range(fine):
            u = (j + 0.5) / fine
            out[i * fine + j] = K.cell_value(kind, p0, p1, p2, q0, q1, th, u)
    return out


def band_limited_truth(a, h, n):
    """The rounded pulse train through the FIR h, sampled at the cell centres."""
    k = np.arange(1, int(0.5 * FS / F0) * FINE)
    w = 2.0 * np.pi * k * F0 / FS
    _, hk = freqz(h, worN=w / FINE)
    c = (np.sin(np.pi * k * XI) / (np.pi * k) * np.exp(-1j * np.pi * k * XI) * np.exp(-a * w) * np.abs(hk))
    keep = np.flatnonzero(np.abs(hk) > 1e-7)
    t = np.arange(n) + 0.5
    y = np.zeros(n)
    for j in range(0, keep.size, 64):
        s = keep[j:j + 64]
        y += 2.0 * np.real(np.exp(1j * np.outer(t, w[s])) @ c[s])
    return y


def main(avals):
    h = firwin(FINE * 64 + 1, 0.42 * 2 / FINE, window=("kaiser", 10.0))
    print(f"pulse train, duty {XI}, f0 {F0} Hz at {FS:.0f} Hz; non-harmonic / harmonic energy "
          f"(all, below 10 kHz) of the reconstruction, band-limited")
    for a in avals:
        row = [f"a = {a:5.2f} samples:"]
        truth = truth_of(a)
        yt = band_limited_truth(a, h, N_CELLS)
        for filtered in (False, True):
            if filtered and a == 0.0:
                continue
            err = reconstruct(cells_of(a, filtered), FINE) - truth
            err[:2 * FINE] = 0.0
            err[-2 * FINE:] = 0.0
            ye = np.convolve(err, h, mode="same")[FINE // 2::FINE]
            _, db = aliasing_db(yt + ye, FS, F0)
            row.append(f"{'filtered' if filtered else 'exact'} {db['all']:6.1f} ({db['<10k']:6.1f})")
        print("  ".join(row), flush=True)


if __name__ == "__main__":
    main([float(x) for x in sys.argv[1:]] or [0.0, 0.07, 0.14, 0.3, 0.5, 1.0, 2.0])
