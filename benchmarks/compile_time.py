"""Where numba's compile time goes: compile the exact model's kernels into an empty cache
and print each kernel's exclusive compile time (its callees' compiles subtracted), from
numba's compile-event recorder.

    python benchmarks/compile_time.py [--top 10]

It takes as long as a fresh cache does (minutes): it sets NUMBA_CACHE_DIR to a new
temporary folder before numba is imported.
"""
import argparse
import collections
import os
import tempfile
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--top", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["NUMBA_CACHE_DIR"] = cache
        from numba.core import event
        from bowsynth.engine import simulate
        recorder = event.install_recorder("numba:compile")
        t0 = time.perf_counter()
        with recorder as rec:
            p = {"mu": 0.8, "v0": 0.1, "xi": 0.2, "beta": 0.01,
                 "friction": {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}}
            simulate("exact", p, 4.0, dt=0.02)
        total = time.perf_counter() - t0
    stack, excl = [], collections.Counter()
    for ts, ev in rec.buffer:
        name = ev.data["dispatcher"].py_func.__qualname__
        if ev.is_start:
            stack.append([name, ts, 0.0])
            continue
        name, start, children = stack.pop()
        excl[name] += ts - start - children
        if stack:
            stack[-1][2] += ts - start
    print(f"exact model, first call with an empty cache: {total:.1f} s")
    for name, sec in excl.most_common(args.top):
        print(f"  {sec:8.1f} s  {name}")


if __name__ == "__main__":
    main()
