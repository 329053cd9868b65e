"""How far the modal string itself is from the continuous string: its pitch under refinement.

benchmarks/exact_grid.py measures `exact` against ``bowsynth.reference.modal_string`` with
N = 800 modes and dt = 1/4000 (N dt = 0.2).  That reference is first order in dt (its contact
is solved backward-Euler-like over each step, see its module docstring) and its truncated
modal sum rounds a corner over about 1/N, so its own pitch carries an error that can be as
large as the differences the grid looks for.  This script refines both together at fixed
N dt (levels N = 800, 1600, 3200), estimates the order from the three levels and extrapolates
(Richardson: R = P_2 + (P_2 - P_1) / (2^p - 1), with p the observed order, clipped to
[0.5, 2], or 1 when the differences are too small to give one), then prints exact's error
against the extrapolated pitch next to its error against the grid's N = 800.

The points are the grid's points at the damping(s) given where the modal string (N = 800)
and exact are in the same regime (``--regime``: Helmholtz motion, or multiple slip with the
same period and number of slips); the N = 800 figures and exact's are read from the grid's
json.  A point whose finer levels change regime gets no limit.

Usage: PYTHONPATH=. python3 benchmarks/reference_convergence.py [--beta 0.03] [--regime R] [--jobs 2]
           [--grid benchmarks/results_exact_grid.json] [--json OUT]
       PYTHONPATH=. python3 benchmarks/reference_convergence.py --reexact OUT   (exact only, seconds)
(about 2 minutes per point at N = 3200.)
"""
import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor

from exact_grid import dcents, measure_exact, measure_modal

LEVELS = ((1600, 1.0 / 8000), (3200, 1.0 / 16000))   # after the grid's (800, 1/4000)


def modal_cents(args):
    """The modal string at one level: ((regime, k, m), cents, seconds)."""
    row, level = args
    a, sec = measure_modal((row["mu"], row["v0"], row["xi"], row["beta"], row["law"]), level)
    return (a["regime"], a.get("k"), a.get("m")), float(a["cents"]), sec


def extrapolate(p0, p1, p2):
    """Richardson extrapolation of three levels refined by 2: (limit, observed order or nan)."""
    d1, d2 = p0 - p1, p1 - p2
    if abs(d2) < 1e-3 or d1 * d2 <= 0.0:
        order = math.nan
        p = 1.0
    else:
        order = math.log2(d1 / d2)
        p = min(2.0, max(0.5, order))
    return p2 - d2 / (2.0 ** p - 1.0), order


def _row(r, level1, level2):
    """One point's figures: the three levels, the extrapolated limit, exact's errors; printed."""
    (g1, c1, t1), (g2, c2, t2) = level1, level2
    c0 = r["modal"]["cents"]
    lim, order = extrapolate(c0, c1, c2)
    e = r["exact"]["cents"]
    ok = g1 == g2 == (r["modal"]["regime"], r["modal"].get("k"), r["modal"].get("m"))
    print(f"{r['mu']:<7} {r['xi']:<5} {r['beta']:<6} {r['law']:<13} {c0:+8.3f} {c1:+8.3f} {c2:+8.3f} "
          f"{order:6.2f} {lim:+8.3f}   {dcents(r):+.3f}     {e - lim:+.3f}" + ("" if ok else "  (regime!)"),
          flush=True)
    return dict(mu=r["mu"], v0=r["v0"], xi=r["xi"], beta=r["beta"], law=r["law"], n800=c0, n1600=c1,
                n3200=c2, order=order, limit=lim if ok else math.nan, exact=e,
                d800=dcents(r), dlimit=e - lim if ok else math.nan, seconds=t1 + t2)


def summary(out):
    d8 = [abs(o["d800"]) for o in out if not math.isnan(o["d800"])]
    dl = [abs(o["dlimit"]) for o in out if not math.isnan(o["dlimit"])]
    return dict(n=len(out), worst_d800=max(d8), worst_dlimit=max(dl), within_02_d800=sum(x <= 0.2 for x in d8),
                within_02_dlimit=sum(x <= 0.2 for x in dl),
                reference_spread=max(abs(o["n800"] - o["limit"]) for o in out if not math.isnan(o["limit"])))


def reexact(path, jobs):
    """Rerun exact at the points of an earlier --json (the modal levels kept) and rewrite it."""
    data = json.load(open(path))
    rows = data["rows"]
    with ProcessPoolExecutor(jobs) as ex:
        figs = list(ex.map(measure_exact, [(r["mu"], r["v0"], r["xi"], r["beta"], r["law"]) for r in rows]))
    for r, (e, _) in zip(rows, figs):
        same = e["regime"] == data["regime"]
        r["exact"] = e["cents"]
        r["d800"] = e["cents"] - r["n800"] if same else math.nan
        r["dlimit"] = e["cents"] - r["limit"] if same else math.nan
        print(f"{r['mu']:<7} {r['xi']:<5} {r['beta']:<6} {r['law']:<13} exact {e['cents']:+8.3f} "
              f"{e['regime']:<11} d800 {r['d800']:+.3f} dlimit {r['dlimit']:+.3f}", flush=True)
    data["summary"] = summary(rows)
    print(json.dumps(data["summary"]))
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--beta", type=float, action="append", help="damping(s) of the points (default 0.03)")
    ap.add_argument("--regime", default="helmholtz", choices=("helmholtz", "multi_slip"),
                    help="the points whose modal string (N = 800) and exact are in this regime")
    ap.add_argument("--grid", default="benchmarks/results_exact_grid.json")
    ap.add_argument("--json", default=None)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--reexact", default=None, metavar="JSON",
                    help="rerun only exact at the points of this earlier --json and rewrite it")
    args = ap.parse_args(argv)
    if args.reexact:
        return reexact(args.reexact, args.jobs)
    betas = args.beta or [0.03]
    grid = json.load(open(args.grid))
    assert tuple(grid["ref"]) == (800, 1.0 / 4000)
    rows = [r for r in grid["rows"] if r["beta"] in betas and r["modal"]["regime"] == args.regime
            and not math.isnan(dcents(r))]
    jobs = [(r, lv) for r in rows for lv in LEVELS]
    out = []
    print("mu      xi    beta   law            N=800    N=1600   N=3200   order  limit    "
          "exact-N800 exact-limit")
    with ProcessPoolExecutor(args.jobs) as ex:
        res = ex.map(modal_cents, jobs)
        for r in rows:
            out.append(_row(r, next(res), next(res)))
    s = summary(out)
    print(json.dumps(s))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(rows=out, summary=s, regime=args.regime, grid=args.grid,
                           levels=[(800, 1.0 / 4000)] + list(LEVELS)), fh, indent=1)
    return out


if __name__ == "__main__":
    main()
