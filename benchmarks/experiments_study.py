"""The sweeps and figures of docs/experiments.md, through the ``bowsynth sweep`` CLI.

    PYTHONPATH=. python3 benchmarks/experiments_study.py            # everything (~5-10 min on 2 shared cores)
    PYTHONPATH=. python3 benchmarks/experiments_study.py flattening map   # some parts

Parts: analyze, flattening, hysteresis, map, map_newton, attack, compare.  Each part runs the CLI
commands it prints (CSV + JSON in docs/figures/data/, PNG in docs/figures/), then, where a
figure combines several sweeps or the doc needs a fitted number, makes it from the CSVs.
A summary of the numbers quoted in the doc goes to docs/figures/data/summary.json.
"""
from __future__ import annotations

import csv
import json
import math
import shlex
import sys
from pathlib import Path

import numpy as np

from bowsynth import cli

ROOT = Path(__file__).resolve().parents[1]
FIG = ROOT / "docs" / "figures"
DATA = FIG / "data"
PARTS = ("analyze", "flattening", "hysteresis", "map", "map_newton", "attack", "compare")


def run(cmd: str):
    """Run one ``bowsynth ...`` command line (printed first); stop on failure."""
    print("$", cmd, flush=True)
    argv = shlex.split(cmd)[1:]
    rc = cli.main(argv)
    if rc != 0:
        raise SystemExit(f"command failed ({rc}): {cmd}")


def rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


def rows(p: Path):
    return list(csv.DictReader(open(p)))


def meta(p: Path):
    return json.loads(Path(str(p) + ".json").read_text())


def f(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


# ---------------------------------------------------------------------------

def analyze(summary):
    wav = DATA / "default.wav"
    run(f"bowsynth render --duration 2 --out {rel(wav)} -f -q")
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        run(f"bowsynth analyze {rel(wav)} --f0 220 --plot {rel(FIG / 'analyze_default.png')}")
    d = json.loads(buf.getvalue().splitlines()[-1])
    tr = [p for p in d["pitch_track"] if p["cents"] is not None]
    bowed = [p["cents"] for p in tr if 0.3 <= p["t_s"] <= 1.4]
    free = [p["cents"] for p in tr if p["t_s"] >= 1.6]
    summary["analyze"] = {"f0_hz": d["f0_hz"], "cents": d["cents"],
                          "bowed_cents": [min(bowed), max(bowed)], "free_cents": [min(free), max(free)]}
    wav.unlink()


def flattening(summary):
    out = {}
    for xi in (0.1, 0.2):
        for beta in (0.005, 0.02):
            name = f"flat_xi{xi}_beta{beta}"
            csvp = DATA / f"{name}.csv"
            run(f"bowsynth sweep flattening --param mu --from 0.02 --to 6 --steps 18 --log "
                f"--fixed xi={xi},beta={beta} --out {rel(csvp)} -q")
            out[(xi, beta)] = rows(csvp)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    s = {}
    for (xi, beta), rr in out.items():
        hz = [r for r in rr if r["regime"] == "helmholtz"]
        mu = np.array([f(r["mu"]) for r in hz])
        c = np.array([f(r["cents"]) for r in hz])
        ax.plot(mu, c, "o-", ms=3, label=f"xi = {xi}, beta = {beta}")
        from bowsynth.experiments import schelleng_limits
        mx, mn = schelleng_limits(0.1, xi, beta, {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05})
        s[f"xi={xi},beta={beta}"] = {"mu_helmholtz": [float(mu.min()), float(mu.max())] if mu.size else None,
                                     "cents_range": [float(c.min()), float(c.max())] if c.size else None,
                                     "cents_at_top": float(c[np.argmax(mu)]) if c.size else None,
                                     "schelleng_mu": [mn, mx],
                                     "points": [(f(r["mu"]), r["regime"], f(r["cents"])) for r in rr]}
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xscale="log", xlabel="bow force mu (= mu_s F / T0)", ylabel="cents (+ = flat)",
           title="exact, v0 = 0.1, hyperbolic r = 0.5, vc = 0.05; Helmholtz points only")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(FIG / "flattening.png", dpi=80)
    plt.close(fig)
    summary["flattening"] = s


def hysteresis(summary):
    s = {}
    p = DATA / "hyst_force.csv"
    run(f"bowsynth sweep hysteresis --param mu --from 0.01 --to 4 --steps 20 --log --hold 40 "
        f"--fixed xi=0.2,beta=0.01 --compare exact,reference --out {rel(p)} --plot {rel(FIG / 'hysteresis_force.png')} -q")
    s["force"] = meta(p)["summary"]
    p = DATA / "hyst_velocity.csv"
    run(f"bowsynth sweep hysteresis --param v0 --from 0.003 --to 0.6 --steps 18 --log --hold 40 "
        f"--fixed mu=0.8,xi=0.2,beta=0.01 --out {rel(p)} --plot {rel(FIG / 'hysteresis_velocity.png')} -q")
    s["velocity"] = meta(p)["summary"]
    summary["hysteresis"] = s


def _fit(xs, ys):
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    ok = np.isfinite(xs) & np.isfinite(ys) & (ys > 0)
    if ok.sum() < 2:
        return None
    k, c = np.polyfit(np.log(xs[ok]), np.log(ys[ok]), 1)
    return {"exponent": float(k), "prefactor": float(math.exp(c))}


def _boundaries(csvp, fcol, ocol):
    """Per value of the other axis: the Helmholtz band's lower and upper edge, each the
    geometric mean of the last point outside and the first inside (contiguous band around the
    band's widest run)."""
    rr = rows(csvp)
    res = []
    for v in sorted({f(r[ocol]) for r in rr}):
        pts = sorted((r for r in rr if f(r[ocol]) == v), key=lambda r: f(r[fcol]))
        F = [f(r[fcol]) for r in pts]
        hz = [r["regime"] == "helmholtz" for r in pts]
        # the longest run of Helmholtz points
        best, cur, start, bs = 0, 0, 0, None
        for i, h in enumerate(hz + [False]):
            if h:
                if cur == 0:
                    start = i
                cur += 1
            else:
                if cur > best:
                    best, bs = cur, (start, i - 1)
                cur = 0
        if bs is None:
            res.append({ocol: v, "lo": math.nan, "hi": math.nan})
            continue
        i0, i1 = bs
        lo = math.sqrt(F[i0] * F[i0 - 1]) if i0 > 0 else math.nan
        hi = math.sqrt(F[i1] * F[i1 + 1]) if i1 + 1 < len(F) else math.nan
        res.append({ocol: v, "lo": lo, "hi": hi, "run": [F[i0], F[i1]]})
    return res


def schelleng_map(summary):
    p = DATA / "map.csv"
    run(f"bowsynth sweep map --x xi:0.04:0.32:7:log --y mu:0.005:10:24:log --fixed v0=0.1,beta=0.01 "
        f"--out {rel(p)} --plot {rel(FIG / 'schelleng_map.png')} -q")
    lim = meta(p)["summary"]["exact"]["limits"]
    summary["map"] = {"limits": lim, **_edges_against_schelleng(
        p, lim, "mu", "xi", "schelleng_mu_min", "schelleng_mu_max", "")}


def map_newton(summary):
    p = DATA / "map_cello.csv"
    run(f"bowsynth sweep map --preset default --x position:0.04:0.32:7:log --y force:0.002:20:22:log "
        f"--fixed speed=0.05 --out {rel(p)} --plot {rel(FIG / 'schelleng_map_cello.png')} -q")
    m = meta(p)
    lim = m["summary"]["exact"]["limits"]
    fits = _edges_against_schelleng(p, lim, "force_N", "position", "schelleng_F_min_N",
                                    "schelleng_F_max_N", "_N")
    for e in lim:
        e["measured_cello_D_F_max_N"] = 0.13 / e["position"]
        e["measured_cello_D_F_min_N"] = 0.00086 / e["position"] ** 2
    summary["map_newton"] = {"scales": m["scales"], "beta": m["base_params"]["beta"], "limits": lim,
                             **fits}


def _edges_against_schelleng(p, lim, y, x, min_key, max_key, unit):
    """Add the map's measured edges (``lo_edge<unit>``, ``hi_edge<unit>``) and their ratios to
    Schelleng's limits to each row of ``lim``; return the power-law fits of all four."""
    for e, bb in zip(lim, _boundaries(p, y, x)):
        e["lo_edge" + unit], e["hi_edge" + unit] = bb["lo"], bb["hi"]
        e["ratio_min_edge"] = bb["lo"] / e[min_key]
        e["ratio_max_edge"] = bb["hi"] / e[max_key]
    xs = [e[x] for e in lim]
    return {f"fit_hi{unit}": _fit(xs, [e["hi_edge" + unit] for e in lim]),
            f"fit_lo{unit}": _fit(xs, [e["lo_edge" + unit] for e in lim]),
            f"fit_schelleng_hi{unit}": _fit(xs, [e[max_key] for e in lim]),
            f"fit_schelleng_lo{unit}": _fit(xs, [e[min_key] for e in lim])}


def attack(summary):
    p = DATA / "guettler.csv"
    run(f"bowsynth sweep attack --preset default --x accel:0.25:16:8:log --y force:0.05:4:10:log "
        f"--fixed speed=0.5 --attack-s 0.25 --out {rel(p)} --plot {rel(FIG / 'guettler.png')} -q")
    rr = rows(p)
    summary["attack"] = {"counts": meta(p)["summary"]["exact"],
                         "grid": [(f(r["accel"]), f(r["force_N"]), r["attack"], f(r["time_to_helmholtz_ms"]))
                                  for r in rr]}


def compare(summary):
    p = DATA / "compare_flat.csv"
    run(f"bowsynth sweep flattening --param mu --from 0.1 --to 3 --steps 8 --log --fixed xi=0.2,beta=0.01 "
        f"--compare exact,rom,reference --duration 80 --window 30 --out {rel(p)} "
        f"--plot {rel(FIG / 'compare_flattening.png')} -q")
    rr = rows(p)
    by = {}
    for r in rr:
        by.setdefault(round(f(r["mu"]), 9), {})[r["model"]] = (r["regime"], f(r["cents"]), f(r["stick_fraction"]))
    p2 = DATA / "compare_map.csv"
    run(f"bowsynth sweep map --x xi:0.1:0.2:2 --y mu:0.02:5:8:log --fixed v0=0.1,beta=0.01 "
        f"--compare exact,reference --duration 80 --window 30 --out {rel(p2)} "
        f"--plot {rel(FIG / 'compare_map.png')} -q")
    r2 = rows(p2)
    agree = {}
    for r in r2:
        agree.setdefault((f(r["xi"]), round(f(r["mu"]), 9)), {})[r["model"]] = r["regime"]
    n_same = sum(1 for v in agree.values() if v.get("exact") == v.get("reference"))
    summary["compare"] = {"flattening": {str(k): v for k, v in sorted(by.items())},
                          "map_regime_agreement": [n_same, len(agree)],
                          "map_disagreements": [(k, v) for k, v in agree.items() if v.get("exact") != v.get("reference")],
                          "hysteresis_force": summary.get("hysteresis", {}).get("force")}


def main(argv=None):
    parts = list(argv if argv is not None else sys.argv[1:]) or list(PARTS)
    for p in parts:
        if p not in PARTS:
            raise SystemExit(f"unknown part {p!r}; parts: {', '.join(PARTS)}")
    import os
    os.chdir(ROOT)                       # the printed commands use paths relative to the repository
    DATA.mkdir(parents=True, exist_ok=True)
    sp = DATA / "summary.json"
    summary = json.loads(sp.read_text()) if sp.exists() else {}
    fns = {"analyze": analyze, "flattening": flattening, "hysteresis": hysteresis, "map": schelleng_map, "map_newton": map_newton,
           "attack": attack, "compare": compare}
    for p in parts:
        fns[p](summary)
        sp.write_text(json.dumps(summary, indent=1, default=str) + "\n")
    print("wrote", rel(sp))


if __name__ == "__main__":
    main()
