"""Decay rate of each harmonic in the exact model's loss filters against the modal damping.

The string's modes decay at beta k pi (eq. StringPDEDamp); a round trip of the delay model
applies the two lines' FIR loss filters.  Prints, per harmonic k, the ratio of the delay
model's decay rate to the modal one (1 = exact), at 48 kHz and at 4x that rate (the kernel
is defined in time, so the rates must not depend on the step).
Usage: PYTHONPATH=. python benchmarks/loss_filter.py [--grid]

``--grid``: over the bow positions and dampings of issue 11 (xi 0.08 .. 0.4, beta 0.003 ..
0.1; 220 Hz at 48 kHz), the largest |ratio - 1| over the harmonics k <= 10 and k <= 30, the
worst k, and each line's largest gain over frequency (<= 1: passive).
"""
import sys
import math

import numpy as np

from bowsynth import _kernels as K
from bowsynth.engine import Voice


def fitted_lines(beta, xi, dt):
    """The exact model's two loss filters for these controls: (taps, xi_) of a Voice after
    its first sample (the filters are fitted there)."""
    v = Voice("exact", dict(mu=0.8, v0=0.1, xi=xi, beta=beta,
                            friction={"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}), dt=dt)
    v.process(1)
    return v.taps, v.xi


def line_gain(taps, xi_, q, th):
    return K.line_gain(taps, q, xi_[K.XI_MB + q], xi_[K.XI_NBOXB + q], th)


def ratios(beta, xi=0.2, f0=220.0, fs=48000.0, ks=(1, 2, 3, 5, 10, 30, 90), lines=None):
    """Decay-rate ratio per harmonic k; ``lines``: the fitted (taps, xi_) if already at hand."""
    om = math.sqrt(1 - beta ** 2)
    dt = 2 * f0 / fs
    taps, xi_ = fitted_lines(beta, xi, dt) if lines is None else lines
    out = []
    for k in ks:
        th = k * math.pi * om * dt
        H = line_gain(taps, xi_, 0, th) * line_gain(taps, xi_, 1, th)
        out.append((-math.log(abs(H))) / (2 * beta * k * math.pi))
    return ks, out


def grid(f0=220.0, fs=48000.0):
    dt = 2 * f0 / fs
    print("beta   xi    max|ratio-1| k<=10  k<=30  worst k  max gain bridge, nut line")
    for beta in (0.003, 0.01, 0.03, 0.1):
        for xi in (0.08, 0.13, 0.2, 0.3, 0.4):
            taps, xi_ = fitted_lines(beta, xi, dt)
            ks, r = ratios(beta, xi, f0, fs, ks=range(1, 31), lines=(taps, xi_))
            e = np.abs(np.array(r) - 1.0)
            g = [max(abs(line_gain(taps, xi_, q, th)) for th in np.linspace(0.0, math.pi, 4000))
                 for q in (0, 1)]
            print(f"{beta:<6g} {xi:<5g} {e[:10].max():17.3f} {e.max():6.3f} {int(np.argmax(e)) + 1:8d}"
                  f"  {g[0]:.6f} {g[1]:.6f}")


if __name__ == "__main__":
    if "--grid" in sys.argv[1:]:
        grid()
        sys.exit(0)
    for fs in (48000.0, 192000.0):
        for beta in (0.0005, 0.01, 0.1):
            ks, r = ratios(beta, fs=fs)
            print(f"fs={fs:<8g} beta={beta:<7g}" + "  ".join(f"k{k}:{x:.2f}" for k, x in zip(ks, r)))
