"""ROM vs exact (delay) model vs the full modal string: pitch, slip fraction, regime, waveform.

Measures, over a grid of bow force ``mu``, bow velocity ``v0`` and damping
``beta`` (hyperbolic friction r = 0.5, v_c = 0.05, xi = 0.2, bowing from rest
at constant v0), the steady state of three models:

* ``rom``   -- ``bowsynth.engine.simulate("rom", ...)`` (the single-mode ROM),
* ``exact`` -- ``bowsynth.engine.simulate("exact", ...)`` (the delay model),
* ``modal`` -- ``bowsynth.reference.modal_string`` (N = 800 modes, dt = 1/4000),

and writes ``docs/rom-vs-string.md``.  Regenerate with::

    PYTHONPATH=. python3 benchmarks/rom_vs_string.py          # ~8-10 min on one core

``--quick`` runs a 3-point grid (for trying changes; does not write the doc
unless ``--out`` is given).

Definitions (all from the steady window ``[T - W, T]``, ``W = 40``):

* releases = ``"slip"`` events; the modal string's events are first debounced
  over ``4/N`` (Gibbs overshoot at a corner can cross the release / capture
  threshold for ~1/N, giving blip pairs the continuous string does not have).
* motion period ``P``: the smallest ``k <= 8`` such that the spacing
  ``t[i+k] - t[i]`` of the releases has a spread (std) < 1e-3; ``P`` is its mean.
* pitch in cents: ``1200 log2(m P / P0)``, ``P0 = 2/sqrt(1 - beta^2)`` (the
  damped string's own period), ``m = max(1, round(P0 / P))`` (m = 2 when the
  motion repeats twice per nominal period, i.e. an octave); positive = flat.
* slip fraction: time from each release to the next capture (``"stick"``),
  summed between the first and last release of the window, over that span.
* regime: ``silent`` (no release ever, or stuck for the whole window),
  ``sliding`` (no events in the window, last branch slipping), ``aperiodic``
  (no k gives a spread < 1e-3, or < 4 releases), ``helmholtz`` (k = 1 and
  |P/P0 - 1| < 0.1), ``multi_slip`` (otherwise; shown with the number of
  releases per nominal period).
* waveform: one steady period of the bridge force, starting at a release, of
  each model resampled on 512 points of phase (each model on its own period),
  difference to the modal string normalised by the modal string's
  peak-to-peak (RMS and max).  ``bl40``: the same after band-limiting both to
  harmonics 1..40 (removes the corner smearing / Gibbs ripple, which depends
  on N and on the audio sample rate of ``exact``, not on the dynamics).
* harmonics: |c_k| of the bridge force from a Fourier projection over all
  whole motion periods of the window; difference in dB (model - modal).

The comparison is at equal time from rest: every model's window ends at the
same ``T`` (``T_MODAL``), because near the thresholds the transients are very
long (a regime can switch after hundreds of time units).  ``exact`` is also run
to ``T_LONG`` to show where it is still changing at ``T_MODAL``, and ``rom``
runs to ``max(T_LONG, 8/beta)`` (its first release waits ~1/beta) and is
measured at its end.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from bowsynth.analysis import BURST_GAP, debounce, events_of, regime_label
from bowsynth.analysis import analyse_events as analyse
from bowsynth.engine import simulate
from bowsynth.reference import modal_string

HYP = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
XI = 0.2
F0, FS = 220.0, 48000.0
DT_AUDIO = 2 * F0 / FS
W = 40.0                      # steady window length
T_MODAL = 240.0               # end time of the like-for-like comparison
T_LONG = 600.0                # exact: long run
REF = (800, 1.0 / 4000)       # modal reference (N, dt)
COARSE = (400, 1.0 / 2000)    # modal uncertainty check
W_ROM = 200.0                 # rom: longer steady window (its bursts recur every ~10-40 time units)
NPH = 512                     # phase points of the waveform comparison
N_HARM = 10
NULL_DB = 10 ** (-20 / 20)    # harmonics > 20 dB below the modal h1 are marked (near-nulls, e.g. k = 5, 10 at xi = 0.2)

GRID_FULL = ([(mu, v0, 0.01) for v0 in (0.05, 0.1, 0.2) for mu in (0.3, 0.5, 0.8, 1.2)]
             + [(mu, 0.1, beta) for beta in (0.005, 0.02) for mu in (0.3, 0.8, 1.2)])
# long-run check where exact changes regime after T_MODAL (modal at the COARSE resolution, to save time)
LONGRUN_FULL = [(0.3, 0.1, 0.01, 440.0)]
# exact at dt, dt/2, dt/4
DTCHECK_FULL = [(0.8, 0.1, 0.01), (0.8, 0.05, 0.01), (1.2, 0.1, 0.01), (0.5, 0.2, 0.01)]
UNCERTAINTY_FULL = [(0.8, 0.1, 0.01), (1.2, 0.1, 0.01), (0.8, 0.05, 0.01)]
GRID_QUICK = [(0.8, 0.1, 0.01), (0.5, 0.05, 0.01), (0.3, 0.1, 0.02)]
UNCERTAINTY_QUICK = [(0.8, 0.1, 0.01)]


# ---------------------------------------------------------------------------
# analysis

def one_period(t, f, t_start, P, n=NPH):
    """Signal f over [t_start, t_start + P) on n phase points (linear interpolation)."""
    ph = t_start + P * np.arange(n) / n
    return np.interp(ph, t, f)


def bandlimit(y, kmax):
    c = np.fft.rfft(y)
    c[kmax + 1:] = 0.0
    return np.fft.irfft(c, y.size)


def harmonics(t, f, t_start, P, n_per, kmax=N_HARM):
    """|c_k|, k = 1..kmax, of f over n_per whole periods from t_start (trapezoid on the samples)."""
    t_end = t_start + n_per * P
    sel = (t >= t_start) & (t <= t_end)
    ts, fs = t[sel], f[sel]
    # include exact end points by interpolation
    ts = np.concatenate(([t_start], ts, [t_end]))
    fs = np.concatenate(([np.interp(t_start, t, f)], fs, [np.interp(t_end, t, f)]))
    fs = fs - np.trapezoid(fs, ts) / (t_end - t_start)
    k = np.arange(1, kmax + 1)[:, None]
    e = np.exp(-2j * np.pi * k * (ts[None, :] - t_start) / P)
    c = np.trapezoid(fs[None, :] * e, ts, axis=1) * 2.0 / (t_end - t_start)
    return np.abs(c)


def waveform_stats(t, f, a, t_ref, f_ref, a_ref):
    """Waveform / harmonic differences of (t, f) against the reference, both periodic."""
    if not (np.isfinite(a["P"]) and np.isfinite(a_ref["P"])):
        return None
    # one motion period starting at the k-th from last release (a full period inside the window)
    def kk(an):
        return 1 if "P1" in an else an["k"]

    def per(an):
        return an.get("P1", an["P"])

    def start(an):
        r = an["releases"]
        return r[-1 - kk(an)] if r.size > kk(an) else r[0]
    s, s_ref = start(a), start(a_ref)
    y = one_period(t, f, s, per(a))
    y_ref = one_period(t_ref, f_ref, s_ref, per(a_ref))
    pp = y_ref.max() - y_ref.min()
    d = (y - y_ref) / pp
    dbl = (bandlimit(y, 40) - bandlimit(y_ref, 40)) / pp
    dac = dbl - dbl.mean()                     # without the mean (static shape)

    def nper(an):
        r = an["releases"]
        return max(1, int((r[-1] - r[0]) / per(an) + 1e-6) - 1)

    n = min(nper(a), nper(a_ref))
    h = harmonics(t, f, a["releases"][0], per(a), n)
    h_ref = harmonics(t_ref, f_ref, a_ref["releases"][0], per(a_ref), n)
    with np.errstate(divide="ignore"):
        ddb = 20.0 * np.log10(h / h_ref)
    return dict(rms=float(np.sqrt(np.mean(d * d))), max=float(np.abs(d).max()),
                rms_bl=float(np.sqrt(np.mean(dbl * dbl))), max_bl=float(np.abs(dbl).max()),
                dc=float(dbl.mean()), rms_ac=float(np.sqrt(np.mean(dac * dac))), max_ac=float(np.abs(dac).max()),
                db=ddb, h_ref=h_ref, pp=pp)


# ---------------------------------------------------------------------------
# runs

def params(mu, v0, beta):
    return dict(mu=mu, v0=v0, xi=XI, beta=beta, Gamma=0.0, friction=HYP)


def run_engine(model, mu, v0, beta, T):
    r = simulate(model, params(mu, v0, beta), T, dt=DT_AUDIO, outputs=["bridge_force", "friction"])
    t, k = events_of(r)
    return t, k, r.t, r.signals["bridge_force"], r.signals["friction"]


def run_modal(mu, v0, beta, T, N, dt):
    r = modal_string(mu, v0, XI, beta=beta, friction=HYP, n_modes=N, dt=dt, duration=T)
    t, k = events_of(r)
    t, k, nb = debounce(t, k, 4.0 / N)
    return t, k, r.t, r.signals["bridge_force"], nb, r.signals["friction"]


def measure_point(mu, v0, beta, T=T_MODAL, N=REF[0], dt=REF[1], with_long=True):
    """All three models at one grid point; returns a dict of analyses and timings."""
    row = dict(mu=mu, v0=v0, beta=beta)
    tic = time.perf_counter()
    Tl = T_LONG if with_long else T
    et, ek, tt, fb, fl = run_engine("exact", mu, v0, beta, max(T, Tl))
    row["exact"] = analyse(et, ek, beta, T)
    row["exact_long"] = analyse(et, ek, beta, max(T, Tl))
    row["exact_sig"] = (tt, fb)
    Tr = max(T_LONG, 8.0 / beta)
    rt, rk, rtt, rfb, _ = run_engine("rom", mu, v0, beta, Tr)
    row["rom"] = analyse(rt, rk, beta, Tr, Tr - W_ROM)
    row["rom_first_release"] = float(rt[rk == "slip"][0]) if np.any(rk == "slip") else math.nan
    row["rom_sig"] = (rtt, rfb)
    row["t_engine"] = time.perf_counter() - tic
    tic = time.perf_counter()
    mt, mk, mtt, mfb, nb, mfl = run_modal(mu, v0, beta, T, N, dt)
    # static shape: mean bridge force vs the static response to the mean friction, mu <lambda> (1 - xi)
    # (a point force F at xi gives the bridge slope F (1 - xi) / T)
    se = (tt > T - W) & (tt <= T)
    sm = (mtt > T - W) & (mtt <= T)
    row["dc"] = dict(exact=float(fb[se].mean()), exact_static=float(mu * fl[se].mean() * (1 - XI)),
                     modal=float(mfb[sm].mean()), modal_static=float(mu * mfl[sm].mean() * (1 - XI)))
    sl = tt > tt[-1] - W
    row["dc"].update(exact_long=float(fb[sl].mean()), exact_long_static=float(mu * fl[sl].mean() * (1 - XI)))
    row["t_modal"] = time.perf_counter() - tic
    row["modal"] = analyse(mt, mk, beta, T)
    row["modal_prev"] = analyse(mt, mk, beta, T - W)   # settling check: the window before
    row["modal_blips"] = nb
    row["modal_sig"] = (mtt, mfb)
    ms = row["modal"]
    row["wf_exact"] = waveform_stats(tt, fb, row["exact"], mtt, mfb, ms)
    row["wf_rom"] = waveform_stats(rtt, rfb, row["rom"], mtt, mfb, ms)
    return row


# ---------------------------------------------------------------------------
# report

def fmt(x, spec="+.2f", none="—"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    return format(x, spec)


def settled(a, b):
    """Did the modal string's figures change between the last two windows?"""
    if a["regime"] != b["regime"]:
        return False
    if np.isfinite(a["cents"]) and np.isfinite(b["cents"]):
        return abs(a["cents"] - b["cents"]) < 0.2
    return True


def cents_cell(a):
    if a["regime"] == "bursting" and "cents_range" in a:
        lo, hi = a["cents_range"]
        return f"{a['cents']:+.0f} ({lo:+.0f}..{hi:+.0f}) burst"
    s = fmt(a["cents"])
    return s + (f" (m={a['m']})" if a["m"] != 1 and s != "—" else "")


def key(r):
    return f"| {r['mu']} | {r['v0']} | {r['beta']} |"


def summary(rows, unc, longrun, dtcheck=()):
    """The summary section, from the measured rows (numbers are not typed in by hand)."""
    L = []
    p = L.append
    both_h = [r for r in rows if r["exact"]["regime"] == r["modal"]["regime"] == "helmholtz"]
    both_p = [r for r in rows if np.isfinite(r["exact"]["cents"]) and np.isfinite(r["modal"]["cents"])
              and r["exact"]["m"] == r["modal"]["m"] and r["exact"]["regime"] == r["modal"]["regime"]]
    multi = [r for r in rows if r["modal"]["regime"] == "multi_slip"]
    rom_clean = [r for r in both_h if r["rom"]["regime"] == "helmholtz"]
    rom_burst = [r for r in rows if r["rom"]["regime"] == "bursting"]
    ref = next((r for r in rows if (r["mu"], r["v0"], r["beta"]) == (0.8, 0.1, 0.01)), None)

    p("## Summary")
    p("")
    p("**The ROM is not the string.** ")
    if ref is not None:
        ro, mo = ref["rom"], ref["modal"]
        p(f"At mu = 0.8, v0 = 0.1, beta = 0.01 the single-mode ROM settles (after its first release at "
          f"t = {ref['rom_first_release']:.0f}) to one release per period, {ro['cents']:+.1f} cents flat with slip "
          f"{ro['slip']:.3f} of the period, where the modal string plays Helmholtz motion {mo['cents']:+.2f} cents "
          f"flat with slip {mo['slip']:.3f} (xi = {XI}): the friction oscillator the team expected.")
    if rom_clean:
        c = [r["rom"]["cents"] for r in rom_clean]
        sl = [r["rom"]["slip"] for r in rom_clean]
        p(f"Over the {len(rom_clean)} points where the string plays Helmholtz motion and the ROM has a clean "
          f"one-release cycle, the ROM is {min(c):+.0f} to {max(c):+.0f} cents flat and slips "
          f"{min(sl):.2f}-{max(sl):.2f} of the period (string: slip ~ xi).")
    # local exponent of the ROM's detuning in mu, between neighbouring forces at fixed v0, beta
    expo = []
    for r1 in rows:
        for r2 in rows:
            if (r1["v0"], r1["beta"]) == (r2["v0"], r2["beta"]) and r2["mu"] > r1["mu"] and all(
                    r["rom"]["regime"] == "helmholtz" and r["rom"]["cents"] > 0 for r in (r1, r2)):
                between = [r for r in rows if (r["v0"], r["beta"]) == (r1["v0"], r1["beta"])
                           and r1["mu"] < r["mu"] < r2["mu"]]
                if not between:
                    expo.append(math.log(r2["rom"]["cents"] / r1["rom"]["cents"]) / math.log(r2["mu"] / r1["mu"]))
    low = [r for r in rows if r["mu"] == min(x["mu"] for x in rows) and r["rom"]["regime"] == "helmholtz"]
    if expo:
        p(f"Its detuning grows steeply with force (local exponent d ln(cents) / d ln(mu) = "
          f"{min(expo):.1f}..{max(expo):.1f} between neighbouring forces) and falls with bow speed"
          + (f"; at mu = {low[0]['mu']} it is {min(r['rom']['cents'] for r in low):+.0f}.."
             f"{max(r['rom']['cents'] for r in low):+.0f} cents, but with slip fractions "
             f"{min(r['rom']['slip'] for r in low):.2f}-{max(r['rom']['slip'] for r in low):.2f}." if low else "."))
    rm = [r for r in multi if r["rom"]["regime"] != "multi_slip"]
    if rm:
        dbr = [float(np.max(np.abs(r["wf_rom"]["db"][:3]))) for r in rm if r["wf_rom"]]
        p(f"It never reproduces the string's double-slip motion: at the {len(rm)} points where the string has "
          "two releases per period the ROM has " + ", ".join(sorted({regime_label(r['rom']) for r in rm}))
          + (f" (one release per period), and its first three harmonics differ from the string's by up to "
             f"{max(dbr):.0f} dB there." if dbr else "."))
    if rom_burst:
        pts = ", ".join(f"(mu {r['mu']}, v0 {r['v0']}, beta {r['beta']})" for r in rom_burst)
        lo = min(r["rom"]["cents_range"][0] for r in rom_burst if "cents_range" in r["rom"])
        hi = max(r["rom"]["cents_range"][1] for r in rom_burst if "cents_range" in r["rom"])
        p(f"**Surprise:** at high force the ROM does not settle to a cycle at all but *bursts*: trains of "
          f"releases whose spacing glides within {lo:+.0f}..{hi:+.0f} cents flat, separated by stick phases of "
          f"{min(r['rom']['gap'] for r in rom_burst):.0f}-{max(r['rom']['gap'] for r in rom_burst):.0f} time units "
          f"(the note stops and restarts), at {pts}. There the modal string plays "
          + ", ".join(f"{regime_label(r['modal'])} (mu {r['mu']}, v0 {r['v0']}, beta {r['beta']})" for r in rom_burst)
          + ".")
    p("")
    p("**`exact` is close to the string.** ")
    if both_h:
        d = [abs(r["exact"]["cents"] - r["modal"]["cents"]) for r in both_h]
        ds = [abs(r["exact"]["slip"] - r["modal"]["slip"]) for r in both_h]
        wf = [r["wf_exact"]["rms_ac"] for r in both_h if r["wf_exact"]]
        n_sharp = sum(r["exact"]["cents"] < r["modal"]["cents"] for r in both_h)
        n_agree = sum(regime_label(r["exact"]) == regime_label(r["modal"]) for r in rows)
        dp = [abs(r["exact"]["cents"] - r["modal"]["cents"]) for r in both_p]
        p(f"Where both play Helmholtz motion ({len(both_h)} points) the pitch agrees within "
          f"{max(d):.2f} cent (`exact` the sharper of the two at {n_sharp} of them), the slip fraction within "
          f"{max(ds):.3f}, and the bridge-force waveform without its mean within {min(wf):.3f}-{max(wf):.3f} rms of "
          f"the peak-to-peak (band-limited to 40 harmonics). Over all {len(both_p)} points where both are periodic "
          f"in the same regime the pitch agrees within {max(dp):.2f} cent"
          + (": the 1-cent target is met wherever both are periodic in the same regime (the surprises below "
             "are where they are not). " if max(dp) < 1 else ". ")
          + f"The regime class agrees at {n_agree} of {len(rows)} points at equal time from rest.")
        dis = [r for r in rows if regime_label(r["exact"]) != regime_label(r["modal"])]
        if dis:
            p("**Surprise (regime):** at " + "; ".join(
                f"mu = {r['mu']}, v0 = {r['v0']}, beta = {r['beta']} `exact` plays {regime_label(r['exact'], True)} "
                f"where the string plays {regime_label(r['modal'], True)}" for r in dis)
              + ". See the table `exact` vs its time step for whether a smaller step changes this.")
        if dtcheck:
            by = {(r["mu"], r["v0"], r["beta"]): r for r in rows}
            groups = {}
            for d_ in dtcheck:
                groups.setdefault((d_["mu"], d_["v0"], d_["beta"]), []).append(d_)
            items, far = [], []
            for pt, ds_ in groups.items():
                r = by.get(pt)
                if r is None:
                    continue
                m_ = r["modal"]
                items.append(f"mu = {pt[0]}, v0 = {pt[1]}, beta = {pt[2]}: "
                             + " / ".join(f"{regime_label(d_['a'])} {cents_cell(d_['a'])}" for d_ in ds_)
                             + f" c at dt / dt/2 / dt/4 (modal {regime_label(m_)} {cents_cell(m_)} c)")
                fine = ds_[-1]
                if (fine["a"]["regime"] == m_["regime"] and np.isfinite(fine["a"]["cents"])
                        and np.isfinite(m_["cents"]) and abs(fine["a"]["cents"] - m_["cents"]) > 1.0):
                    far.append((pt, fine, m_))
            p("`exact` against its step: " + "; ".join(items) + ".")
            for pt, fine, m_ in far:
                prev = groups[pt][-2]["a"] if len(groups[pt]) > 1 else None
                moving = (prev is None or not np.isfinite(prev["cents"])
                          or abs(prev["cents"] - fine["a"]["cents"]) > 0.1)
                first = groups[pt][0]["a"]
                p(f"**Surprise (pitch):** at mu = {pt[0]}, v0 = {pt[1]}, beta = {pt[2]} `exact` at dt/{fine['f']} plays "
                  f"{regime_label(fine['a'])} {fine['a']['cents'] - m_['cents']:+.1f} cents from the string "
                  f"({cents_cell(fine['a'])} vs {cents_cell(m_)} c), "
                  + ("still moving with the step" if moving else
                     f"although its pitch has stopped moving with the step ({cents_cell(prev)} at "
                     f"dt/{groups[pt][-2]['f']})")
                  + ": beyond the 1-cent target"
                  + (f"; at the audio step it plays {regime_label(first)}." if regime_label(first) != regime_label(m_)
                     else "."))
        dcs = [r for r in both_h if r.get("dc")]
        if dcs:
            re_ = [r["dc"]["exact"] / r["dc"]["exact_static"] for r in dcs]
            rm_ = [r["dc"]["modal"] / r["dc"]["modal_static"] for r in dcs]
            dd = [r["wf_exact"]["dc"] for r in dcs if r["wf_exact"]]
            bad = max(abs(x - 1) for x in re_) > 0.05
            near_nut = all(abs(x * (1 - XI) - 1) < 0.05 for x in re_)
            p(("**Surprise (static shape):** " if bad else "Static shape: ")
              + f"the mean bridge force of `exact` is {min(re_):.3f}-{max(re_):.3f} times mu<lambda>(1-xi), the "
              f"static response to its own mean friction (at T = {T_LONG:g}: "
              f"{min(r['dc']['exact_long'] / r['dc']['exact_long_static'] for r in dcs):.3f}-"
              f"{max(r['dc']['exact_long'] / r['dc']['exact_long_static'] for r in dcs):.3f}), where the modal string "
              f"gives {min(rm_):.3f}-{max(rm_):.3f}; the friction means of the two agree within "
              f"{max(abs(r['dc']['exact_static'] / r['dc']['modal_static'] - 1) for r in dcs) * 100:.1f} %, and "
              f"`exact`'s bridge force is offset by {min(dd):+.3f}..{max(dd):+.3f} of the peak-to-peak "
              "(table Waveform, column DC)"
              + ((": the static (DC) part of `exact`'s bridge output is not the string's" + (
                  f"; the ratio is close to 1/(1 - xi) = {1 / (1 - XI):.3f}, as if the nut took no share of the "
                  "static load" if near_nut else "") + ". Inaudible (DC), but an error in the bridge signal.")
                 if bad else "."))
        h1 = {}
        for r in both_h:
            if r["wf_exact"]:
                h1.setdefault(r["beta"], []).append(float(r["wf_exact"]["db"][0]))
        trend = ", ".join(f"{min(v):+.2f}..{max(v):+.2f} dB at beta = {b_}" for b_, v in sorted(h1.items()))
        tilt = [float(r["wf_exact"]["db"][3] - r["wf_exact"]["db"][0]) for r in both_h if r["wf_exact"]]
        dunc = [float(np.max(np.abs(u["wf"]["db"][:4]))) for u in unc if u["wf"]]
        mean_h1 = float(np.mean([x for v in h1.values() for x in v]))
        p(f"Bridge-force level: `exact` − modal at harmonic 1 is {trend} at the Helmholtz points "
          f"(mean {mean_h1:+.2f} dB); h4 − h1 of that difference is {min(tilt):+.2f}..{max(tilt):+.2f} dB. "
          + (f"The modal level is converged (N = {COARSE[0]} vs {REF[0]}: h1..h4 differ by <= {max(dunc):.2f} dB, "
             "table at the end; a separate check, not re-run by this script, found the h1 level the same to "
             "0.01 dB at N = 1600, dt = 1/8000 and at N = 800, dt = 1/2000)" if dunc else "")
          + ", and `exact`'s own dependence on its step is in the table `exact` vs its time step below.")
    if unc:
        dc = [u["coarse"]["cents"] - u["ref"]["cents"] for u in unc
              if np.isfinite(u["coarse"]["cents"]) and np.isfinite(u["ref"]["cents"])]
        if dc:
            p(f"The modal reference itself moves by {min(dc):+.2f} to {max(dc):+.2f} cents from N = {COARSE[0]} to "
              f"N = {REF[0]} (slip by <= {max(abs(u['coarse']['slip'] - u['ref']['slip']) for u in unc):.3f}); "
              "in a separate check (not re-run here; window [60, 100]) at mu = 0.8, v0 = 0.1, beta = 0.01 it "
              "spans +1.58..+1.78 cents over N = 400..1600 and N dt = 0.2..0.4 (the DESIGN's +1.4..+1.8): "
              "differences between `exact` and the modal string below ~0.2-0.3 cent are within the "
              "reference's own uncertainty.")
    p("")
    if multi:
        dsp = [abs(r["exact"].get("split", math.nan) - r["modal"].get("split", math.nan)) for r in multi]
        dsl = [abs(r["exact"]["slip"] - r["modal"]["slip"]) for r in multi]
        follows = all(np.isfinite(dsp)) and max(dsp) < 0.02 and max(dsl) < 0.01
        p("**Double slip: `exact` follows the string.** " if follows else
          "**Double slip is where `exact` and the string part.** ")
        dp = [abs(r["exact"]["cents"] - r["modal"]["cents"]) for r in multi if r["exact"]["m"] == r["modal"]["m"]
              and r["exact"]["regime"] == "multi_slip"]
        p(f"At the {len(multi)} points where the string plays two releases per period both models are in the same "
          "regime at equal time from rest" + (f" with the same period (within {max(dp):.2f} cent)" if dp else "")
          + ", but the position of the second release in the period (split = shorter interval / period) is only "
          "weakly determined and can drift for hundreds of time units (compare the `exact@600` column). "
          "The two models' motions in detail:")
        p("")
        p(f"| mu | v0 | beta | split exact/modal | split exact@{T_LONG:g} | slip exact/modal | "
          "h1 exact − modal (dB) | wave rms bl40 |")
        p("|---:|---:|---:|---:|---:|---:|---:|---:|")
        sp = (lambda a_: f"{a_['split']:.2f}" if "split" in a_ else "—")
        for r in multi:
            e, m_ = r["exact"], r["modal"]
            w = r["wf_exact"]
            p(f"{key(r)} {sp(e)}/{sp(m_)} | {sp(r['exact_long'])} | "
              f"{fmt(e['slip'], '.3f')}/{fmt(m_['slip'], '.3f')} | {fmt(w['db'][0], '+.1f') if w else '—'} | "
              f"{fmt(w['rms_bl'], '.3f') if w else '—'} |")
        p("")
        p("A split near 0.5 is nearly an octave (the odd harmonics vanish, so h1 is then a near-null and its dB "
          "difference is of a small quantity). The modal split is resolution-independent where checked (mu = 0.5, v0 = 0.2: "
          "0.40 at N = 800 at t = 240, and at N = 400 through t = 560, a separate check); `exact`'s dependence on "
          "its step is in the table `exact` vs its time step.")
    if longrun:
        for lr in longrun:
            e, m_ = lr["exact"], lr["modal"]
            same = regime_label(e) == regime_label(m_)
            p(f"{'' if same else '**Surprise (regime):** '}at mu = {lr['mu']}, v0 = {lr['v0']}, beta = {lr['beta']}, "
              f"continued to T = {lr['T']:g}: `exact` {regime_label(e, True)} ({cents_cell(e)} c, slip "
              f"{fmt(e['slip'], '.3f')}), modal string (N = {COARSE[0]}) {regime_label(m_, True)} "
              f"({cents_cell(m_)} c, slip {fmt(m_['slip'], '.3f')})"
              + (f" -- at T = {T_MODAL:g} the two agreed; by T = {lr['T']:g} they are in different regimes."
                 if not same else "."))
    p("")
    p("Nothing was tuned: the ROM's distance from the string is the result, and `exact` is the instrument.")
    return L


def write_doc(rows, unc, longrun, dtcheck, cmd, runtime, out, version='', grid=None, grid_before=None,
              limits=()):
    L = []
    p = L.append
    p("# ROM vs exact vs the full string")
    p("")
    p("Generated by `benchmarks/rom_vs_string.py`; regenerate (from the repository root) with")
    p("")
    p("```")
    p(cmd)
    p("```")
    p("")
    p(f"(runtime {runtime / 60:.1f} min on one core; code: {version}). Bowing from rest at constant `v0`, `xi = {XI}`, "
      "hyperbolic friction `r = 0.5`, `v_c = 0.05`, `Gamma = 0`. Models: `rom` and `exact` from "
      f"`bowsynth.engine.simulate` at the audio step `dt = 2*{F0:g}/{FS:g} = {DT_AUDIO:.6f}`; "
      f"`modal` = `bowsynth.reference.modal_string` with N = {REF[0]}, dt = 1/{1 / REF[1]:.0f} "
      "(the full-string reference). Definitions are in the script's docstring; in short:")
    p("")
    p(f"* `exact` and `modal` are measured in the window `[T - {W:g}, T]` with `T = {T_MODAL:g}` (equal time "
      f"from rest; near the thresholds transients last hundreds of time units). `exact@{T_LONG:g}` is the same "
      f"run continued to `T = {T_LONG:g}`. `rom` runs to `max({T_LONG:g}, 8/beta)` (its first release waits "
      f"~1/beta) and is measured over its last {W_ROM:g} time units.")
    p("* cents: `1200 log2(m P / P0)`, `P0 = 2/sqrt(1-beta^2)`, `P` the motion period from the releases, "
      "`m = round(P0/P)` (m = 2: the motion repeats twice per nominal period); positive = flat. "
      "`burst`: median (range) of the release spacings inside the bursts.")
    p("* slip: fraction of the time spent slipping (release to next capture).")
    p("* regime: helmholtz (one release per period, period within 10 % of P0) / multi_slip (n releases per "
      "nominal period; split = shorter release interval / period) / bursting (trains of releases separated by "
      f"stick phases > {BURST_GAP:g} P0) / aperiodic (release-spacing spread > 1e-3) / sliding / silent. "
      "Note `rom`'s 'helmholtz' is the definition's (one release per period near 2), not Helmholtz motion: "
      "its slip fraction shows the difference. Modal events are debounced over 4/N (Gibbs blips).")
    p("")
    L += summary(rows, unc, longrun, dtcheck)
    p("")

    p("## Pitch (cents, positive = flat)")
    p("")
    p(f"| mu | v0 | beta | rom | exact | modal | exact − modal | exact@{T_LONG:g} | modal settled? |")
    p("|---:|---:|---:|---:|---:|---:|---:|---:|:---|")
    for r in rows:
        e, m = r["exact"], r["modal"]
        dd = e["cents"] - m["cents"] if (e["m"] == m["m"] and e["regime"] == m["regime"]) else math.nan
        prev = r["modal_prev"]
        st = "yes" if settled(m, prev) else f"no (window before: {regime_label(prev)} {cents_cell(prev)})"
        p(f"{key(r)} {cents_cell(r['rom'])} | {cents_cell(e)} | {cents_cell(m)} | {fmt(dd)} | "
          f"{cents_cell(r['exact_long'])} | {st} |")
    p("")

    p("## Slip fraction")
    p("")
    p(f"| mu | v0 | beta | rom | exact | modal | exact − modal | exact@{T_LONG:g} |")
    p("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        e, m = r["exact"], r["modal"]
        p(f"{key(r)} {fmt(r['rom']['slip'], '.3f')} | {fmt(e['slip'], '.3f')} | "
          f"{fmt(m['slip'], '.3f')} | {fmt(e['slip'] - m['slip'], '+.3f')} | "
          f"{fmt(r['exact_long']['slip'], '.3f')} |")
    p("")

    p("## Regime")
    p("")
    p(f"| mu | v0 | beta | rom | exact | modal | agree (exact/modal) | exact@{T_LONG:g} | rom first release |")
    p("|---:|---:|---:|:---|:---|:---|:---|:---|---:|")
    for r in rows:
        e, m = r["exact"], r["modal"]
        agree = "yes" if regime_label(e) == regime_label(m) else "**no**"
        p(f"{key(r)} {regime_label(r['rom'], True)} | {regime_label(e, True)} | "
          f"{regime_label(m, True)} | {agree} | {regime_label(r['exact_long'], True)} | "
          f"{fmt(r['rom_first_release'], '.1f')} |")
    p("")
    if longrun:
        p(f"Long-run check (modal at N = {COARSE[0]}, dt = 1/{1 / COARSE[1]:.0f}, both measured in the last {W:g} "
          "time units):")
        p("")
        p("| mu | v0 | beta | T | exact | modal | exact cents | modal cents | exact slip | modal slip |")
        p("|---:|---:|---:|---:|:---|:---|---:|---:|---:|---:|")
        for lr in longrun:
            e, m = lr["exact"], lr["modal"]
            p(f"{key(lr)} {lr['T']:g} | {regime_label(e, True)} | {regime_label(m, True)} | {cents_cell(e)} | "
              f"{cents_cell(m)} | {fmt(e['slip'], '.3f')} | {fmt(m['slip'], '.3f')} |")
        p("")

    p("## Waveform: bridge force over one steady period, vs modal")
    p("")
    p("Aligned at a release, each model on its own period, normalised by the modal peak-to-peak; "
      "`bl40` = both band-limited to harmonics 1..40 (the unfiltered max is dominated by the corners: "
      "Gibbs ripple of the N-mode string, sub-sample smearing of `exact`). Only where both are periodic.")
    p("")
    p("`DC` = difference of the means (static shape) over the period; `AC` = the bl40 difference without it. "
      "`static`: mean bridge force / mu<lambda>(1-xi), the static response to the mean friction (1 for a "
      "consistent static shape).")
    p("")
    p("| mu | v0 | beta | exact rms | exact max | exact rms bl40 | exact DC | exact AC rms bl40 | exact AC max bl40 | "
      f"static exact | static exact@{T_LONG:g} | static modal | rom rms bl40 | rom AC rms bl40 |")
    p("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        we, wr = r["wf_exact"], r["wf_rom"]
        g = (lambda w, k_, f_=".3f": fmt(w[k_], f_) if w else "—")
        dc = r.get("dc")
        st = ((lambda a_, b_: f"{dc[a_] / dc[b_]:.3f}") if dc else (lambda a_, b_: "—"))
        p(f"{key(r)} {g(we, 'rms')} | {g(we, 'max')} | {g(we, 'rms_bl')} | {g(we, 'dc', '+.3f')} | "
          f"{g(we, 'rms_ac')} | {g(we, 'max_ac')} | {st('exact', 'exact_static')} | "
          f"{st('exact_long', 'exact_long_static')} | {st('modal', 'modal_static')} | "
          f"{g(wr, 'rms_bl')} | {g(wr, 'rms_ac')} |")
    p("")

    p("## Harmonic amplitudes of the bridge force: exact − modal (dB), harmonics 1..10")
    p("")
    p("| mu | v0 | beta | " + " | ".join(f"h{k}" for k in range(1, N_HARM + 1)) + " |")
    p("|---:|---:|---:|" + "---:|" * N_HARM)
    for r in rows:
        we = r["wf_exact"]
        cells = ([fmt(x, "+.2f") + ("°" if h < NULL_DB * we["h_ref"][0] else "")
                  for x, h in zip(we["db"], we["h_ref"])] if we else ["—"] * N_HARM)
        p(f"{key(r)} " + " | ".join(cells) + " |")
    p("")
    p("° = the modal string's harmonic is more than 20 dB below its fundamental (a near-null: "
      "with xi = 0.2 Helmholtz motion has no 5th and 10th harmonic), so the dB difference is of a small quantity. "
      "In the multi_slip rows compare the splits (table Regime): a split near 0.5 makes the odd harmonics "
      "near-nulls.")
    p("")
    p("## Harmonic amplitudes: rom − modal (dB), harmonics 1..5")
    p("")
    p("| mu | v0 | beta | h1 | h2 | h3 | h4 | h5 |")
    p("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        wr = r["wf_rom"]
        cells = ([fmt(x, "+.1f") + ("°" if h < NULL_DB * wr["h_ref"][0] else "")
                  for x, h in zip(wr["db"][:5], wr["h_ref"][:5])] if wr else ["—"] * 5)
        p(f"{key(r)} " + " | ".join(cells) + " |")
    p("")

    if dtcheck:
        p("## `exact` vs its time step")
        p("")
        p(f"`exact` at the audio step dt and at dt/2, dt/4 (same window `[{T_MODAL - W:g}, {T_MODAL:g}]`); "
          "h1 is the fundamental's level against the modal string of the main table.")
        p("")
        p("| mu | v0 | beta | step | regime | cents | slip | h1 − modal (dB) |")
        p("|---:|---:|---:|:---|:---|---:|---:|---:|")
        for d_ in dtcheck:
            a_ = d_["a"]
            p(f"{key(d_)} dt/{d_['f']} | {regime_label(a_, True)} | {cents_cell(a_)} | {fmt(a_['slip'], '.3f')} | "
              f"{fmt(d_['h1'], '+.2f')} |")
        p("")

    p(f"## Uncertainty of the modal reference (N = {COARSE[0]}, dt = 1/{1 / COARSE[1]:.0f} vs "
      f"N = {REF[0]}, dt = 1/{1 / REF[1]:.0f})")
    p("")
    p("| mu | v0 | beta | regime N400 | regime N800 | cents N400 | cents N800 | Δcents | slip N400 | slip N800 | "
      "Δslip | blips N400/N800 | wave rms bl40 | Δh1..h4 (dB) |")
    p("|---:|---:|---:|:---|:---|---:|---:|---:|---:|---:|---:|---:|---:|:---|")
    for u in unc:
        a, b = u["coarse"], u["ref"]
        p(f"{key(u)} {regime_label(a)} | {regime_label(b)} | {fmt(a['cents'])} | "
          f"{fmt(b['cents'])} | {fmt(a['cents'] - b['cents'])} | {fmt(a['slip'], '.3f')} | {fmt(b['slip'], '.3f')} | "
          f"{fmt(a['slip'] - b['slip'], '+.3f')} | {u['blips_coarse']}/{u['blips_ref']} | "
          f"{fmt(u['wf']['rms_bl'], '.3f') if u['wf'] else '—'} | "
          f"{' '.join(fmt(x, '+.2f') for x in u['wf']['db'][:4]) if u['wf'] else '—'} |")
    p("")
    if grid is not None:
        grid_section(p, grid, grid_before)
    if limits:
        limits_section(p, limits)
    Path(out).write_text("\n".join(L) + "\n")


def grid_section(p, grid, before=None):
    """The exact-vs-string grid of benchmarks/exact_grid.py (rows from its --json file)."""
    from exact_grid import dcents, label, summary
    rows = grid["rows"]
    old = {}
    if before is not None:
        old = {(r["mu"], r["v0"], r["xi"], r["beta"], r["law"]): r for r in before["rows"]}
    s = summary(rows)
    p("## `exact` over bow positions, dampings and friction laws (issue 11)")
    p("")
    p("Generated by `benchmarks/exact_grid.py` (`PYTHONPATH=. python3 benchmarks/exact_grid.py --jobs 2 --json "
      "benchmarks/results_exact_grid.json`, "
      f"{grid['summary']['runtime_s'] / 60:.0f} min on two cores), read in by `rom_vs_string.py --grid` (the command above). "
      "Each point bowed from rest at constant controls, `exact` at the audio step, the modal string "
      f"with N = {grid['ref'][0]}, dt = 1/{1 / grid['ref'][1]:.0f}; both measured in [{grid['T'] - grid['W']:g}, "
      f"{grid['T']:g}]. Laws: hyperbolic r = 0.5, vc = 0.05; exponential r = 0.3, vc = 0.1; hyperbolic "
      "r = 0.7, vc = 0.02. Bow forces: the middle of Schelleng's range (geometric mean of "
      "`experiments.schelleng_limits`) and mu = 0.8 at v0 = 0.1, a slower bow (v0 = 0.05), and "
      "double-slip points. Δ = exact - string in cents, where both are in the same regime"
      + (" (`before`: the delays at the damped speed w', before the undamped speed of issue 11 item 1, same grid)." if old else "."))
    p("")
    p(f"* Helmholtz points (string in Helmholtz motion, same regime): {s['helmholtz_n']}, |Δ| median "
      f"{s['helmholtz_median']:.2f}, worst {s['helmholtz_worst']:.2f} cents.")
    p(f"* Multiple-slip points (same regime and period): {s['multi_n']}, worst |Δ| {s['multi_worst']:.2f} cents.")
    p(f"* Regime or period differs from the string's: {s['mismatches']} of {len(rows)}.")
    if old:
        so = summary(before["rows"])
        p(f"* Before: Helmholtz {so['helmholtz_n']} points, median {so['helmholtz_median']:.2f}, worst "
          f"{so['helmholtz_worst']:.2f} cents; multiple slip {so['multi_n']}, worst {so['multi_worst']:.2f} cents; "
          f"{so['mismatches']} regime mismatches.")
    p("")
    p("| mu | v0 | xi | beta | law | string | exact | string cents | exact cents | Δ cents |"
      + (" before: exact | before: Δ cents |" if old else ""))
    p("|---:|---:|---:|---:|:---|:---|:---|---:|---:|---:|" + (":---|---:|" if old else ""))
    for r in rows:
        e, m = r["exact"], r["modal"]
        line = (f"| {r['mu']:g} | {r['v0']:g} | {r['xi']:g} | {r['beta']:g} | {r['law']} | {label(m)} | {label(e)} | "
                f"{fmt(m['cents'])} | {fmt(e['cents'])} | {fmt(dcents(r))} |")
        if old:
            o = old.get((r["mu"], r["v0"], r["xi"], r["beta"], r["law"]))
            line += f" {label(o['exact']) if o else '—'} | {fmt(dcents(o)) if o else '—'} |"
        p(line)
    p("")


def limits_section(p, limits):
    """The modal string refined (benchmarks/reference_convergence.py --json files, (path, data))."""
    p("## How converged the reference is (the modal string refined)")
    p("")
    p("Generated by `benchmarks/reference_convergence.py` (files: "
      + ", ".join(f"`{path}`" for path, _ in limits) + "). The modal string is first order in dt and "
      "rounds a corner over about 1/N, so at strong damping its own pitch error is as large as the "
      "differences looked for. Each point is run again at N = 1600, dt = 1/8000 and N = 3200, "
      "dt = 1/16000 (N dt = 0.2 throughout); `limit` is the Richardson extrapolation with the order "
      "observed from the three levels (clipped to [0.5, 2]; 1 where the differences do not give one). "
      "Δ800 = exact - string at N = 800 (the grid's Δ), Δlim = exact - limit, in cents.")
    p("")
    for path, data in limits:
        regimes = {"helmholtz": "Helmholtz", "multi_slip": "multiple slip"}[data["regime"]]
        for beta in sorted({r["beta"] for r in data["rows"]}):
            rows = [r for r in data["rows"] if r["beta"] == beta]
            dl = [r["dlimit"] for r in rows if math.isfinite(r["dlimit"])]
            d8 = [r["d800"] for r in rows]
            p(f"* `{Path(path).name}`, beta {beta:g}, {regimes}: {len(rows)} point{'s' if len(rows) > 1 else ''}; |Δ800| worst "
              f"{max(map(abs, d8)):.2f}, {sum(abs(x) <= 0.2 for x in d8)} within 0.2; "
              + (f"|Δlim| worst {max(map(abs, dl)):.2f}, {sum(abs(x) <= 0.2 for x in dl)} of {len(dl)} within 0.2, "
                 f"{sum(abs(x) <= 1.0 for x in dl)} within 1, mean Δlim {sum(dl) / len(dl):+.2f}; the N = 800 string is "
                 f"up to {max(abs(r['n800'] - r['limit']) for r in rows if math.isfinite(r['limit'])):.2f} cents "
                 "from the limit." if dl else "no limit (the finer levels changed regime)."))
    p("")
    p("| mu | v0 | xi | beta | law | N=800 | N=1600 | N=3200 | order | limit | exact | Δ800 | Δlim |")
    p("|---:|---:|---:|---:|:---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for _, data in limits:
        for r in data["rows"]:
            p(f"| {r['mu']:g} | {r['v0']:g} | {r['xi']:g} | {r['beta']:g} | {r['law']} | {fmt(r['n800'])} | "
              f"{fmt(r['n1600'])} | {fmt(r['n3200'])} | {fmt(r['order'])} | {fmt(r['limit'])} | "
              f"{fmt(r['exact'])} | {fmt(r['d800'])} | {fmt(r['dlimit'])} |")
    p("")


def code_version():
    """git HEAD of the repository and whether bowsynth/ has uncommitted changes."""
    import subprocess
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "bowsynth"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"git {head}" + (" + uncommitted changes in bowsynth/" if dirty else "")


def source_hash():
    """Hash of the bowsynth sources (to detect edits during a run)."""
    import hashlib
    h = hashlib.sha1()
    for f in sorted((Path(__file__).resolve().parents[1] / "bowsynth").rglob("*.py")):
        h.update(f.read_bytes())
    return h.hexdigest()


def grid_flags(args):
    """The command line's --grid / --grid-before / --grid-limits part, as given."""
    return (f" --grid {args.grid}" if args.grid else "") + \
        (f" --grid-before {args.grid_before}" if args.grid_before else "") + \
        "".join(f" --grid-limits {f}" for f in args.grid_limits or ())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3-point grid, no long-run check")
    ap.add_argument("--out", default=None, help="markdown output (default docs/rom-vs-string.md; "
                    "none with --quick)")
    ap.add_argument("--save", default=None, help="pickle the measured rows (without signals) here")
    ap.add_argument("--load", default=None, help="write the doc from rows pickled by --save (no runs)")
    ap.add_argument("--grid", default=None, help="rows of benchmarks/exact_grid.py --json: add its section")
    ap.add_argument("--grid-before", default=None, help="the same grid measured with older code (a column)")
    ap.add_argument("--grid-limits", action="append", default=None,
                    help="benchmarks/reference_convergence.py --json files: add the refined reference's section")
    args = ap.parse_args(argv)
    limits = [(f, json.loads(Path(f).read_text())) for f in args.grid_limits or ()]
    exact_grid = json.loads(Path(args.grid).read_text()) if args.grid else None
    grid_before = json.loads(Path(args.grid_before).read_text()) if args.grid_before else None
    default_out = str(Path(__file__).resolve().parents[1] / "docs" / "rom-vs-string.md")
    if args.load:
        import pickle
        with open(args.load, "rb") as fh:
            rows, unc, longrun, dtcheck, runtime, cmd, version = pickle.load(fh)
        cmd = cmd.split(" --grid")[0] + grid_flags(args)
        out = args.out or default_out
        write_doc(rows, unc, longrun, dtcheck, cmd, runtime, out, version, exact_grid, grid_before, limits)
        print("wrote", out)
        return rows, unc, longrun
    grid = GRID_QUICK if args.quick else GRID_FULL
    ugrid = UNCERTAINTY_QUICK if args.quick else UNCERTAINTY_FULL
    lgrid = [] if args.quick else LONGRUN_FULL
    out = args.out or (None if args.quick else default_out)
    version = code_version()
    src0 = source_hash()
    tic = time.perf_counter()
    rows = []
    for mu, v0, beta in grid:
        r = measure_point(mu, v0, beta)
        rows.append(r)
        e, m, ro = r["exact"], r["modal"], r["rom"]
        print(f"mu={mu} v0={v0} beta={beta}: rom {regime_label(ro, True)} {cents_cell(ro)}c "
              f"slip {fmt(ro['slip'], '.3f')} | exact {regime_label(e, True)} {cents_cell(e)}c "
              f"slip {fmt(e['slip'], '.3f')} | modal {regime_label(m, True)} {cents_cell(m)}c "
              f"slip {fmt(m['slip'], '.3f')} blips {r['modal_blips']} | "
              f"exact@long {regime_label(r['exact_long'])} {cents_cell(r['exact_long'])}c | "
              f"t {r['t_engine']:.1f}+{r['t_modal']:.1f}s", flush=True)
    unc = []
    by_point = {(r["mu"], r["v0"], r["beta"]): r for r in rows}
    for mu, v0, beta in ugrid:
        t, k, tt, fb, nb, _ = run_modal(mu, v0, beta, T_MODAL, *COARSE)
        ref = by_point[(mu, v0, beta)]
        u = dict(mu=mu, v0=v0, beta=beta, coarse=analyse(t, k, beta, T_MODAL), ref=ref["modal"],
                 blips_coarse=nb, blips_ref=ref["modal_blips"])
        u["wf"] = waveform_stats(tt, fb, u["coarse"], *ref["modal_sig"], ref["modal"])
        unc.append(u)
        print(f"uncertainty mu={mu} v0={v0} beta={beta}: N400 {regime_label(u['coarse'])} "
              f"{fmt(u['coarse']['cents'])}c slip {fmt(u['coarse']['slip'], '.3f')}", flush=True)
    longrun = []
    for mu, v0, beta, T in lgrid:
        t, k, _, _, _, _ = run_modal(mu, v0, beta, T, *COARSE)
        et, ek, _, _, _ = run_engine("exact", mu, v0, beta, T)
        lr = dict(mu=mu, v0=v0, beta=beta, T=T, exact=analyse(et, ek, beta, T), modal=analyse(t, k, beta, T))
        longrun.append(lr)
        print(f"long run mu={mu} v0={v0} beta={beta} T={T}: exact {regime_label(lr['exact'], True)} "
              f"modal {regime_label(lr['modal'], True)}", flush=True)
    dtcheck = []
    for mu, v0, beta in ([] if args.quick else DTCHECK_FULL):
        ref = by_point.get((mu, v0, beta))
        for f in (1, 2, 4):
            r = simulate("exact", params(mu, v0, beta), T_MODAL, dt=DT_AUDIO / f, outputs=["bridge_force"])
            t, k = events_of(r)
            a_ = analyse(t, k, beta, T_MODAL)
            w = waveform_stats(r.t, r.signals["bridge_force"], a_, *ref["modal_sig"], ref["modal"]) if ref else None
            dtcheck.append(dict(mu=mu, v0=v0, beta=beta, f=f, a=a_, h1=float(w["db"][0]) if w else math.nan))
        print(f"dt check mu={mu} v0={v0} beta={beta}: " + ", ".join(
            f"dt/{d_['f']} {fmt(d_['a']['cents'])}c {fmt(d_['a']['slip'], '.3f')}" for d_ in dtcheck[-3:]), flush=True)
    runtime = time.perf_counter() - tic
    print(f"total {runtime:.0f} s")
    if source_hash() != src0:
        version += " (WARNING: bowsynth/ changed during the run; re-run)"
        print("WARNING: bowsynth/ sources changed during the run", file=sys.stderr)
    cmd = "PYTHONPATH=. python3 benchmarks/rom_vs_string.py" + (" --quick" if args.quick else "") + grid_flags(args)
    if args.save:
        import pickle
        strip = [{k_: v for k_, v in r.items() if not k_.endswith("_sig")} for r in rows]
        with open(args.save, "wb") as fh:
            pickle.dump((strip, unc, longrun, dtcheck, runtime, cmd, version), fh)
    if out:
        write_doc(rows, unc, longrun, dtcheck, cmd, runtime, out, version, exact_grid, grid_before, limits)
        print("wrote", out)
    return rows, unc, longrun


if __name__ == "__main__":
    main()
