"""``bowsynth warmup``: compile every numba kernel once and store it in numba's cache.

The first use of each kernel otherwise compiles it on the spot (the exact model's
per-sample kernel alone takes about a minute).  Each step below runs the smallest
call that reaches a family of kernels, in the dtypes the program uses.
"""
from __future__ import annotations

import time


def _steps():
    import numpy as np

    def engine():
        from .engine import Voice, VoiceBank, simulate
        vw = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
        for law in ("coulomb", vw, {"law": "exponential", "ratio": 0.5, "vc": 0.05}):
            p = {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01, "friction": law}
            simulate("exact", p, 4.0, dt=0.02)
            simulate("exact", dict(p, Gamma=1.0), 4.0, dt=0.02)
            simulate("rom", p, 1.0, dt=0.02)
        bank = VoiceBank([{"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01, "friction": vw}] * 2, dt=0.02,
                         model=["exact", "rom"])
        bank.process(16, bank.constant_controls(16))
        Voice("exact", {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01, "friction": vw}, dt=0.02,
              bridge_output=False).process(16)

    def render():
        from .audio import render_full
        render_full("default", 0.05)
        render_full("default", 0.05, model="rom")

    def midi():
        import mido
        from .stream import MidiStream
        s = MidiStream(48000, oversample=2)
        s.process(256, [(0, mido.Message("note_on", note=57, velocity=80))])

    def dsp():
        from .dsp import SosChain, butter2_highpass
        SosChain(butter2_highpass(10.0, 48000.0)).process(np.zeros(8))

    def reference():
        from .reference import modal_string, waveguide_exact
        vw = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
        for gamma in (0.0, 1.0):                     # linear and Kirchhoff-Carrier kernels
            modal_string(0.8, 0.1, 0.2, beta=0.01, Gamma=gamma, friction=vw, n_modes=8, dt=1e-2,
                         duration=0.1)
        waveguide_exact(0.8, 0.1, 0.2, duration=1.0)

    def bench():
        from .bench import bench_baseline
        bench_baseline(seconds=0.01, repeats=1)

    return [("engine (exact, rom, voice bank)", engine), ("render path", render), ("midi stream", midi),
            ("filters", dsp), ("reference solvers", reference), ("benchmark baseline", bench)]


def warmup(report=None) -> dict:
    """Run every step; ``report(name, seconds)`` after each.  Returns {step: seconds}."""
    times = {}
    for name, fn in _steps():
        t = time.perf_counter()
        fn()
        times[name] = time.perf_counter() - t
        if report is not None:
            report(name, times[name])
    return times


def add_parser(sub):
    w = sub.add_parser("warmup", help="compile and cache every kernel (first run: minutes)",
                       allow_abbrev=False,
                       description="Compile every numba kernel of bowsynth and store it in numba's "
                       "cache, so that later runs start at once.  Takes a few minutes the first "
                       "time, about a second when the cache is warm.")
    w.set_defaults(func=cmd_warmup)
    return w


def cmd_warmup(args) -> int:
    import sys
    t0 = time.perf_counter()

    def report(name, s):
        print(f"  {name:34s} {s:7.1f} s", file=sys.stderr)
    warmup(report)
    print(f"bowsynth: kernels compiled and cached in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
