"""Pitch-flattening and hysteresis experiments: parameter sweeps, regime maps, attacks.

Four sweeps (CLI ``bowsynth sweep KIND``, Python :func:`run_sweep`):

``flattening``  one parameter over a grid, each point its own run (default ``--start helmholtz``);
``hysteresis``  a slow staircase up and back down with the state carried from step to step
                (continuation), both branches (``direction`` up/down) and the loop: thresholds,
                width, area;
``map``         two parameters on a grid: the regime map (Schelleng diagram) with Schelleng's
                bow-force limits (:func:`schelleng_limits`);
``attack``      the bow from rest with constant acceleration and force, each point labelled by
                its time to Helmholtz motion (Guettler diagram, :func:`guettler_label`).

Models: ``exact`` and ``rom`` (:class:`bowsynth.engine.Voice`), ``reference`` (the modal
string :func:`bowsynth.reference.modal_string`, N modes, slow: use it on few points).

Starting from Helmholtz motion (``--start helmholtz``), each point from its own parameters:

* ``exact`` (Gamma = 0): the ideal Helmholtz motion written into the delay lines
  (:func:`write_helmholtz_exact`: the travelling corner plus the static deflection under the
  slipping friction force, mid-stick); lossless, it then repeats exactly (period 2, stick
  fraction 1 - xi, tested);
* ``reference``: the same motion written into the modal state (:func:`helmholtz_modal_state`);
* ``rom`` and ``exact`` with Gamma > 0: a **pre-roll** (their state is not written directly):
  from rest at the point's own ``v0, xi, beta`` and friction law with the anchor force
  ``mu_a = ANCHOR * mu_max`` (a fraction of Schelleng's maximum), held ``PREROLL`` time units
  (rom: at least 8 / beta, its first release waits ~1/beta), then ``mu`` moved geometrically
  to the point's value over ``RAMP``.  The column ``start_ok`` says whether the pre-roll had
  reached the ``helmholtz`` label (for the rom: one release per period).

Points are independent: a local process pool (``jobs``) or a Dask distributed scheduler
(``scheduler``: its address); rows are appended to the CSV as points finish and
``resume`` skips the points already there.
"""
from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import Analysis, analyze, analyze_arrays, debounce, period0
from .errors import InputFileError, ParameterError
from .validate import integer
from .wavio import _jsonable

SWEEPS = ("flattening", "hysteresis", "map", "attack")
MODELS = ("exact", "rom", "reference")
STARTS = ("helmholtz", "rest")
LAWS = ("coulomb", "hyperbolic", "exponential")
DIMLESS = ("mu", "v0", "xi", "beta", "Gamma", "ratio", "vc")
PHYSICAL = {"force": "N", "speed": "m/s", "position": "fraction"}
DEFAULT_PARAMS = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, Gamma=0.0)
DEFAULT_FRICTION = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
DEFAULT_F0 = 220.0
ANCHOR = 0.4          # pre-roll force as a fraction of Schelleng's maximum
PREROLL = 40.0        # pre-roll hold (dimensionless time: 20 periods)
RAMP = 20.0           # geometric ramp of mu from the anchor to the point
ANALYSIS_FIELDS = ("regime", "period", "period_audio", "f0_hz", "cents", "cents_nl", "stick_fraction",
                   "slips_per_period", "amplitude", "time_to_steady", "motion_releases", "n_releases")
GUETTLER = ("perfect", "acceptable", "choked", "multiple", "raucous")


# ---------------------------------------------------------------------------
# configuration

@dataclass
class Config:
    """Everything a point needs besides its own parameter values (picklable)."""

    kind: str
    model: str = "exact"
    base: dict = field(default_factory=lambda: dict(DEFAULT_PARAMS))
    friction: Any = field(default_factory=lambda: dict(DEFAULT_FRICTION))
    start: str = "helmholtz"
    duration: float = 120.0
    window: float = 40.0
    fs: float = 48000.0
    f0_hz: float = DEFAULT_F0
    n_modes: int = 400
    ref_dt: float = 1.0 / 2000
    hold: float = 40.0
    attack_s: float = 0.25
    preset: str | None = None
    scales: dict | None = None      # instrument preset: T0, c, mu_per_force, Z0, L

    @property
    def dt(self) -> float:
        return 2.0 * self.f0_hz / self.fs


def _law(friction):
    from .friction import friction_law
    return friction_law(friction)


def schelleng_limits(v0, xi, beta, friction):
    """Schelleng's bow-force limits in this model's dimensionless form: (mu_max, mu_min).

    Schelleng (1973), in newtons: ``F_max = 2 Z0 v_b / (b (mu_s - mu_d))`` and
    ``F_min = Z0^2 v_b / (2 R b^2 (mu_s - mu_d))``, b = bow-bridge distance / length (this
    model's ``xi``; DESIGN's beta is the damping), R the bridge's resistance.  Here Z0 = T0/c = 1
    and mu = mu_s F_N / T0, so mu_s F_max / T0 = 2 v0 / (xi (1 - phi)) with
    ``phi = mu_d / mu_s`` taken at the Helmholtz slip speed ``v0 / xi`` (hyperbolic,
    exponential) or r.  R: a resistive termination reflects (R - Z0)/(R + Z0) per round trip
    (period 2), the modal damping decays the fundamental by exp(-2 pi beta) in that time; equal
    at the fundamental, ``R = (1 + e^{-2 pi beta}) / (1 - e^{-2 pi beta})`` (~ 1/(pi beta)),
    hence ``mu_min = v0 / (2 R xi^2 (1 - phi))``.  Coulomb (phi = 1): no limits (inf, inf).
    """
    law = _law(friction)
    drop = 1.0 - float(law.phi(abs(v0) / xi))
    if drop <= 0:
        return math.inf, math.inf
    R = bridge_resistance(beta)
    return 2.0 * abs(v0) / (xi * drop), abs(v0) / (2.0 * R * xi * xi * drop)


def bridge_resistance(beta):
    """R / Z0 of the resistive bridge that loses, per round trip, what modal damping beta loses
    at the fundamental (see :func:`schelleng_limits`)."""
    g = math.exp(-2.0 * math.pi * beta)
    return (1.0 + g) / (1.0 - g) if beta > 0 else math.inf


# ---------------------------------------------------------------------------
# parameters: names, presets, physical units

def resolve(cfg: Config, values: dict) -> tuple[dict, dict]:
    """Point values (dimensionless or physical names) -> (engine params, CSV parameter columns)."""
    p = dict(cfg.base)
    fr = cfg.friction
    fr = dict(fr) if isinstance(fr, dict) else fr
    extra = {}
    for k, v in values.items():
        if k in ("mu", "v0", "xi", "beta", "Gamma"):
            p[k] = float(v)
        elif k in ("ratio", "vc"):
            if not isinstance(fr, dict):
                raise ParameterError(f"{k} is a key of the hyperbolic/exponential law, not of coulomb")
            fr[k] = float(v)
        elif k in PHYSICAL or k == "accel":
            if k == "accel":
                extra["accel"] = float(v)
                continue
            if cfg.scales is None:
                raise ParameterError(f"parameter {k!r} ({PHYSICAL[k]}) needs an instrument preset (--preset); "
                                     f"dimensionless names: {', '.join(DIMLESS)}")
            s = cfg.scales
            if k == "force":
                p["mu"] = float(v) * s["mu_per_force"]
            elif k == "speed":
                p["v0"] = float(v) / s["c"]
            else:
                p["xi"] = float(v)
        else:
            raise ParameterError(f"unknown parameter {k!r}; valid: {', '.join(DIMLESS)}"
                                 + (f", {', '.join(PHYSICAL)}" if cfg.scales else "")
                                 + (", accel" if cfg.kind == "attack" else ""))
    p["friction"] = fr
    if cfg.scales is not None and cfg.model != "rom":
        p["Gamma"] = 0.0             # instrument presets: EA is for the rom only (Preset.engine_params)
    from .params import StringParams
    StringParams.from_mapping(p)               # validate (one clear error)
    cols = {k: p[k] for k in ("mu", "v0", "xi", "beta", "Gamma")}
    cols["ratio"] = fr["ratio"] if isinstance(fr, dict) else 1.0
    cols["vc"] = fr["vc"] if isinstance(fr, dict) else math.inf
    if cfg.scales is not None:
        s = cfg.scales
        cols["force_N"] = p["mu"] / s["mu_per_force"]
        cols["speed_m_s"] = p["v0"] * s["c"]
        cols["position"] = p["xi"]
    if "accel" in extra:
        a = extra["accel"]
        if not (a > 0 and math.isfinite(a)):
            raise ParameterError(f"accel = {a!r} must be > 0")
        cols["accel"] = a
        # dimensionless bow acceleration: (a / c) per unit of dimensionless time (1 / (2 f0) s)
        p["accel"] = a / (s["c"] * 2.0 * cfg.f0_hz) if cfg.scales is not None else a
    return p, cols


# ---------------------------------------------------------------------------
# runs

def helmholtz_modal_state(mu, v0, xi, friction, n_modes, phase=0.5):
    """Modal state (q, qdot) of the ideal Helmholtz motion, for ``modal_string(q0=, p0=)``.

    The string (u = sum q_k sin(k pi x), bridge x = 0, bow xi) carries one corner on the
    parabolic envelope u = +-C x_c (1 - x_c), C = v0 / xi, moving at speed 1: towards the bridge
    on the upper branch (u_t = C x on the bridge side of the corner, -C (1 - x) beyond it), so
    the bow point moves with the bow (v0) while the corner is beyond it and at -v0 (1 - xi)/xi
    while it is between bow and bridge (slip).  Plus the static deflection of the constant
    slipping friction force F = mu phi(v0 / xi) (a tent with slope jump F at xi).  ``phase``:
    the corner at x_c = phase * xi, moving to the bridge (mid-slip).  Projections (closed form):
    q_k = 2 [H sin(k pi x_c) / (x_c (1 - x_c)) + F sin(k pi xi)] / (k pi)^2, H = C x_c (1 - x_c);
    p_k = -2 C cos(k pi x_c) / (k pi).
    """
    k = np.arange(1, n_modes + 1)
    kp = k * math.pi
    C = v0 / xi
    xc = phase * xi
    F = mu * float(_law(friction).phi(abs(v0) / xi)) * math.copysign(1.0, v0)
    H = C * xc * (1.0 - xc)
    q = 2.0 * (H * np.sin(kp * xc) / (xc * (1.0 - xc)) + F * np.sin(kp * xi)) / kp ** 2
    p = -2.0 * C * np.cos(kp * xc) / kp
    return q, p


def _saw_mean(a, b, C):
    """Mean over [a, b] of the sawtooth g(s) = (C/2)((s mod 2) - 1) (period 2, jump -C at even s),
    from its antiderivative G(s) = (C/2)(r^2/2 - r), r = s mod 2 (zero over each whole period)."""
    ra, rb = np.mod(a, 2.0), np.mod(b, 2.0)
    return 0.5 * C * ((0.5 * rb * rb - rb) - (0.5 * ra * ra - ra)) / (b - a)


def write_helmholtz_exact(voice, mu, v0, xi, friction):
    """Write the ideal Helmholtz motion into an ``exact`` voice's delay lines (Gamma = 0).

    The lines hold step averages of the velocity waves leaving the bow: towards the bridge
    L(xi-, t) and towards the nut R(xi+, t) (u_t = L + R, u_x = L - R; the engine reads the
    bridge line back after 2 xi / w', w' = sqrt(1 - beta^2), reflected with -1).  The ideal
    Helmholtz motion is u_t = g(t + x) - g(t - x) with the sawtooth g(s) = (C/2)((s mod 2) - 1),
    C = v0 / xi (the bow point moves at v0 while no jump of g lies in (t - xi, t + xi): stick,
    and at -v0 (1 - xi) / xi otherwise: slip), so L = g(t + x) and R = -g(t - x); the static
    deflection of the slipping friction force F = mu phi(v0 / xi) adds the DC waves
    u_x / 2 = F (1 - xi) / 2 (bridge side) and F xi / 2 (nut side).  Times are the travel times
    of the damped string (w' t), the phase puts t = 0 in mid-stick, and the whole ring buffer
    is filled (the history the engine would hold after ``size`` steps), with the running sums
    the loss kernels' boxes use; the voice then continues from step ``size`` at time 0 in stick.
    """
    from . import _kernels as K
    om = math.sqrt(1.0 - voice.params.beta ** 2)
    dt = voice.dt
    size = voice.buf.shape[1]
    C = v0 / xi
    F = mu * float(_law(friction).phi(abs(v0) / xi)) * math.copysign(1.0, v0)
    k = np.arange(size)
    a = (k - size) * dt * om
    b = a + dt * om
    xb = _saw_mean(a + 1.0 + xi, b + 1.0 + xi, C) + 0.5 * F * (1.0 - xi)
    xn = -_saw_mean(a + 1.0 - xi, b + 1.0 - xi, C) + 0.5 * F * xi
    voice.buf[...] = 0.0
    voice.buf[K.L_XB] = xb
    voice.buf[K.L_XN] = xn
    sb = np.concatenate(([0.0], np.cumsum(xb)))
    sn = np.concatenate(([0.0], np.cumsum(xn)))
    voice.buf[K.L_SB] = sb[:size]
    voice.buf[K.L_SN] = sn[:size]
    voice.buf[K.L_SB, 0] = sb[size]                  # logical index size wraps to 0
    voice.buf[K.L_SN, 0] = sn[size]
    # the sawtooth's jumps recorded where they are (as the engine records the jumps it writes:
    # _kernels.mark_jump), so that the lines' readers find them there and not by Harten's test
    w = dt * om
    for q, (s0, J) in enumerate(((1.0 + xi, -C), (1.0 - xi, C))):
        even = 2.0 * np.arange(math.ceil((a[0] + s0) / 2.0), math.floor((b[-1] + s0) / 2.0) + 1)
        pos = (even - s0) / w + size                 # the jumps' positions in cells (k + theta)
        cell = np.floor(pos).astype(np.int64)
        th = pos - cell
        late = th > 1.0 - 1e-9                      # at the cell's end: the next cell's start
        cell[late] += 1
        th[late] = 0.0
        keep = (cell >= 0) & (cell < size)
        voice.buf[K.L_JX + q, cell[keep]] = J
        voice.buf[K.L_TX + q, cell[keep]] = th[keep]
        voice.xi[K.XI_JNEWB + q] = size - 1
    voice.xi[K.XI_N] = size
    voice.xi[K.XI_KB:K.XI_KO + 1] = -1
    voice.xi[K.XI_BRANCH] = 0                        # stick (mid-stick at t = 0)
    d = mu * math.acos(voice.params.beta) / (math.pi * om)
    voice.xf[K.XF_LAM] = min(1.0, F / (2.0 * d)) if d > 0 else 0.0   # stick: lambda = w / d, w = F / 2
    voice.xf[K.XF_T] = 0.0
    from .engine import NO_CELL
    voice.cidx[:] = NO_CELL


class _Run:
    """Engine run with a per-sample control curve, kept as arrays (events, signals)."""

    def __init__(self, model, params, dt):
        from .engine import Voice
        eng = {k: params[k] for k in ("mu", "v0", "xi", "beta", "Gamma", "friction")}
        self.voice = Voice(model, eng, dt=dt, harmonics=0 if model == "rom" else None)
        self.dt = dt
        self.t, self.sig, self.ev = [], [], []
        self.n = 0

    def advance(self, n, **ctrl):
        from .engine import CONTROL_ROWS
        c = self.voice.constant_controls(n)
        for name, val in ctrl.items():
            c[CONTROL_ROWS[name]] = val
        out, ev = self.voice.process(n, c)
        self.t.append((self.n + np.arange(n)) * self.dt)
        self.sig.append(out)
        self.ev.append(ev)
        self.n += n

    def arrays(self, t_from=-math.inf):
        t = np.concatenate(self.t)
        sig = np.concatenate(self.sig, axis=1)
        ev = np.concatenate(self.ev)
        keep = t >= t_from
        from .engine import SIGNALS
        return (np.asarray(ev["time"], float), np.asarray(ev["kind"], dtype="U5"), t[keep],
                {nm: sig[i][keep] for i, nm in enumerate(SIGNALS)})


def _engine_point(cfg: Config, p: dict):
    """exact / rom at one point: from rest, from the written Helmholtz state (exact, Gamma = 0)
    or by the Helmholtz pre-roll (rom, exact with Gamma > 0); returns (Analysis, extras, sim time)."""
    dt = cfg.dt
    run = _Run(cfg.model, p, dt)
    extras = {}
    T = cfg.duration
    if cfg.model == "rom" and cfg.start == "rest":
        T = max(T, 8.0 / max(p["beta"], 1e-6))    # the ROM's first release waits ~1/beta
    if cfg.start == "helmholtz" and cfg.model == "exact" and p["Gamma"] == 0.0:
        write_helmholtz_exact(run.voice, p["mu"], p["v0"], p["xi"], p["friction"])
        extras["start_ok"] = True
    elif cfg.start == "helmholtz":
        mu_max, _ = schelleng_limits(p["v0"], p["xi"], p["beta"], p["friction"])
        mu_a = min(ANCHOR * mu_max, 9.0) if math.isfinite(mu_max) else p["mu"]
        pre = PREROLL if cfg.model == "exact" else max(PREROLL, 8.0 / max(p["beta"], 1e-6))
        run.advance(int(round(pre / dt)), mu=mu_a)
        et, ek, tt, sg = run.arrays(run.n * dt - 20.0)
        a0 = analyze_arrays(et, ek, tt, sg, p, window=20.0, audio=False)
        extras["start_ok"] = a0.regime == "helmholtz"
        extras["anchor_mu"] = mu_a
        nr = int(round(RAMP / dt))
        s = np.arange(1, nr + 1) / nr
        run.advance(nr, mu=mu_a * (p["mu"] / mu_a) ** s)
        T = pre + RAMP + T
    n_rest = int(round(T / dt)) - run.n
    if n_rest > 0:
        run.advance(n_rest)
    et, ek, tt, sg = run.arrays(run.n * dt - cfg.window - 1.0)
    return analyze_arrays(et, ek, tt, sg, p, window=cfg.window, f0_hz=cfg.f0_hz), extras, run.n * dt


def _reference_point(cfg: Config, p: dict):
    from .reference import modal_string
    q0 = p0 = None
    extras = {}
    if cfg.start == "helmholtz":
        q0, p0 = helmholtz_modal_state(p["mu"], p["v0"], p["xi"], p["friction"], cfg.n_modes)
        extras["start_ok"] = True
    every = max(1, int(round(cfg.dt / cfg.ref_dt)))
    r = modal_string(p["mu"], p["v0"], p["xi"], beta=p["beta"], Gamma=p["Gamma"], friction=p["friction"],
                     n_modes=cfg.n_modes, dt=cfg.ref_dt, duration=cfg.duration, output_every=every, q0=q0, p0=p0)
    return analyze(r, window=cfg.window, f0_hz=cfg.f0_hz, debounce_tau=4.0 / cfg.n_modes), extras, cfg.duration


def run_point(task):
    """One point: ``task = (cfg, values)``; returns the CSV row (a dict).  Picklable, for pools."""
    cfg, values = task
    p, cols = resolve(cfg, values)
    tic = time.perf_counter()
    if cfg.kind == "attack":
        row = _attack_point(cfg, p)
        sim = row.pop("_sim")
    else:
        if cfg.model == "reference":
            a, extras, sim = _reference_point(cfg, p)
        else:
            a, extras, sim = _engine_point(cfg, p)
        row = _analysis_cols(a)
        row.update(start_ok=extras.get("start_ok", ""), anchor_mu=extras.get("anchor_mu", ""))
    row = {**cols, "model": cfg.model, **row}
    row["sim_time"] = sim
    row["wall_s"] = time.perf_counter() - tic
    return row


def _analysis_cols(a: Analysis) -> dict:
    d = a.as_dict()
    return {k: d[k] for k in ANALYSIS_FIELDS}


# ---------------------------------------------------------------------------
# hysteresis: a staircase with the state carried along

def hysteresis_task(task):
    """Both branches of a hysteresis staircase for one model: ``task = (cfg, name, values)``."""
    cfg, name, values = task
    tic = time.perf_counter()
    seq = [("up", v) for v in values] + [("down", v) for v in values[::-1][1:]]
    rows = []
    run = None
    state = None
    for i, (direction, v) in enumerate(seq):
        p, cols = resolve(cfg, {name: v})
        if cfg.model == "reference":
            from .reference import modal_string
            if state is None and cfg.start == "helmholtz":
                state = helmholtz_modal_state(p["mu"], p["v0"], p["xi"], p["friction"], cfg.n_modes)
            q0, p0 = (None, None) if state is None else state
            every = max(1, int(round(cfg.dt / cfg.ref_dt)))
            r = modal_string(p["mu"], p["v0"], p["xi"], beta=p["beta"], Gamma=p["Gamma"],
                             friction=p["friction"], n_modes=cfg.n_modes, dt=cfg.ref_dt, duration=cfg.hold,
                             output_every=every, q0=q0, p0=p0)
            state = r.final_state
            a = analyze(r, window=min(cfg.window, cfg.hold / 2), f0_hz=cfg.f0_hz,
                        debounce_tau=4.0 / cfg.n_modes)
        else:
            if run is None:
                run = _Run(cfg.model, p, cfg.dt)
                if cfg.start == "helmholtz" and cfg.model == "exact" and p["Gamma"] == 0.0:
                    write_helmholtz_exact(run.voice, p["mu"], p["v0"], p["xi"], p["friction"])
                elif cfg.model == "rom":
                    run.advance(int(round(8.0 / max(p["beta"], 1e-6) / cfg.dt)))  # the ROM's slow first release
            n = int(round(cfg.hold / cfg.dt))
            ctrl = {k: p[k] for k in ("mu", "v0", "xi", "beta")}
            if isinstance(p["friction"], dict):
                ctrl.update(ratio=p["friction"]["ratio"], vc=p["friction"]["vc"])
            run.advance(n, **ctrl)
            et, ek, tt, sg = run.arrays(run.n * cfg.dt - cfg.hold)
            a = analyze_arrays(et, ek, tt, sg, p, window=min(cfg.window, cfg.hold / 2), f0_hz=cfg.f0_hz)
            run.t, run.sig = run.t[-1:], run.sig[-1:]     # keep memory flat (events are small)
        rows.append({**cols, "model": cfg.model, "direction": direction, "step": i, **_analysis_cols(a),
                     "sim_time": cfg.hold})
    wall = time.perf_counter() - tic
    for r in rows:
        r["wall_s"] = wall / len(rows)
    return rows


def hysteresis_loop(rows, name):
    """The loop from hysteresis rows of one model.

    Helmholtz motion occupies a band of the parameter on each branch; its edges move with the
    direction of travel.  ``lower_up`` / ``upper_up``: the smallest / largest value with the
    ``helmholtz`` label on the way up, ``lower_down`` / ``upper_down`` on the way down.  For
    the bow force (``mu``, ``force``) the classical loop is at the lower edge: ``threshold_up``
    = ``lower_up`` (where Helmholtz motion starts going up) and ``threshold_down`` =
    ``lower_down`` (where it ends going down); ``width`` = their difference, ``width_ratio``
    their ratio.  ``width_upper_ratio`` = upper_up / upper_down (the loop at the upper edge,
    e.g. in bow velocity, where a faster bow acts as a lighter one).  ``area_amplitude``: the
    signed area between the branches' RMS-bridge-force curves, integral of (down - up) over
    the parameter (positive: the down branch is louder, i.e. keeps Helmholtz motion longer).
    """
    col = _col(name)
    up = sorted((r for r in rows if r["direction"] == "up"), key=lambda r: float(r[col]))
    dn = sorted((r for r in rows if r["direction"] == "down"), key=lambda r: float(r[col]))
    turn = max((r for r in rows if r["direction"] == "up"), key=lambda r: int(r["step"]))
    hu = [float(r[col]) for r in up if r["regime"] == "helmholtz"]
    hd = [float(r[col]) for r in dn + [turn] if r["regime"] == "helmholtz"]
    lu, uu = (min(hu), max(hu)) if hu else (math.nan, math.nan)
    ld, ud = (min(hd), max(hd)) if hd else (math.nan, math.nan)
    xs = np.array([float(r[col]) for r in up])
    au = np.array([float(r["amplitude"]) for r in up])
    # the turning point (the top of the staircase) belongs to both branches
    dd = sorted(dn + [turn], key=lambda r: float(r[col]))
    ad = np.interp(xs, [float(r[col]) for r in dd], [float(r["amplitude"]) for r in dd])
    d = np.nan_to_num(ad - au)
    area = float(np.sum(0.5 * (d[1:] + d[:-1]) * np.diff(xs))) if xs.size > 1 else math.nan
    return {"param": col, "threshold_up": lu, "threshold_down": ld, "width": lu - ld,
            "width_ratio": lu / ld if ld else math.nan, "lower_up": lu, "lower_down": ld,
            "upper_up": uu, "upper_down": ud, "width_upper_ratio": uu / ud if ud else math.nan,
            "area_amplitude": area, "n_helmholtz_up": len(hu), "n_helmholtz_down": len(hd)}


# ---------------------------------------------------------------------------
# attack (Guettler)

def guettler_label(rel, P0, ms_per_unit, *, tol=0.1, prolonged_ms=50.0, multiple_ms=90.0, sliding=False):
    """Label an attack from its release times (Guettler 2002).

    Helmholtz motion is established at the first release from which every release interval
    is within ``tol`` of P0 to the end.  ``perfect``: from the first release (at most one
    interval off); ``acceptable``: before it, prolonged periods (> (1 + tol) P0) last at most
    ``prolonged_ms`` and multiple slipping (intervals < (1 - tol) P0) at most ``multiple_ms``;
    otherwise (or never established) ``choked`` (mostly prolonged periods, or stuck with fewer
    than 3 releases), ``multiple`` (mostly multiple slipping, or ``sliding``: fewer than 3
    releases and the string ends slipping, too little force) or ``raucous`` (no Helmholtz,
    irregular).
    Returns (label, time to Helmholtz in ms from the first release, prolonged ms, multiple ms).
    """
    rel = np.asarray(rel, float)
    if rel.size < 3:
        return ("multiple" if sliding else "choked"), math.nan, math.nan, math.nan
    d = np.diff(rel)
    good = np.abs(d / P0 - 1.0) <= tol
    bad = np.nonzero(~good)[0]
    j = 0 if bad.size == 0 else int(bad[-1]) + 1     # first interval of the final regular run
    established = j < d.size and d.size - j >= 5
    pre = d[:j]
    prol = float(np.sum(pre[pre > (1 + tol) * P0])) * ms_per_unit
    mult = float(np.sum(pre[pre < (1 - tol) * P0])) * ms_per_unit
    t_h = float(rel[j] - rel[0]) * ms_per_unit if established else math.nan
    if established and j <= 1:
        return "perfect", t_h, prol, mult
    if established and prol <= prolonged_ms and mult <= multiple_ms:
        return "acceptable", t_h, prol, mult
    long_ = float(np.sum(d[d > (1 + tol) * P0]))
    short = float(np.sum(d[d < (1 - tol) * P0]))
    if not established and np.std(d) > 0.2 * P0 and min(long_, short) > 0.2 * max(long_, short):
        return "raucous", t_h, prol, mult
    return ("multiple" if short > long_ else "choked"), t_h, prol, mult


def _attack_point(cfg: Config, p: dict) -> dict:
    """Bow from rest, v0(t) = min(accel t, v0), constant force, for cfg.attack_s seconds."""
    dt = cfg.dt
    T = cfg.attack_s * 2.0 * cfg.f0_hz
    n = int(round(T / dt))
    t = np.arange(n) * dt
    v = np.minimum(p["accel"] * t, p["v0"]) * math.copysign(1.0, p["v0"])
    P0 = period0(p["beta"])
    ms = 1000.0 / (2.0 * cfg.f0_hz)
    if cfg.model == "reference":
        from .reference import modal_string
        tb = np.arange(0.0, T, 0.25 * P0)
        sched = [(float(x), float(np.minimum(p["accel"] * x, abs(p["v0"])) * math.copysign(1.0, p["v0"])))
                 for x in tb]
        r = modal_string(p["mu"], sched, p["xi"], beta=p["beta"], Gamma=p["Gamma"], friction=p["friction"],
                         n_modes=cfg.n_modes, dt=cfg.ref_dt, duration=T, output_every=1000)
        from .analysis import events_of
        et, ek = events_of(r)
        et, ek, _ = debounce(et, ek, 4.0 / cfg.n_modes)
    else:
        run = _Run(cfg.model, p, dt)
        run.advance(n, v0=v)
        et, ek, _, _ = run.arrays(math.inf)
    rel = et[ek == "slip"]
    label, th, prol, mult = guettler_label(rel, P0, ms, sliding=ek.size > 0 and ek[-1] != "stick")
    return {"attack": label, "time_to_helmholtz_ms": th, "prolonged_ms": prol, "multiple_ms": mult,
            "first_release_ms": float(rel[0]) * ms if rel.size else math.nan, "n_releases": int(rel.size),
            "_sim": T}


# ---------------------------------------------------------------------------
# grids, CSV, resume, execution

def grid(lo, hi, steps, log=False):
    """``steps`` values from lo to hi (geometric with ``log``)."""
    steps = integer(steps, "--steps", 1, 1 << 20)
    if log and not (lo > 0 and hi > 0):
        raise ParameterError(f"--log needs positive bounds, got {lo:g}..{hi:g}")
    if steps == 1:
        return [float(lo)]
    return [float(x) for x in (np.geomspace(lo, hi, steps) if log else np.linspace(lo, hi, steps))]


def parse_axis(text):
    """``NAME:FROM:TO:STEPS[:log]`` -> (name, values)."""
    parts = text.split(":")
    if len(parts) not in (4, 5) or (len(parts) == 5 and parts[4] != "log"):
        raise ParameterError(f"axis {text!r}: expected NAME:FROM:TO:STEPS[:log]")
    try:
        lo, hi, n = float(parts[1]), float(parts[2]), int(parts[3])
    except ValueError:
        raise ParameterError(f"axis {text!r}: FROM, TO must be numbers and STEPS an integer") from None
    return parts[0], grid(lo, hi, n, len(parts) == 5)


def parse_fixed(text):
    """``k=v,k=v`` -> dict of floats."""
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        k, sep, v = item.partition("=")
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise ParameterError(f"--fixed item {item!r}: expected NAME=NUMBER") from None
        if not sep:
            raise ParameterError(f"--fixed item {item!r}: expected NAME=NUMBER")
    return out


def _col(name):
    return {"force": "force_N", "speed": "speed_m_s"}.get(name, name)


def _key(row, names):
    return (row["model"], row.get("direction", "")) + tuple(f"{float(row[_col(n)]):.12g}" for n in names)


def read_rows(path):
    """Rows of a sweep CSV as dicts of strings (empty list if there is no file)."""
    if not os.path.exists(path):
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


class _Writer:
    """Appends rows to the CSV as they come (header from the first row), flushing each one."""

    def __init__(self, path, resume):
        self.path = path
        self.fields = None
        if resume and os.path.exists(path):
            with open(path, newline="") as fh:
                self.fields = next(csv.reader(fh), None)
        self.fh = open(path, "a" if resume and self.fields else "w", newline="")

    def write(self, row):
        if self.fields is None:
            self.fields = list(row)
            csv.writer(self.fh).writerow(self.fields)
        csv.DictWriter(self.fh, self.fields, extrasaction="ignore").writerow(row)
        self.fh.flush()

    def close(self):
        self.fh.close()


def _execute(fn, tasks, jobs, scheduler, on_result):
    """Run ``fn`` on every task: in process (jobs = 1), on a process pool, or on Dask."""
    if not tasks:
        return
    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError as e:   # pragma: no cover - dask is an optional extra
            raise ParameterError("--scheduler needs dask[distributed] (pip install 'bowsynth[dask]')") from e
        client = Client(scheduler) if isinstance(scheduler, str) else scheduler
        try:
            futs = client.map(fn, tasks, pure=False)
            for f in as_completed(futs):
                on_result(f.result())
        finally:
            if isinstance(scheduler, str):
                client.close()
        return
    if jobs == 1 or len(tasks) == 1:
        for t in tasks:
            on_result(fn(t))
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed
    import multiprocessing as mp
    ctx = mp.get_context("forkserver" if sys.platform != "win32" else "spawn")
    ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx)
    try:
        futs = [ex.submit(fn, t) for t in tasks]
        for f in as_completed(futs):
            on_result(f.result())
    except BaseException:
        # interrupted or failed: drop the queued points and stop the running ones (the finished
        # ones are in the CSV); the workers are this pool's own processes
        procs = list(getattr(ex, "_processes", {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        raise
    ex.shutdown()


@dataclass
class Sweep:
    """A sweep: its kind, configuration per model, parameter axes and fixed values."""

    kind: str
    cfg: Config
    axes: list                     # [(name, values)], one (flattening, hysteresis) or two (map, attack)
    fixed: dict = field(default_factory=dict)
    models: tuple = ("exact",)

    def tasks(self):
        names = [a[0] for a in self.axes]
        out = []
        for m in self.models:
            cfg = replace(self.cfg, model=m)
            if self.kind == "hysteresis":
                out.append(((cfg, names[0], list(self.axes[0][1])), None))
                continue
            if len(self.axes) == 1:
                pts = [{names[0]: v} for v in self.axes[0][1]]
            else:
                pts = [{names[0]: x, names[1]: y} for y in self.axes[1][1] for x in self.axes[0][1]]
            for pt in pts:
                vals = {**self.fixed, **pt}
                out.append(((cfg, vals), (m, "") + tuple(f"{float(pt[n]):.12g}" for n in names)))
        return out


def run_sweep(sweep: Sweep, out=None, *, jobs=None, scheduler=None, resume=False, progress=None, command=None):
    """Run a sweep; return the rows (dicts).  With ``out`` the rows go to the CSV as they
    finish and ``out + '.json'`` gets the metadata; ``resume`` keeps the CSV's finished points.
    ``progress``: a stream for one line per finished point (e.g. sys.stderr); ``command``: the
    command line recorded in the metadata."""
    jobs = jobs or os.cpu_count() or 1
    jobs = integer(jobs, "--jobs", 1, 4096)
    names = [a[0] for a in sweep.axes]
    for n in names:                                  # fail before any work on a bad name
        resolve(sweep.cfg, {**sweep.fixed, n: sweep.axes[names.index(n)][1][0]})
    done = {}
    if resume and out:
        for r in read_rows(out):
            try:
                done.setdefault(_key(r, names), []).append(r)
            except (KeyError, ValueError):
                raise InputFileError(f"{out}: not a sweep CSV of parameters {', '.join(names)} "
                                     "(cannot resume)") from None
    tasks = sweep.tasks()
    todo = []
    rows = []
    for task, key in tasks:
        if sweep.kind == "hysteresis":
            m = task[0].model
            old = [r for k, v in done.items() if k[0] == m for r in v]
            if len(old) == 2 * len(task[2]) - 1:
                rows.extend(old)
                continue
        elif key in done:
            rows.extend(done[key])
            continue
        todo.append(task)
    writer = _Writer(out, resume and bool(done)) if out else None
    if writer and sweep.kind == "hysteresis" and resume and done:
        # a hysteresis branch is one continuation: a partial one is recomputed
        writer.close()
        keep = rows[:]
        writer = _Writer(out, False)
        for r in keep:
            writer.write(r)
    total = len(tasks)
    n_done = [total - len(todo)]
    tic = time.perf_counter()

    def on_result(res):
        for r in res if isinstance(res, list) else [res]:
            rows.append(r)
            if writer:
                writer.write(r)
        n_done[0] += 1
        if progress:
            last = res[-1] if isinstance(res, list) else res
            pv = " ".join(f"{n}={float(last[_col(n)]):.4g}" for n in names)
            lab = last.get("attack") or last.get("regime")
            cents = last.get("cents", math.nan)
            progress.write(f"[{n_done[0]}/{total}] {last['model']} {pv}: {lab}"
                           + (f" {float(cents):+.2f} c" if cents not in ("", None) and math.isfinite(float(cents))
                              else "") + f" ({time.perf_counter() - tic:.1f} s)\n")
            progress.flush()

    fn = hysteresis_task if sweep.kind == "hysteresis" else run_point
    try:
        _execute(fn, todo, jobs, scheduler, on_result)
    finally:
        if writer:
            writer.close()
    summary = summarize(sweep, rows)
    if out:
        write_metadata(sweep, out, summary, jobs=jobs, scheduler=scheduler, wall=time.perf_counter() - tic,
                       command=command)
    return rows, summary


def _f(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def summarize(sweep: Sweep, rows):
    """Per model: the hysteresis loop, or the map's Helmholtz force limits against Schelleng."""
    out = {}
    for m in sweep.models:
        mr = [r for r in rows if r["model"] == m]
        if sweep.kind == "hysteresis":
            out[m] = hysteresis_loop(mr, sweep.axes[0][0])
        elif sweep.kind == "map":
            out[m] = map_limits(sweep, mr)
        elif sweep.kind == "flattening":
            hz = [r for r in mr if r["regime"] == "helmholtz"]
            c = [_f(r["cents"]) for r in hz]
            out[m] = {"n_helmholtz": len(hz), "cents_min": min(c) if c else math.nan,
                      "cents_max": max(c) if c else math.nan}
        else:
            labs = [r["attack"] for r in mr]
            out[m] = {lab: labs.count(lab) for lab in GUETTLER}
    return out


def map_limits(sweep: Sweep, rows):
    """For each value of the map's non-force axis: the smallest and largest force with Helmholtz
    motion, Schelleng's limits at that point, and their ratios (measured / formula)."""
    names = [a[0] for a in sweep.axes]
    fn = next((n for n in names if n in ("mu", "force")), None)
    if fn is None:
        return {}
    other = names[1 - names.index(fn)]
    res = []
    for v in sorted({_f(r[_col(other)]) for r in rows}):
        pts = [r for r in rows if abs(_f(r[_col(other)]) - v) <= 1e-12 * max(1.0, abs(v))]
        hz = [r for r in pts if r["regime"] == "helmholtz"]
        r0 = pts[0]
        fr = sweep.cfg.friction
        if isinstance(fr, dict):
            fr = {**fr, "ratio": _f(r0["ratio"]), "vc": _f(r0["vc"])}
        mu_max, mu_min = schelleng_limits(_f(r0["v0"]), _f(r0["xi"]), _f(r0["beta"]), fr)
        lo = min((_f(r["mu"]) for r in hz), default=math.nan)
        hi = max((_f(r["mu"]) for r in hz), default=math.nan)
        e = {other: v, "mu_lo": lo, "mu_hi": hi, "schelleng_mu_min": mu_min, "schelleng_mu_max": mu_max,
             "ratio_min": lo / mu_min, "ratio_max": hi / mu_max}
        if sweep.cfg.scales:
            k = sweep.cfg.scales["mu_per_force"]
            e.update(force_lo_N=lo / k, force_hi_N=hi / k, schelleng_F_min_N=mu_min / k,
                     schelleng_F_max_N=mu_max / k)
        res.append(e)
    return {"by": other, "limits": res}


def write_metadata(sweep: Sweep, out, summary, **info):
    from . import __version__
    cfg = sweep.cfg
    meta = {
        "sweep": sweep.kind, "software": f"bowsynth {__version__}", "git": _git_version(),
        "command": info.pop("command", None),
        "models": list(sweep.models), "axes": {n: list(v) for n, v in sweep.axes}, "fixed": sweep.fixed,
        "base_params": cfg.base, "friction": cfg.friction, "start": cfg.start, "preset": cfg.preset,
        "scales": cfg.scales, "duration": cfg.duration, "window": cfg.window, "hold": cfg.hold,
        "fs": cfg.fs, "f0_hz": cfg.f0_hz, "dt": cfg.dt, "attack_s": cfg.attack_s,
        "reference": {"n_modes": cfg.n_modes, "dt": cfg.ref_dt},
        "helmholtz_start": {"exact": "ideal Helmholtz motion written into the delay lines (Gamma = 0)",
                            "rom, exact with Gamma > 0": f"pre-roll from rest at mu = {ANCHOR} x Schelleng mu_max "
                                         f"for {PREROLL:g} (rom: max({PREROLL:g}, 8/beta)), ramp {RAMP:g} to the point",
                            "reference": "ideal Helmholtz motion written into the modal state"},
        "summary": summary, **info,
    }
    Path(str(out) + ".json").write_text(json.dumps(_jsonable(meta), indent=1, default=_json_default,
                                                   allow_nan=False) + "\n")
    return meta


def _json_default(o):
    """Anything JSON cannot hold (paths, ...) as its text (numbers: wavio._jsonable, NaN -> null)."""
    return str(o)


def _git_version():
    import subprocess
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent,
                              capture_output=True, text=True, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


# ---------------------------------------------------------------------------
# plots (matplotlib imported here only)

REGIME_COLORS = {"helmholtz": "tab:green", "multi_slip": "tab:orange", "aperiodic": "tab:red",
                 "bursting": "tab:purple", "sliding": "tab:gray", "silent": "black"}
ATTACK_COLORS = {"perfect": "tab:green", "acceptable": "yellowgreen", "choked": "tab:red",
                 "multiple": "tab:blue", "raucous": "tab:purple"}


def plot_sweep(sweep: Sweep, rows, summary, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = [a[0] for a in sweep.axes]
    logx = _is_log(sweep.axes[0][1])
    if sweep.kind in ("flattening", "hysteresis"):
        fig, axs = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
        col = _col(names[0])
        for m in sweep.models:
            for d, ls in (("", "-"), ("up", "-"), ("down", "--")):
                rr = [r for r in rows if r["model"] == m and r.get("direction", "") == d]
                if not rr:
                    continue
                rr.sort(key=lambda r: _f(r[col]) * (1 if d != "down" else -1))
                x = [_f(r[col]) for r in rr]
                lab = m + (f" {d}" if d else "")
                line, = axs[0].plot(x, [_f(r["cents"]) if r["regime"] == "helmholtz" else math.nan for r in rr],
                                    ls, marker="o", ms=3, label=lab)
                axs[1].plot(x, [_f(r["amplitude"]) for r in rr], ls, color=line.get_color(), marker="o", ms=3)
                for r in rr:
                    axs[1].plot(_f(r[col]), _f(r["amplitude"]), "s", ms=5, mfc="none",
                                color=REGIME_COLORS.get(r["regime"], "k"))
        axs[0].set(ylabel="cents (+ = flat), Helmholtz points")
        axs[1].set(ylabel="RMS bridge force", xlabel=col)
        if logx:
            axs[1].set_xscale("log")
        axs[0].legend(fontsize=7)
        axs[0].grid(alpha=0.3)
        axs[1].grid(alpha=0.3)
        axs[1].text(0.01, 0.97, "squares: regime " + ", ".join(f"{k}={v[4:]}" for k, v in REGIME_COLORS.items()),
                    transform=axs[1].transAxes, fontsize=6, va="top")
    else:
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        cx, cy = _col(names[0]), _col(names[1])
        colors = ATTACK_COLORS if sweep.kind == "attack" else REGIME_COLORS
        key = "attack" if sweep.kind == "attack" else "regime"
        marks = ("o", "^", "s")
        for i, m in enumerate(sweep.models):
            for lab, c in colors.items():
                rr = [r for r in rows if r["model"] == m and r[key] == lab]
                if rr:
                    ax.scatter([_f(r[cx]) for r in rr], [_f(r[cy]) for r in rr], c=c, marker=marks[i % 3],
                               s=30 if i == 0 else 14, label=f"{lab}" + (f" ({m})" if len(sweep.models) > 1 else ""))
        if sweep.kind == "map":
            _schelleng_overlay(ax, sweep, summary)
        unit = {"accel": " (m/s^2)" if sweep.cfg.scales else " (dimensionless)", "force_N": " (N)",
                "position": " (bow-bridge / length)", "speed_m_s": ""}
        ax.set(xlabel=cx + unit.get(cx, ""), ylabel=cy + unit.get(cy, ""),
               title=f"{sweep.kind}: " + ", ".join(sweep.models) + (f" ({sweep.cfg.preset})" if sweep.cfg.preset else ""))
        if logx:
            ax.set_xscale("log")
        if _is_log(sweep.axes[1][1]):
            ax.set_yscale("log")
        ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _schelleng_overlay(ax, sweep, summary):
    lim = summary.get(sweep.models[0], {})
    if not lim:
        return
    by = lim["by"]
    names = [a[0] for a in sweep.axes]
    xs = [e[by] for e in lim["limits"]]
    fcol = "force_N" if "force" in names else "mu"
    kmin, kmax = ("schelleng_F_min_N", "schelleng_F_max_N") if fcol == "force_N" else \
        ("schelleng_mu_min", "schelleng_mu_max")
    lo = [e[kmin] for e in lim["limits"]]
    hi = [e[kmax] for e in lim["limits"]]
    if names[0] == by:
        ax.plot(xs, hi, "k-", lw=1, label="Schelleng F_max")
        ax.plot(xs, lo, "k--", lw=1, label="Schelleng F_min")
    else:
        ax.plot(hi, xs, "k-", lw=1, label="Schelleng F_max")
        ax.plot(lo, xs, "k--", lw=1, label="Schelleng F_min")


def _is_log(vals):
    v = np.asarray(vals, float)
    return v.size > 2 and np.all(v > 0) and abs((v[2] / v[1]) - (v[1] / v[0])) < 1e-9 and \
        abs((v[2] - v[1]) - (v[1] - v[0])) > 1e-12


# ---------------------------------------------------------------------------
# the command line

SWEEP_EPILOG = """\
parameters: dimensionless mu (bow force: mu_s F / T0), v0 (bow speed / wave speed), xi
(bow-bridge distance / length), beta (modal damping ratio), Gamma, ratio, vc; with an instrument
preset also force (N), speed (m/s), position (fraction); attack: accel (m/s^2 with an instrument
preset, else dv0/dt in dimensionless time).  The CSV holds both forms.

friction: --friction coulomb|hyperbolic|exponential --ratio mu_d/mu_s --vc V (default without
a preset: hyperbolic 0.5 0.05).  Coulomb friction (static = kinetic, the paper's law) gives NO
note once there is damping: the bow cannot feed energy in and the string ends sliding.

examples:
  bowsynth sweep flattening --param mu --from 0.1 --to 2 --steps 12 --log --out flat.csv --plot flat.png
  bowsynth sweep hysteresis --param mu --from 0.02 --to 2 --steps 16 --log --out hyst.csv
  bowsynth sweep map --x xi:0.05:0.3:6 --y mu:0.02:4:12:log --out map.csv --plot map.png
  bowsynth sweep attack --preset default --x accel:0.5:20:6:log --y force:0.1:3:6:log --out att.csv
  bowsynth sweep flattening --param mu --from 0.3 --to 1.5 --steps 4 --compare exact,rom,reference --out cmp.csv
"""


def add_parser(sub):
    """Register ``bowsynth sweep`` on the CLI's subparsers."""
    import argparse
    s = sub.add_parser("sweep", help="parameter sweeps: flattening, hysteresis, regime map, attack",
                       allow_abbrev=False, epilog=SWEEP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Sweep bow parameters and measure pitch (cents, + = flat), regime, stick "
                       "fraction; rows go to the CSV as points finish (--resume continues), metadata to "
                       "<out>.json.  Progress on stderr.")
    s.add_argument("kind", choices=SWEEPS)
    g = s.add_argument_group("axes")
    g.add_argument("--param", help="flattening/hysteresis: the swept parameter")
    g.add_argument("--from", dest="lo", type=float, help="first value")
    g.add_argument("--to", dest="hi", type=float, help="last value")
    g.add_argument("--steps", type=int, default=10, help="number of values (default: %(default)s)")
    g.add_argument("--log", action="store_true", help="geometric grid")
    g.add_argument("--x", help="map/attack: NAME:FROM:TO:STEPS[:log]")
    g.add_argument("--y", help="map/attack: NAME:FROM:TO:STEPS[:log]")
    g.add_argument("--fixed", default="", metavar="k=v,...", help="fixed parameter values")
    m = s.add_argument_group("model")
    m.add_argument("--preset", default=None, help="preset name or .toml (instrument presets take physical units)")
    m.add_argument("--model", choices=MODELS, default="exact")
    m.add_argument("--compare", default=None, metavar="M1,M2,...", help="run each model (exact,rom,reference)")
    m.add_argument("--start", choices=STARTS, default=None,
                   help="helmholtz: each point from the ideal Helmholtz motion of its own parameters, "
                   "written into the state (exact with Gamma = 0, reference; rom and exact with Gamma > 0: "
                   "a pre-roll from rest at a Helmholtz force, then a ramp to the point); default for "
                   "flattening and map.  rest: from rest, the attack included (default for hysteresis, attack)")
    m.add_argument("--friction", choices=LAWS, default=None, help="friction law (Coulomb gives no note)")
    m.add_argument("--ratio", type=float, default=None, help="mu_d / mu_s (default 0.5)")
    m.add_argument("--vc", type=float, default=None, help="characteristic slip speed (default 0.05; m/s with "
                   "an instrument preset)")
    r = s.add_argument_group("run")
    r.add_argument("--duration", type=float, default=120.0, help="dimensionless run length per point "
                   "after any pre-roll (default: %(default)s = 60 periods)")
    r.add_argument("--window", type=float, default=40.0, help="steady window analysed (default: %(default)s)")
    r.add_argument("--hold", type=float, default=40.0, help="hysteresis: time per step (default: %(default)s)")
    r.add_argument("--attack-s", dest="attack_s", type=float, default=0.25,
                   help="attack: seconds simulated (default: %(default)s)")
    r.add_argument("--fs", type=float, default=48000.0, help="sample rate of the engine (default: %(default)s)")
    r.add_argument("--n-modes", dest="n_modes", type=int, default=400, help="reference: modes (default: %(default)s)")
    r.add_argument("--ref-dt", dest="ref_dt", type=float, default=1.0 / 2000, help="reference: time step")
    o = s.add_argument_group("output and execution")
    o.add_argument("--out", required=True, metavar="FILE.csv")
    o.add_argument("--plot", default=None, metavar="FIG.png", help="write a figure (needs matplotlib)")
    o.add_argument("--resume", action="store_true", help="keep the CSV's finished points")
    o.add_argument("--jobs", type=int, default=None, help="local worker processes (default: all cores)")
    o.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask distributed scheduler address")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(func=cmd_sweep)


def sweep_from_args(args) -> Sweep:
    """Build a :class:`Sweep` from parsed CLI arguments."""
    kind = args.kind
    cfg = Config(kind=kind, duration=args.duration, window=args.window, hold=args.hold, fs=args.fs,
                 n_modes=args.n_modes, ref_dt=args.ref_dt, attack_s=args.attack_s)
    for nm in ("duration", "window", "hold", "fs", "ref_dt", "attack_s"):
        v = getattr(cfg, nm)
        if not (v > 0 and math.isfinite(v)):
            raise ParameterError(f"--{nm.replace('_', '-')} = {v!r} must be > 0")
    if cfg.window > cfg.duration and kind in ("flattening", "map"):
        raise ParameterError(f"--window {cfg.window:g} is longer than --duration {cfg.duration:g}")
    vc_scale = 1.0
    if args.preset:
        from .presets import load_preset
        pre = load_preset(args.preset)
        cfg.preset = pre.name
        cfg.base = {k: pre.params[k] for k in ("mu", "v0", "xi", "beta", "Gamma")}
        cfg.friction = pre.params["friction"]
        cfg.f0_hz = pre.f0_hz
        if pre.kind == "instrument":
            cfg.scales = {"T0": pre.T0, "c": pre.c, "L": pre.L, "mu_per_force": pre.mu_per_force,
                          "Z0": pre.T0 / pre.c, "mu_s": pre.physical["friction"]["static"]}
            vc_scale = pre.c
    if args.friction or args.ratio is not None or args.vc is not None:
        law = args.friction or (cfg.friction["law"] if isinstance(cfg.friction, dict) else "hyperbolic")
        if law == "coulomb":
            if args.ratio is not None or args.vc is not None:
                raise ParameterError("--ratio / --vc apply to hyperbolic and exponential friction, not coulomb")
            cfg.friction = "coulomb"
        else:
            base = cfg.friction if isinstance(cfg.friction, dict) else DEFAULT_FRICTION
            cfg.friction = {"law": law, "ratio": base["ratio"] if args.ratio is None else args.ratio,
                            "vc": base["vc"] if args.vc is None else args.vc / vc_scale}
        _law(cfg.friction)
    cfg.start = args.start or ("helmholtz" if kind in ("flattening", "map") else "rest")
    if kind == "attack" and cfg.start != "rest":
        raise ParameterError("sweep attack bows from rest (--start rest)")
    models = tuple(args.compare.split(",")) if args.compare else (args.model,)
    for mdl in models:
        if mdl not in MODELS:
            raise ParameterError(f"--compare: unknown model {mdl!r}; valid: {', '.join(MODELS)}")
    fixed = parse_fixed(args.fixed)
    if kind in ("flattening", "hysteresis"):
        if args.param is None or args.lo is None or args.hi is None:
            raise ParameterError(f"sweep {kind} needs --param NAME --from A --to B [--steps N]")
        if args.x or args.y:
            raise ParameterError(f"sweep {kind} takes --param/--from/--to, not --x/--y")
        axes = [(args.param, grid(args.lo, args.hi, args.steps, args.log))]
        if kind == "hysteresis" and len(axes[0][1]) < 2:
            raise ParameterError("sweep hysteresis needs --steps >= 2")
    else:
        if not (args.x and args.y):
            raise ParameterError(f"sweep {kind} needs --x NAME:FROM:TO:STEPS[:log] and --y ...")
        axes = [parse_axis(args.x), parse_axis(args.y)]
        if kind == "attack" and "accel" not in (axes[0][0], axes[1][0]):
            raise ParameterError("sweep attack needs an accel axis (e.g. --x accel:0.5:20:6:log)")
    if kind == "hysteresis":
        # the staircase's fixed values belong to the base (every step uses them)
        cfg.base.update({k: v for k, v in fixed.items() if k in cfg.base})
        p, _ = resolve(cfg, {k: v for k, v in fixed.items() if k not in cfg.base})
        cfg.base.update({k: p[k] for k in ("mu", "v0", "xi", "beta", "Gamma")})
        cfg.friction = p["friction"]
        fixed = {}
    return Sweep(kind=kind, cfg=cfg, axes=axes, fixed=fixed, models=models)


def cmd_sweep(args) -> int:
    sweep = sweep_from_args(args)
    if args.plot:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise ParameterError("--plot needs matplotlib (pip install 'bowsynth[plot]')") from None
    if args.jobs is not None and args.jobs < 1:
        raise ParameterError(f"--jobs = {args.jobs} must be >= 1")
    rows, summary = run_sweep(sweep, args.out, jobs=args.jobs, scheduler=args.scheduler, resume=args.resume,
                              progress=None if args.quiet else sys.stderr,
                              command="bowsynth " + " ".join(getattr(args, "argv", [])))
    if args.plot:
        plot_sweep(sweep, rows, summary, args.plot)
    if len(sweep.models) > 1 and sweep.kind != "hysteresis":
        print_comparison(sweep, rows)
    print(json.dumps(_jsonable({"out": args.out, "rows": len(rows), "summary": summary}),
                     default=_json_default, allow_nan=False))
    return 0


def print_comparison(sweep: Sweep, rows, stream=None):
    """A table on stderr: per point, each model's regime and cents, and the differences to the first."""
    stream = stream or sys.stderr
    names = [a[0] for a in sweep.axes]
    by = {}
    for r in rows:
        by.setdefault(tuple(f"{_f(r[_col(n)]):.6g}" for n in names), {})[r["model"]] = r
    ms = sweep.models
    stream.write(" ".join(names) + " | " + " | ".join(f"{m} regime cents" for m in ms)
                 + " | " + " | ".join(f"{m}-{ms[0]} cents" for m in ms[1:]) + "\n")
    for k in sorted(by, key=lambda k: tuple(float(x) for x in k)):
        d = by[k]
        cells = [f"{d[m]['regime']} {_f(d[m]['cents']):+.2f}" if m in d else "-" for m in ms]
        diffs = [f"{_f(d[m]['cents']) - _f(d[ms[0]]['cents']):+.2f}" if m in d and ms[0] in d else "-"
                 for m in ms[1:]]
        stream.write(" ".join(k) + " | " + " | ".join(cells) + " | " + " | ".join(diffs) + "\n")
