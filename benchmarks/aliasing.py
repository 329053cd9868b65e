"""Aliased energy of a high bowed note, with and without the anti-aliasing treatment.

A violin A string stopped two octaves up (A6, nominal 1760 Hz) rendered at
44.1 kHz in steady Helmholtz motion.  The exact model needs each delay line
to hold >= 5 samples, so at 1760 Hz it cannot run at 44.1 kHz itself unless
the bow is near the middle; the engine runs at 44.1 kHz x os and

* "naive":  every os-th sample is kept (no filter: what running at a rate
  just high enough for the delays and dropping samples would give),
* "fir":    bowsynth's decimation (Kaiser FIR, 100 dB, transition
  0.4535..0.5465 fs) of the engine's point values (the render before issue 11),
* "blep":   the engine's band-limited bridge force (BLEP/BLAMP at every jump and kink
  of the bridge line, ``Voice(bandlimit=True)``), then the same FIR when os > 1: the
  default path of ``bowsynth render`` (at os = 1 for A3: no oversampling).

Measure: over a 1 s steady segment, a 4-term Blackman-Harris window, the
power within +-8 bins (1 Hz bins) of each harmonic k f0 below Nyquist
(f0 measured from the spectrum) is "harmonic"; everything else above f0/2
is "non-harmonic" (aliases of harmonics above Nyquist land between the
harmonics because fs/f0 is not an integer).  The ratio in dB, over the whole
band and below 10 kHz, is printed as a table.

Run: ``python benchmarks/aliasing.py [fs]`` (about a minute; fs defaults to 44100).
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.signal.windows import blackmanharris

from bowsynth.audio import render_full
from bowsynth.presets import load_preset

def note(fs: int, preset: str, os_factor: int, controls: dict, antialias: bool, duration: float = 2.5,
         bandlimit: bool = False):
    r = render_full(preset, duration, fs=fs, oversample=os_factor, body="none", highpass=0.0,
                    normalize=None, gain=0.0, controls=controls, antialias=antialias,
                    bandlimit=bandlimit, release=0.0)
    return r.samples


def aliasing_db(y: np.ndarray, fs: float, f_nominal: float, t0: float = 1.2, t1: float = 2.2):
    x = y[int(t0 * fs):int(t1 * fs)]
    x = x - x.mean()
    w = blackmanharris(x.size)
    P = np.abs(np.fft.rfft(x * w)) ** 2
    f = np.fft.rfftfreq(x.size, 1.0 / fs)
    # f0 from the fundamental's peak (parabolic interpolation on the log spectrum)
    m = (f > 0.9 * f_nominal) & (f < 1.1 * f_nominal)
    i = np.flatnonzero(m)[np.argmax(P[m])]
    a, b, c = np.log(P[i - 1:i + 2])
    f0 = f[i] + 0.5 * (a - c) / (a - 2 * b + c) * (f[1] - f[0])
    df = f[1] - f[0]
    harm = np.zeros(f.size, bool)
    k = 1
    while k * f0 < fs / 2:
        harm |= np.abs(f - k * f0) <= 8 * df
        k += 1
    band = f > f0 / 2
    out = {}
    for name, lim in (("all", fs / 2), ("<10k", 10000.0)):
        bb = band & (f < lim)
        out[name] = 10 * np.log10(P[bb & ~harm].sum() / P[bb & harm].sum())
    return f0, out


CASES = [
    # (label, preset, f_nominal, controls, oversampling factors)
    ("A6 1760 Hz, xi 0.125", "violin_a", 1760.0, {"pitch": 24.0, "position": 0.125, "force": 0.6}, (4, 8, 16)),
    ("A6 1760 Hz, xi 0.3", "violin_a", 1760.0, {"pitch": 24.0, "position": 0.3, "force": 0.6}, (2, 4, 8)),
    ("A3 220 Hz (default)", "default", 220.0, {}, (1, 2, 4)),
]


def main(fs: int = 44100):
    rows = []
    for label, preset, fn, ctl, factors in CASES:
        pre = load_preset(preset)
        ctl = dict(ctl)
        if "force" in ctl:
            ctl["force"] = ctl["force"] * pre.bow_force
        for os_f in factors:
            f0, a_naive = aliasing_db(note(fs, preset, os_f, ctl, False), fs, fn)
            _, a_fir = aliasing_db(note(fs, preset, os_f, ctl, True), fs, fn)
            _, a_blep = aliasing_db(note(fs, preset, os_f, ctl, True, bandlimit=True), fs, fn)
            rows.append((label, os_f, f0, a_naive, a_fir, a_blep))
            print(f"{label:22s} os={os_f:2d} f0={f0:8.2f} Hz  drop samples: {a_naive['all']:6.1f} dB "
                  f"(<10k {a_naive['<10k']:6.1f})   FIR: {a_fir['all']:6.1f} dB "
                  f"(<10k {a_fir['<10k']:6.1f})   BLEP: {a_blep['all']:6.1f} dB "
                  f"(<10k {a_blep['<10k']:6.1f})", flush=True)
    return rows


if __name__ == "__main__":
    sys.exit(0 if main(int(sys.argv[1]) if len(sys.argv) > 1 else 44100) else 1)
