"""Many voices of the default instrument in one VoiceBank: block times against the block's duration.

16 and 64 voices (a chromatic spread of two octaves from 110 Hz, the bench's default
model), 48 kHz, 256-sample blocks, three scenarios: ``steady`` (notes sounding for
0.2 s before the timing starts), ``vibrato`` (steady, then a 20-cent 5.5 Hz vibrato on
every voice, all in phase so that their filter changes fall in the same blocks) and
``onset`` (all voices start from rest in the first block).  Each run times every
block of ``--seconds``; the figures are the median over ``--repeats`` runs (each from
the same state, fit tables included) of the run's median, 99th percentile and worst
block, as a percentage of the block's duration (5.33 ms), with the fastest and
slowest run's worst block, the fresh loss fits per run and the in-process STK-style
baseline (ns per sample) beside them; the same figures in the thread's CPU time
(``time.thread_time``: without the time the shared machine's other load took the
core).  ``--before``: the same runs also without the
fit table and the refit budget (every refit at once, as before the table existed).

``--mixed``: the same banks with every other voice a ``rom`` voice (same parameters,
its default substeps and harmonic modes; half the voices exact, half rom, both models
over the whole pitch spread; the steady and vibrato runs warm up for 0.5 s, long enough
for the rom's first slip at 110 Hz), and the cost of a rom voice in a bank against a
lone ``Voice("rom")``: a bank of 1 and of 32 rom voices against 1 and 32 lone voices
advanced one ``Voice.process`` call each per block (same controls, same process,
interleaved runs), steady and with vibrato, and 32 without harmonic modes
(``harmonics=0``); ns per voice-sample and their ratio.

    NUMBA_NUM_THREADS=1 PYTHONPATH=$PWD python3 benchmarks/many_voices.py [--before] [--mixed] [--json]

Benchmarks are not tests: nothing here asserts a time.
"""
import argparse
import json
import math
import time

import numpy as np

from bowsynth import _kernels as K
from bowsynth.bench import BLOCK, DEFAULT, FS, bench_baseline
from bowsynth.engine import Voice, VoiceBank

NO_TABLE = dict(fit_slots=0, prefit=(), refits=None)


def fresh_fits(bank) -> int:
    """Fresh fits stored in the replaceable slots so far (a lower bound once they wrap)."""
    nf = int(bank.xi[0, K.XI_FFIX])
    return int(np.count_nonzero(bank.fkey[:, nf:, 2]))


def run(nv: int, scenario: str, seconds: float, repeats: int, table: bool, mixed: bool = False) -> dict:
    f0s = 110.0 * 2.0 ** (np.arange(nv) % 24 / 12.0)
    dts = 2.0 * f0s / FS
    models = ["exact", "rom"] * (nv // 2) + ["exact"] * (nv % 2) if mixed else "exact"
    bank = VoiceBank([DEFAULT] * nv, dt=list(dts), model=models,
                     max_delay=2.0 / (2.0 * 100.0 / FS) + 8.0, **({} if table else NO_TABLE))
    base = bank.constant_controls(BLOCK)
    if scenario != "onset":
        for _ in range(int((0.5 if mixed else 0.2) * FS / BLOCK)):
            bank.process(BLOCK, base)
    start = [v.get_state() for v in bank.voices]
    sched = bank.sched.copy()
    n_blocks = max(1, int(round(seconds * FS / BLOCK)))
    tb = np.arange(BLOCK)
    dur = BLOCK / FS
    runs = []
    for _ in range(repeats):
        for v, st in zip(bank.voices, start):
            v.set_state(st)
        bank.sched[:] = sched
        fits0 = fresh_fits(bank)
        ctrl = base.copy()
        t = np.empty(n_blocks)
        c = np.empty(n_blocks)
        for b in range(n_blocks):
            if scenario == "vibrato":
                ph = 2.0 * math.pi * 5.5 * (b * BLOCK + tb) / FS
                ctrl[:, K.C_DT, :] = dts[:, None] * 2.0 ** (20.0 * np.sin(ph)[None, :] / 1200.0)
            t0 = time.perf_counter()
            c0 = time.thread_time()
            bank.process(BLOCK, ctrl)
            c[b] = time.thread_time() - c0
            t[b] = time.perf_counter() - t0
        t /= dur
        c /= dur
        runs.append(dict(median=float(np.median(t)), p99=float(np.percentile(t, 99)),
                         worst=float(t.max()), ns=float(t.mean() * dur / (BLOCK * nv) * 1e9),
                         fits=fresh_fits(bank) - fits0, cpu_median=float(np.median(c)),
                         cpu_p99=float(np.percentile(c, 99)), cpu_worst=float(c.max())))
    med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    med["worst_min"] = min(r["worst"] for r in runs)
    med["worst_max"] = max(r["worst"] for r in runs)
    return med


def _vibrato(ctrl, dts, b, tb):
    ph = 2.0 * math.pi * 5.5 * (b * BLOCK + tb) / FS
    ctrl[:, K.C_DT, :] = dts[:, None] * 2.0 ** (20.0 * np.sin(ph)[None, :] / 1200.0)


def rom_cost(nv: int, scenario: str, seconds: float, repeats: int, harmonics=None) -> dict:
    """ns per voice-sample of nv rom voices in one bank and as nv lone Voices (one
    ``Voice.process`` call each per block), runs interleaved, each from the same state."""
    f0s = 110.0 * 2.0 ** (np.arange(nv) % 24 / 12.0)
    dts = 2.0 * f0s / FS
    bank = VoiceBank([DEFAULT] * nv, dt=list(dts), model="rom", harmonics=harmonics)
    lone = [Voice("rom", DEFAULT, dt=float(d), harmonics=harmonics) for d in dts]
    base = bank.constant_controls(BLOCK)
    for _ in range(int(0.5 * FS / BLOCK)):
        bank.process(BLOCK, base)
    start = [v.get_state() for v in bank.voices]
    n_blocks = max(1, int(round(seconds * FS / BLOCK)))
    tb = np.arange(BLOCK)
    res = {"bank": [], "lone": []}
    for _ in range(repeats):
        for kind in ("bank", "lone"):
            voices = bank.voices if kind == "bank" else lone
            for v, st in zip(voices, start):
                v.set_state(st)
            ctrl = base.copy()
            total = 0.0
            for b in range(n_blocks):
                if scenario == "vibrato":
                    _vibrato(ctrl, dts, b, tb)
                if kind == "bank":
                    t0 = time.perf_counter()
                    bank.process(BLOCK, ctrl)
                    total += time.perf_counter() - t0
                else:
                    t0 = time.perf_counter()
                    for v, c in zip(lone, ctrl):
                        v.process(BLOCK, c)
                    total += time.perf_counter() - t0
            res[kind].append(total / (n_blocks * BLOCK * nv) * 1e9)
    out = {k: float(np.median(v)) for k, v in res.items()}
    out["ratio"] = out["bank"] / out["lone"]
    out["block_pct_bank"] = out["bank"] * nv * BLOCK * 1e-9 / (BLOCK / FS)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--voices", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--before", action="store_true", help="also without the fit table and budget")
    ap.add_argument("--mixed", action="store_true", help="also banks of half exact, half rom voices")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    base = bench_baseline(seconds=2.0, repeats=5)["ns_per_sample"]
    res = {"fs": FS, "block": BLOCK, "baseline_ns_per_sample": base, "runs": []}
    if not a.json:
        print(f"baseline (STK-style waveguide, one voice): {base:.1f} ns/sample; "
              f"block {BLOCK} samples = {1e3 * BLOCK / FS:.2f} ms; median of {a.repeats} runs "
              f"of {a.seconds:g} s")
    for nv in a.voices:
        for scenario in ("steady", "vibrato", "onset"):
            for table, mixed in [(t, m) for m in ((False, True) if a.mixed else (False,))
                                 for t in ((False, True) if a.before else (True,))]:
                r = run(nv, scenario, a.seconds, a.repeats, table, mixed)
                r.update(voices=nv, scenario=scenario, table=table, mixed=mixed,
                         ratio_to_baseline=r["ns"] / base)
                res["runs"].append(r)
                if not a.json:
                    print(f"{nv:3d} voices {'mixed ' if mixed else 'exact '}{scenario:8s} "
                          f"{'table ' if table else 'before'}: block median "
                          f"{100 * r['median']:4.0f} %  p99 {100 * r['p99']:4.0f} %  worst "
                          f"{100 * r['worst']:4.0f} % [{100 * r['worst_min']:.0f}, "
                          f"{100 * r['worst_max']:.0f}]  {r['ns']:5.0f} ns/voice-sample "
                          f"(x{r['ratio_to_baseline']:.1f} baseline)  fresh fits {r['fits']:.0f}  |  "
                          f"thread CPU: median {100 * r['cpu_median']:.0f} % p99 {100 * r['cpu_p99']:.0f} % "
                          f"worst {100 * r['cpu_worst']:.0f} %", flush=True)
    if a.mixed:
        res["rom_cost"] = []
        for nv, harm in ((1, None), (32, None), (32, 0)):
            for scenario in ("steady", "vibrato"):
                r = rom_cost(nv, scenario, a.seconds, a.repeats, harm)
                r.update(voices=nv, scenario=scenario, harmonics=harm)
                res["rom_cost"].append(r)
                if not a.json:
                    print(f"rom, {nv:2d} voices{' harmonics=0' if harm == 0 else ''} {scenario:8s}: "
                          f"bank {r['bank']:6.0f} ns/voice-sample, "
                          f"lone Voices {r['lone']:6.0f} ns/voice-sample, bank / lone {r['ratio']:.3f} "
                          f"(bank: {100 * r['block_pct_bank']:.0f} % of the block)", flush=True)
    if a.json:
        print(json.dumps(res))


if __name__ == "__main__":
    main()
