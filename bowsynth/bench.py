"""Speed measurements: ns per sample and real-time factor of the engine's voices.

Benchmarks are not tests: this module only measures.  Every figure is taken
after a warm-up run (numba compilation and cache loading are excluded), as the
median of several repeats (with the fastest and slowest), and reported together with a baseline measured in the
same process: a plain STK-style bowed waveguide (two linear-interpolated delay
lines, a one-pole loss, a bow table looked up once per sample, no sub-sample
events), the algorithm of the anchors in DESIGN.md section 6.  The ratio to that
baseline is what carries over between machines.
"""
from __future__ import annotations

import json
import math
import time

import numpy as np
from numba import njit

from ._jit import CACHE
from .engine import CONTROL_ROWS, Voice, VoiceBank
from .errors import ParameterError
from .validate import integer, number

FS = 48000.0
F0 = 220.0
DEFAULT = {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01,
           "friction": {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}}


@njit(cache=CACHE)
def stk_like_bowed(n, delay_bridge, delay_nut, v_bow, slope, out):
    """Baseline: the STK/Csound bowed waveguide (Smith's bow table, one-pole loss), n samples."""
    size = 4096
    mask = size - 1
    bl = np.zeros(size)
    nl = np.zeros(size)
    lp = 0.0
    w = 0
    for i in range(n):
        p = w - delay_bridge
        k = int(math.floor(p))
        f = p - k
        from_bridge = -((1.0 - f) * bl[k & mask] + f * bl[(k + 1) & mask])
        p = w - delay_nut
        k = int(math.floor(p))
        f = p - k
        nut = -((1.0 - f) * nl[k & mask] + f * nl[(k + 1) & mask])
        lp = 0.8 * (-from_bridge) + 0.2 * lp          # bridge reflection filter
        dv = v_bow - (lp + nut)
        tab = (abs(dv * slope) + 0.75) ** -4.0
        tab = min(max(tab, 0.01), 0.98)
        f_bow = dv * tab
        bl[w & mask] = nut + f_bow
        nl[w & mask] = -lp + f_bow
        out[i] = lp
        w += 1
    return w


def _timed(fn, repeats: int, n: int) -> dict:
    """ns per sample of ``fn`` (n samples a run) over ``repeats`` runs: the median, with
    the fastest and the slowest run, and the real-time factor of the median at FS."""
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) / n * 1e9)
    ns = float(np.median(ts))
    return {"ns_per_sample": ns, "ns_min": float(min(ts)), "ns_max": float(max(ts)),
            "realtime_factor": 1e9 / (ns * FS), "repeats": repeats}


def bench_voice(model: str, *, seconds: float = 2.0, repeats: int = 3, params=None,
                **voice_kw) -> dict:
    """ns per sample and real-time factor of one voice at 48 kHz (220 Hz note)."""
    dt = 2.0 * F0 / FS
    n = int(seconds * FS)
    voice = Voice(model, params or DEFAULT, dt=dt, **voice_kw)
    voice.process(4096)                      # compile / load the cache, leave the transient
    state = voice.get_state()
    ctrl = voice.constant_controls(n)

    def run():
        voice.set_state(state)
        voice.process(n, ctrl)

    return _timed(run, repeats, n)


def bench_release_tail(*, seconds: float = 2.0, repeats: int = 3, decay_s: float = 60.0) -> dict:
    """ns per sample of a string ringing freely ``decay_s`` after the bow lifted (its
    waves far below any audible level, where subnormal numbers would slow a careless
    kernel), with the bowed note's figure beside it (``ratio_to_bowed``)."""
    dt = 2.0 * F0 / FS
    n = int(seconds * FS)
    voice = Voice("exact", DEFAULT, dt=dt)
    voice.process(int(0.5 * FS))
    bowed_state = voice.get_state()
    ctrl = voice.constant_controls(n)
    free = ctrl.copy()
    free[CONTROL_ROWS["mu"]] = 0.0
    second = voice.constant_controls(int(FS))
    second[CONTROL_ROWS["mu"]] = 0.0
    for _ in range(int(decay_s)):                 # the decay, one second a block
        voice.process(int(FS), second)
    tail_state = voice.get_state()

    def run_tail():
        voice.set_state(tail_state)
        voice.process(n, free)

    def run_bowed():
        voice.set_state(bowed_state)
        voice.process(n, ctrl)
    r = _timed(run_tail, repeats, n)
    r["ratio_to_bowed"] = r["ns_per_sample"] / _timed(run_bowed, repeats, n)["ns_per_sample"]
    r["decayed_s"] = decay_s
    return r


def bench_baseline(*, seconds: float = 2.0, repeats: int = 3) -> dict:
    n = int(seconds * FS)
    out = np.zeros(max(n, 256))                # the warm-up writes 256 samples
    period = FS / F0
    stk_like_bowed(256, 0.2 * period / 2, 0.8 * period / 2, 0.1, 3.0, out)

    def run():
        stk_like_bowed(n, 0.2 * period / 2, 0.8 * period / 2, 0.1, 3.0, out)

    return _timed(run, repeats, n)


#: valid --seconds (48 samples .. 10 minutes) and --repeats
SECONDS_RANGE = (1e-3, 600.0)
REPEATS_RANGE = (1, 100)


def check_args(seconds, repeats) -> None:
    """ParameterError unless seconds and repeats are in SECONDS_RANGE and REPEATS_RANGE."""
    number(seconds, "bench: --seconds", *SECONDS_RANGE, what="audio seconds per run")
    integer(repeats, "bench: --repeats", *REPEATS_RANGE)


BLOCK = 256


def bench_voices(nvoices: int, *, scenario: str = "steady", seconds: float = 1.0, bank: bool = True,
                 params=None, repeats: int = 1) -> dict:
    """Many voices of the default model at 48 kHz in 256-sample blocks, timed per block.

    ``scenario``: ``"steady"`` (notes already sounding: each voice is warmed up
    for 0.2 s first), ``"vibrato"`` (steady, plus a 20-cent 5.5 Hz vibrato on
    every voice, all in phase: their loss refits fall in the same blocks) or
    ``"onset"`` (all voices start from rest in the first block).  The voices
    play different notes (a chromatic spread of two octaves from 110 Hz).
    ``bank``: one kernel call per block (:class:`VoiceBank`, with its fit
    tables and refit budget) or one :class:`Voice` call per voice per block.  Returns ns per voice-sample, the
    real-time factor of the whole set and the median, 99th-percentile and worst
    block time as a fraction of the block's duration.  ``repeats``: the run is repeated from the same
    state and the median of each figure kept, with the worst block's range.
    """
    p = dict(params or DEFAULT)
    f0s = 110.0 * 2.0 ** (np.arange(nvoices) % 24 / 12.0)
    dts = 2.0 * f0s / FS
    max_delay = 2.0 / (2.0 * 100.0 / FS) + 8.0
    n_blocks = max(1, int(round(seconds * FS / BLOCK)))
    tb = np.arange(BLOCK)
    if bank:
        vb = VoiceBank([p] * nvoices, dt=list(dts), max_delay=max_delay)
        base = vb.constant_controls(BLOCK)
    else:
        vs = [Voice("exact", p, dt=float(d), max_delay=max_delay) for d in dts]
        base = np.stack([v.constant_controls(BLOCK) for v in vs])

    def run_block(ctrl):
        if bank:
            vb.process(BLOCK, ctrl)
        else:
            for v, c in zip(vs, ctrl):
                v.process(BLOCK, c)

    warm = 0 if scenario == "onset" else int(0.2 * FS / BLOCK)
    for _ in range(warm):
        run_block(base)
    voices = vb.voices if bank else vs
    start = [v.get_state() for v in voices]
    dur = BLOCK / FS
    runs = []
    for _ in range(max(1, int(repeats))):
        for v, st in zip(voices, start):
            v.set_state(st)
        times = np.empty(n_blocks)
        ctrl = base.copy()
        for b in range(n_blocks):
            if scenario == "vibrato":
                ph = 2.0 * math.pi * 5.5 * (b * BLOCK + tb) / FS
                ctrl[:, 3, :] = dts[:, None] * 2.0 ** (20.0 * np.sin(ph)[None, :] / 1200.0)
            t0 = time.perf_counter()
            run_block(ctrl)
            times[b] = time.perf_counter() - t0
        runs.append((times.sum() / (n_blocks * BLOCK * nvoices) * 1e9, n_blocks * dur / times.sum(),
                     float(np.median(times) / dur), float(times.max() / dur),
                     float(np.percentile(times, 99) / dur)))
    ns, rt, med, worst, p99 = (float(np.median([r[k] for r in runs])) for k in range(5))
    return {"voices": nvoices, "scenario": scenario, "one_kernel_call": bank, "repeats": len(runs),
            "ns_per_sample": ns, "realtime_factor": rt, "median_block_fraction": med,
            "p99_block_fraction": p99, "worst_block_fraction": worst,
            "worst_block_fraction_min": min(r[3] for r in runs),
            "worst_block_fraction_max": max(r[3] for r in runs)}


def run_all(seconds: float = 2.0, repeats: int = 3) -> dict:
    """Every configuration of the engine issue's benchmark, with the in-process baseline."""
    res = {"fs": FS, "f0": F0, "voices": 1,
           "baseline_stk_like_waveguide": bench_baseline(seconds=seconds, repeats=repeats)}
    base = res["baseline_stk_like_waveguide"]["ns_per_sample"]
    configs = {
        "exact": dict(model="exact"),
        "exact_bandlimited": dict(model="exact", bandlimit=True),
        "exact_no_bridge_output": dict(model="exact", bridge_output=False),
        "exact_kirchhoff_carrier": dict(model="exact", params=dict(DEFAULT, Gamma=1.0)),
        "rom": dict(model="rom"),
        "rom_no_harmonics": dict(model="rom", harmonics=0),
    }
    for name, kw in configs.items():
        kw = dict(kw)
        model = kw.pop("model")
        r = bench_voice(model, seconds=seconds, repeats=repeats, **kw)
        r["ratio_to_baseline"] = r["ns_per_sample"] / base
        res[name] = r
    for nv in (16, 64):
        for scenario in ("steady", "vibrato", "onset"):
            r = bench_voices(nv, scenario=scenario, seconds=min(seconds, 1.0), repeats=repeats)
            r["ratio_to_baseline"] = r["ns_per_sample"] / base
            res[f"exact_{nv}_voices" + ("" if scenario == "steady" else "_" + scenario)] = r
    r = bench_release_tail(seconds=seconds, repeats=repeats)
    r["ratio_to_baseline"] = r["ns_per_sample"] / base
    res["exact_release_tail"] = r
    return res


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m bowsynth.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="audio seconds per run (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=3, help="median of N runs (default %(default)s)")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args(argv)
    try:
        check_args(a.seconds, a.repeats)
    except ParameterError as e:
        ap.error(str(e))
    res = run_all(a.seconds, a.repeats)
    if a.json:
        print(json.dumps(res))
        return 0
    print(f"{FS/1000:g} kHz, {F0:g} Hz note, median of {a.repeats} runs of {a.seconds:g} s "
          f"[fastest, slowest]; many voices: 256-sample blocks")
    for k, v in res.items():
        if isinstance(v, dict):
            extra = f"  x{v['ratio_to_baseline']:.1f} baseline" if "ratio_to_baseline" in v else ""
            if "ns_min" in v:
                extra = f" [{v['ns_min']:.0f}, {v['ns_max']:.0f}]" + extra
            if "ratio_to_bowed" in v:
                extra += f"  {v['ratio_to_bowed']:.2f} x the bowed note"
            if "worst_block_fraction" in v:
                extra += (f"  block median {100 * v['median_block_fraction']:.0f} %"
                          f" p99 {100 * v['p99_block_fraction']:.0f} %"
                          f" worst {100 * v['worst_block_fraction']:.0f} %"
                          f" [{100 * v['worst_block_fraction_min']:.0f}, {100 * v['worst_block_fraction_max']:.0f}]")
            print(f"  {k:30s} {v['ns_per_sample']:8.1f} ns/sample  {v['realtime_factor']:8.1f}x real time{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
