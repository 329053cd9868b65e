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

    NUMBA_NUM_THREADS=1 PYTHONPATH=$PWD python3 benchmarks/many_voices.py [--before] [--json]

Benchmarks are not tests: nothing here asserts a time.
"""
import argparse
import json
import math
import time

import numpy as np

from bowsynth import _kernels as K
from bowsynth.bench import BLOCK, DEFAULT, FS, bench_baseline
from bowsynth.engine import VoiceBank

NO_TABLE = dict(fit_slots=0, prefit=(), refits=None)


def fresh_fits(bank) -> int:
    """Fresh fits stored in the replaceable slots so far (a lower bound once they wrap)."""
    nf = int(bank.xi[0, K.XI_FFIX])
    return int(np.count_nonzero(bank.fkey[:, nf:, 2]))


def run(nv: int, scenario: str, seconds: float, repeats: int, table: bool) -> dict:
    f0s = 110.0 * 2.0 ** (np.arange(nv) % 24 / 12.0)
    dts = 2.0 * f0s / FS
    bank = VoiceBank([DEFAULT] * nv, dt=list(dts), max_delay=2.0 / (2.0 * 100.0 / FS) + 8.0,
                     **({} if table else NO_TABLE))
    base = bank.constant_controls(BLOCK)
    if scenario != "onset":
        for _ in range(int(0.2 * FS / BLOCK)):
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--voices", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--before", action="store_true", help="also without the fit table and budget")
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
            for table in ((False, True) if a.before else (True,)):
                r = run(nv, scenario, a.seconds, a.repeats, table)
                r.update(voices=nv, scenario=scenario, table=table, ratio_to_baseline=r["ns"] / base)
                res["runs"].append(r)
                if not a.json:
                    print(f"{nv:3d} voices {scenario:8s} {'table ' if table else 'before'}: block median "
                          f"{100 * r['median']:4.0f} %  p99 {100 * r['p99']:4.0f} %  worst "
                          f"{100 * r['worst']:4.0f} % [{100 * r['worst_min']:.0f}, "
                          f"{100 * r['worst_max']:.0f}]  {r['ns']:5.0f} ns/voice-sample "
                          f"(x{r['ratio_to_baseline']:.1f} baseline)  fresh fits {r['fits']:.0f}  |  "
                          f"thread CPU: median {100 * r['cpu_median']:.0f} % p99 {100 * r['cpu_p99']:.0f} % "
                          f"worst {100 * r['cpu_worst']:.0f} %", flush=True)
    if a.json:
        print(json.dumps(res))


if __name__ == "__main__":
    main()
