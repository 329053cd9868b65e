"""Start-up of ``bowsynth render --duration 3`` against the floor of any numba program.

Issue 10 asks for the warm wall time of a 3 s render (target 0.8 s).  The wall time of a
short render is mostly start-up, and most of that is numba's own: ``import numba`` (which
imports scipy.linalg for its BLAS probe) and, at the first call of any cached kernel, the
loading of numba's typing and lowering registries.  So this script measures, as subprocess
wall times in the same run (median of --repeats, min and max beside it):

* ``python``: the interpreter alone;
* ``numpy``, ``numba``: ``import numpy``, ``import numba``;
* ``numba_floor``: a one-line ``@njit(cache=True)`` function loaded from its cache and called
  once: the least any program built on numba's cache pays;
* ``presets``: ``bowsynth presets`` (the command line without the engine);
* ``render_warm``: ``bowsynth render --duration 3`` with a populated kernel cache;
* with ``--cold``: ``render_cold``, the same with an empty cache (every kernel compiled).

The ratio ``render_warm / numba_floor`` is what bowsynth itself adds.

    PYTHONPATH=. python3 benchmarks/startup.py [--repeats 5] [--cold] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TINY = "from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x + 1.0\n"


def wall(argv, env, cwd) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {r.stderr.strip()}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cold", action="store_true", help="also a render from an empty kernel cache")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "tiny_numba.py").write_text(TINY)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), tmp]))
        env.setdefault("NUMBA_CACHE_DIR", str(Path(tmp, "cache")))
        out = str(Path(tmp, "note.wav"))
        cases = {
            "python": [py, "-c", "pass"],
            "numpy": [py, "-c", "import numpy"],
            "numba": [py, "-c", "import numba"],
            "numba_floor": [py, "-c", "import tiny_numba; tiny_numba.f(1.0)"],
            "presets": [py, "-m", "bowsynth.cli", "presets"],
            "render_warm": [py, "-m", "bowsynth.cli", "render", "--duration", "3", "--out", out, "-f"],
        }
        for argv in (cases["numba_floor"], cases["render_warm"]):     # populate the caches
            wall(argv, env, tmp)
        times = {k: [] for k in cases}
        for _ in range(a.repeats):                                   # interleaved: same load
            for k, argv in cases.items():
                times[k].append(wall(argv, env, tmp))
        if a.cold:
            cold_env = dict(env, NUMBA_CACHE_DIR=str(Path(tmp, "cold-cache")))
            times["render_cold"] = [wall(cases["render_warm"], cold_env, tmp)]
    res = {k: {"median_s": statistics.median(v), "min_s": min(v), "max_s": max(v)}
           for k, v in times.items()}
    floor = res["numba_floor"]["median_s"]
    for v in res.values():
        v["x_numba_floor"] = v["median_s"] / floor
    res["_date"] = time.strftime("%Y-%m-%d")
    res["_repeats"] = a.repeats
    if a.json:
        print(json.dumps(res, indent=1))
        return
    print(f"{'case':<14}{'median s':>10}{'min':>8}{'max':>8}{'x floor':>9}")
    for k, v in res.items():
        if not k.startswith("_"):
            print(f"{k:<14}{v['median_s']:>10.3f}{v['min_s']:>8.3f}{v['max_s']:>8.3f}{v['x_numba_floor']:>9.2f}")


if __name__ == "__main__":
    main()
