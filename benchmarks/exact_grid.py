"""`exact` against the full modal string over bow positions, dampings and friction laws (issue 11).

Every point is bowed from rest at constant controls and measured in the window [T - W, T]
(T = 240, W = 40, as benchmarks/rom_vs_string.py) by ``bowsynth.analysis.analyse_events``:
the regime, the pitch in cents against the string's nominal period 2 / sqrt(1 - beta^2), the
slip fraction.  ``exact`` runs at the audio step dt = 2*220/48000; the reference is
``bowsynth.reference.modal_string`` with N = 800 modes, dt = 1/4000 (``--check`` adds N = 1600,
dt = 1/8000 at a few points: the reference's own uncertainty; benchmarks/reference_convergence.py
refines it further and extrapolates: at beta = 0.03 the N = 800 string is itself up to ~0.8
cent from its limit).

The grid: xi in {0.08, 0.13, 0.2, 0.3, 0.4} x beta in {0.003, 0.01, 0.03} x three
velocity-weakening laws (hyperbolic r = 0.5, vc = 0.05; exponential r = 0.3, vc = 0.1;
hyperbolic r = 0.7, vc = 0.02), each at v0 = 0.1 with two bow forces: the middle of
Schelleng's range (the geometric mean of experiments.schelleng_limits, mostly Helmholtz
motion) and mu = 0.8 (double and multiple slip at the small xi); a slower bow (v0 = 0.05,
hyperbolic, beta = 0.01) at every xi; and five more double-slip points.

Usage: PYTHONPATH=. python3 benchmarks/exact_grid.py [--quick] [--check] [--json F] [--jobs N]
           [--reuse-modal F]  (F: an earlier --json of the same points: exact only, ~2 min)
Prints one line per point and the summary; ``--json`` keeps the rows (rom_vs_string.py
--grid F puts them into docs/rom-vs-string.md).
"""
import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bowsynth.analysis import analyse_events, debounce, events_of
from bowsynth.engine import simulate
from bowsynth.experiments import schelleng_limits
from bowsynth.reference import modal_string
from rom_vs_string import DT_AUDIO as DT, F0, FS, HYP, REF, T_MODAL as T, W

CHECK = (1600, 1.0 / 8000)
LAWS = {
    "hyp 0.5/0.05": HYP,
    "exp 0.3/0.1": {"law": "exponential", "ratio": 0.3, "vc": 0.1},
    "hyp 0.7/0.02": {"law": "hyperbolic", "ratio": 0.7, "vc": 0.02},
}
XIS = (0.08, 0.13, 0.2, 0.3, 0.4)
BETAS = (0.003, 0.01, 0.03)


def mid_force(v0, xi, beta, law):
    """The geometric mean of Schelleng's bow-force limits (experiments.schelleng_limits): a
    point in the middle of the Helmholtz range, wherever xi and beta put it."""
    hi, lo = schelleng_limits(v0, xi, beta, LAWS[law])
    return round(math.sqrt(hi * lo), 4)


def grid(quick=False):
    """The points: (mu, v0, xi, beta, law name)."""
    if quick:
        return [(0.8, 0.1, 0.13, 0.03, "hyp 0.5/0.05"), (mid_force(0.1, 0.3, 0.01, "exp 0.3/0.1"), 0.1, 0.3,
                                                          0.01, "exp 0.3/0.1"),
                (1.5, 0.15, 0.13, 0.03, "exp 0.3/0.1")]
    pts = []
    for law in LAWS:
        for beta in BETAS:
            for xi in XIS:
                pts.append((mid_force(0.1, xi, beta, law), 0.1, xi, beta, law))
                pts.append((0.8, 0.1, xi, beta, law))
    pts += [(mid_force(0.05, xi, 0.01, "hyp 0.5/0.05"), 0.05, xi, 0.01, "hyp 0.5/0.05") for xi in XIS]
    pts += [(1.5, 0.15, 0.13, 0.03, "exp 0.3/0.1"),     # the double-slip case
            (0.3, 0.1, 0.2, 0.02, "hyp 0.5/0.05"),      # tests/test_rom_vs_string.py's
            (0.3, 0.1, 0.13, 0.01, "hyp 0.5/0.05"),
            (0.3, 0.1, 0.3, 0.01, "exp 0.3/0.1"),
            (0.2, 0.1, 0.4, 0.003, "hyp 0.7/0.02")]
    return pts


def _figures(a):
    keep = ("regime", "cents", "slip", "k", "m", "split")
    return {k: (float(a[k]) if isinstance(a.get(k), (float, np.floating)) else a.get(k)) for k in keep
            if k in a}


def measure_exact(pt):
    """exact at one point: (its figures, seconds)."""
    mu, v0, xi, beta, law = pt
    tic = time.perf_counter()
    r = simulate("exact", dict(mu=mu, v0=v0, xi=xi, beta=beta, Gamma=0.0, friction=LAWS[law]), T, dt=DT,
                 outputs=["bridge_force"])
    t, k = events_of(r)
    return _figures(analyse_events(t, k, beta, T, T - W)), time.perf_counter() - tic


def measure_modal(pt, modal=REF):
    """The modal string with (N, dt) = ``modal`` at one point: (analyse_events' dict, seconds)."""
    mu, v0, xi, beta, law = pt
    tic = time.perf_counter()
    m = modal_string(mu, v0, xi, beta=beta, friction=LAWS[law], n_modes=modal[0], dt=modal[1], duration=T,
                     output_every=50)
    t, k = events_of(m)
    t, k, _ = debounce(t, k, 4.0 / modal[0])
    return analyse_events(t, k, beta, T, T - W), time.perf_counter() - tic


def measure(pt, modal=REF):
    """exact and the modal string at one point: a dict of their figures."""
    mu, v0, xi, beta, law = pt
    e, te = measure_exact(pt)
    ma, tm = measure_modal(pt, modal)
    return dict(mu=mu, v0=v0, xi=xi, beta=beta, law=law, exact=e, modal=_figures(ma),
                modal_n=modal[0], t_exact=te, t_modal=tm)


def label(a):
    reg = a["regime"]
    if reg == "multi_slip":
        return f"multi k={a.get('k')}"
    return {"helmholtz": "Helmholtz", "helmholtz_mod": "Helmholtz*"}.get(reg, reg)


def dcents(row):
    e, m = row["exact"], row["modal"]
    if e["regime"] != m["regime"] or e.get("k") != m.get("k") or e.get("m") != m.get("m"):
        return math.nan
    return e["cents"] - m["cents"]


def line(row):
    e, m = row["exact"], row["modal"]
    return (f"mu={row['mu']:<4} v0={row['v0']:<5} xi={row['xi']:<5} beta={row['beta']:<6} {row['law']:<13}"
            f" exact {label(e):<11} {e['cents']:+8.2f}c slip {e['slip']:.3f} | modal {label(m):<11}"
            f" {m['cents']:+8.2f}c slip {m['slip']:.3f} | d {dcents(row):+.2f}c"
            f"  ({row['t_exact']:.1f}+{row['t_modal']:.1f} s)")


def summary(rows):
    """Worst |exact - modal| cents over Helmholtz points and over multi-slip points; regime mismatches."""
    hz = [abs(dcents(r)) for r in rows if r["modal"]["regime"] in ("helmholtz", "helmholtz_mod")
          and not math.isnan(dcents(r))]
    ms = [abs(dcents(r)) for r in rows if r["modal"]["regime"] == "multi_slip" and not math.isnan(dcents(r))]
    bad = [r for r in rows if math.isnan(dcents(r))]
    return dict(helmholtz_n=len(hz), helmholtz_worst=max(hz) if hz else math.nan,
                helmholtz_median=float(np.median(hz)) if hz else math.nan,
                multi_n=len(ms), multi_worst=max(ms) if ms else math.nan, mismatches=len(bad))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 points")
    ap.add_argument("--check", action="store_true", help="also N = 1600 at a few points")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--reuse-modal", default=None, metavar="JSON",
                    help="take the modal string's figures from this earlier --json (same points): exact only")
    args = ap.parse_args(argv)
    pts = grid(args.quick)
    tic = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(args.jobs) as ex:
        if args.reuse_modal:
            old = json.load(open(args.reuse_modal))
            assert tuple(old["ref"]) == REF and [tuple(r[k] for k in ("mu", "v0", "xi", "beta", "law"))
                                                 for r in old["rows"]] == pts
            for r, (e, te) in zip(old["rows"], ex.map(measure_exact, pts)):
                rows.append(dict(r, exact=e, t_exact=te))
                print(line(rows[-1]), flush=True)
        else:
            for row in ex.map(measure, pts):
                rows.append(row)
                print(line(row), flush=True)
    check = []
    if args.check:
        for pt in [p for p in pts if p[3] == 0.03 and p[0] == 0.8][:3] + pts[-5:-3]:
            c = measure(pt, CHECK)
            ref = next(r for r in rows if (r["mu"], r["v0"], r["xi"], r["beta"], r["law"]) == pt)
            check.append(dict(point=list(pt), n800=ref["modal"], n1600=c["modal"]))
            print(f"check {pt}: N=800 {ref['modal']['cents']:+.2f}c N=1600 {c['modal']['cents']:+.2f}c", flush=True)
    s = summary(rows)
    s["runtime_s"] = time.perf_counter() - tic
    if args.reuse_modal:     # the modal figures are the earlier run's: so is the full run's time
        s["runtime_exact_s"] = s["runtime_s"]
        s["runtime_s"] = old["summary"]["runtime_s"]
    print(json.dumps(s))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(rows=rows, check=check, summary=s, f0=F0, fs=FS, T=T, W=W, ref=REF), fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
