"""Sweep throughput: simulated seconds per wall second at 1 and 2 workers.

The same flattening sweep (model ``exact``, start from the written Helmholtz state, 220 Hz at
48 kHz, mu over a geometric grid) on

* the local process pool (``bowsynth.experiments.run_sweep(jobs=N)``), and
* a Dask ``LocalCluster`` with N single-threaded worker processes (``scheduler=address``),

for N = 1 and 2.  Simulated seconds = sum over points of the simulated dimensionless time
/ (2 f0).  Wall time includes the workers' start (process start, numba's cache load),
which is why a longer sweep is used; ``per_point_wall_s`` is the mean time inside a point.

    PYTHONPATH=. python3 benchmarks/sweep_throughput.py [--points 32] [--duration 4000] [--no-dask]

One JSON object on stdout.  The machine may be shared: the load average is recorded.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from bowsynth.experiments import Config, Sweep, run_sweep


def measure(sweep, f0, **kw):
    tic = time.perf_counter()
    rows, _ = run_sweep(sweep, **kw)
    wall = time.perf_counter() - tic
    sim = sum(float(r["sim_time"]) for r in rows) / (2.0 * f0)
    return {"points": len(rows), "simulated_s": sim, "wall_s": wall, "sim_s_per_wall_s": sim / wall,
            "per_point_wall_s": float(np.mean([float(r["wall_s"]) for r in rows]))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=32)
    ap.add_argument("--duration", type=float, default=4000.0, help="dimensionless time per point")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args(argv)
    cfg = Config(kind="flattening", duration=args.duration, window=40.0)
    sweep = Sweep("flattening", cfg, [("mu", list(np.geomspace(0.2, 1.5, args.points)))])
    # compile / load the kernels in this process first (the pool's workers load them from the cache)
    run_sweep(Sweep("flattening", Config(kind="flattening", duration=50.0), [("mu", [0.8])]), jobs=1)
    out = {"cores": os.cpu_count(), "loadavg_before": os.getloadavg(), "points": args.points,
           "duration_per_point": args.duration, "f0_hz": cfg.f0_hz, "fs": cfg.fs, "pool": {}, "dask": {}}
    for n in (1, 2):
        out["pool"][f"{n}_workers"] = measure(sweep, cfg.f0_hz, jobs=n)
    if not args.no_dask:
        from dask.distributed import LocalCluster
        for n in (1, 2):
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as c:
                out["dask"][f"{n}_workers"] = measure(sweep, cfg.f0_hz, scheduler=c.scheduler_address)
    out["loadavg_after"] = os.getloadavg()
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
