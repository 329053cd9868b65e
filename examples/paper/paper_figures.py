r"""The figures of R. Szalai's paper, redrawn from the corrected formulas.

    python examples/paper/paper_figures.py --figure all --out docs/figures/paper
    python examples/paper/paper_figures.py --figure NLS-roots --out /tmp/figs

One function per figure (``FIGURES`` maps the paper's ``\label{fig:...}`` to it).
Each writes ``<label>.png`` (matplotlib, Agg backend, dpi 100) and returns the
numbers it computed (printed as JSON by the command line).  The formulas come from
:mod:`bowsynth.theory` (corrected: ``docs/paper-corrections.md``); where a printed
formula differs visibly, the printed curve is drawn alongside (dashed or dotted)
from the ``printed_*`` functions below, which copy the paper's equations
literally.  ``docs/paper-figures.md`` shows the figures and what differs.

Parameters are the paper's (xi = sqrt(2)/2, mu = 1, beta = 0.1; Gamma as in each
caption).  The paper does not state v0 for figures NLS-Crit-Phase and NLS-ConcSim
nor any parameter of the section-2 example; our choices are the module constants
``V0_NLS`` and ``V0_LIN`` (and xi = sqrt(2)/2 there too).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np
from scipy import integrate, optimize, signal

from bowsynth import theory as T
from bowsynth.reference import waveguide_exact

XI = math.sqrt(2.0) / 2.0          # xi* of every figure of section 5
MU = 1.0
BETA = 0.1
V0_NLS = 0.2                       # bow speed of NLS-Crit-Phase / NLS-ConcSim (not stated in the paper)
BOX_NLS = (-0.25, 0.2)             # ybar1 range of the section-5 phase portraits
C_STARTS = ((-0.2, -0.9), (-0.05, -0.6), (0.15, 0.3))   # extra starts (y1, lambda) on Sigma, NLS-ConcSim (c)
XI_LIN = 0.7                       # xi* of the section-2 example (not stated; 2 xi* on the 1e-3 grid)
V0_LIN = 0.1                       # bow speed of the section-2 example (not stated in the paper)
DPI = 100
PI = math.pi
PI2 = PI * PI


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out_dir, name):
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"{name}.png")
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    from PIL import Image            # matplotlib's own dependency: a 256-colour palette keeps the PNGs small
    with Image.open(path) as im:
        small = im.convert("RGB").quantize(256)
    small.save(path, optimize=True)
    return path


# ---------------------------------------------------------------------------
# the printed (misprinted) formulas, copied literally from the paper
# ---------------------------------------------------------------------------
def printed_gamma(lam, *, mu, Gamma, xi):
    """Eq. NLS-Gamma-Lambda as printed (algebraically right; cancels in floating point)."""
    lam = np.asarray(lam, dtype=float)
    G, x = Gamma, xi
    b = math.sqrt(3.0) * np.sqrt(G ** 3 * (1 - x) ** 3 * x ** 3 * (27 * G * lam ** 2 * mu ** 2 * (1 - x) * x + 8))
    u = np.cbrt(b + 9 * G ** 2 * lam * mu * (1 - x) ** 2 * x ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (u ** 2 - 2 * 3 ** (1 / 3) * G * (1 - x) * x) / (3 ** (2 / 3) * G * (1 - x) * x * u)


def printed_c2(y1, lam, *, mu, Gamma, xi):
    """Eq. NLS-FinalWaveSpeed as printed (cross term gamma Y s1 without its factor 2)."""
    g = T.gamma(lam, mu=mu, Gamma=Gamma, xi=xi)
    s1 = math.sin(PI * xi)
    Y = np.asarray(y1) - 2 * g * s1 / PI2
    return 1 + Gamma / 2 * (g ** 2 * xi * (1 - xi) + g * Y * s1 + PI2 / 2 * Y ** 2)


def printed_d2_y2_star(y1, lam, *, mu, Gamma, beta, xi):
    """Eq. NLS y2StarPrime (right as printed) evaluated with the printed c^2."""
    g = T.gamma(lam, mu=mu, Gamma=Gamma, xi=xi)
    gp = T.gamma_prime(lam, mu=mu, Gamma=Gamma, xi=xi)
    Y = np.asarray(y1) - 2 * g * math.sin(PI * xi) / PI2
    return 4 * Gamma * beta * gp * g * Y * T.s3(xi) / printed_c2(y1, lam, mu=mu, Gamma=Gamma, xi=xi)


def printed_d_pm(y1, lam, *, mu, Gamma, beta, xi):
    """Eq. NLS-dPlusMinus with the printed c^2."""
    c2 = printed_c2(y1, lam, mu=mu, Gamma=Gamma, xi=xi)
    gp = T.gamma_prime(lam, mu=mu, Gamma=Gamma, xi=xi)
    c = np.sqrt(c2)
    return gp * c2 * np.arccos(beta / c) / (PI * np.sqrt(c2 - beta ** 2))


# ---------------------------------------------------------------------------
# fast scalar copies of theory's formulas for the ODE right-hand sides
# (theory's vectorised functions cost ~50 us per scalar call; check_fast_formulas
# compares these with theory to 1e-12)
# ---------------------------------------------------------------------------
class NLS:
    """The section-5 string's closed forms at fixed (mu, Gamma, beta, xi), scalar and fast."""

    def __init__(self, *, mu=MU, Gamma=20.0, beta=BETA, xi=XI):
        self.mu, self.Gamma, self.beta, self.xi = mu, Gamma, beta, xi
        self.s1 = math.sin(PI * xi)
        self.p = Gamma * xi * (1 - xi) / 2
        self.q = T.q_coefficient(xi)
        self.S3 = T.s3(xi)
        self.sigma = T.sigma(beta=beta)

    def gamma(self, lam):
        a = lam * self.mu
        if self.p == 0.0 or a == 0.0:
            return a
        g = 2 / math.sqrt(3 * self.p) * math.sinh(math.asinh(1.5 * math.sqrt(3.0) * abs(a) * math.sqrt(self.p)) / 3)
        g = g - (g * (1 + self.p * g * g) - abs(a)) / (1 + 3 * self.p * g * g)
        return math.copysign(g, a)

    def coefs(self, y1, lam):
        """gamma, c^2, d_pm, d_plus, d_minus, D2y2* at (y1, lambda) (corrected formulas)."""
        g = self.gamma(lam)
        gp = self.mu / (1 + 3 * self.p * g * g)
        c2 = 1 + self.Gamma / 2 * (self.q * g * g + PI2 * y1 * y1 / 2)
        d2 = 4 * self.Gamma * self.beta * gp * g * (y1 - 2 * g * self.s1 / PI2) * self.S3 / c2
        c = math.sqrt(c2)
        dpm = gp * c2 * math.acos(self.beta / c) / (PI * math.sqrt(c2 - self.beta ** 2))
        dmi = -self.s1 * d2
        return g, c2, dpm, dpm + dmi, dmi, d2

    def G(self, y1, y2, lam):
        """G = c^2 (pi^2 ybar1 - 2 gamma s1) + 2 beta pi ybar2 (eqs. NLS-SimplifiedVF, NLS-ReducedModel-atStick)."""
        g, c2 = self.coefs(y1, lam)[:2]
        return c2 * (PI2 * y1 - 2 * g * self.s1) + 2 * self.beta * PI * y2


def check_fast_formulas(nls: NLS, rng=None) -> float:
    """Largest relative difference between NLS.coefs and bowsynth.theory at random points."""
    rng = np.random.default_rng(1) if rng is None else rng
    kw = dict(mu=nls.mu, Gamma=nls.Gamma, beta=nls.beta, xi=nls.xi)
    worst = 0.0
    for y1, lam in zip(rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 20)):
        mine = nls.coefs(y1, lam)
        ref = (T.gamma(lam, mu=nls.mu, Gamma=nls.Gamma, xi=nls.xi),
               T.c2(y1, lam, mu=nls.mu, Gamma=nls.Gamma, xi=nls.xi),
               T.d_pm(y1, lam, **kw), T.d_plus(y1, lam, **kw), T.d_minus(y1, lam, **kw),
               T.d2_y2_star(y1, lam, **kw))
        for a, b in zip(mine, ref):
            worst = max(worst, abs(a - b) / max(abs(b), 1e-300))
    return worst


# ---------------------------------------------------------------------------
# figure scGammaPlot
# ---------------------------------------------------------------------------
def fig_gamma(out_dir, *, gammas=(0.0, 1.0, 10.0, 100.0, 1000.0)):
    """gamma(lambda) (eq. NLS gammaEquation) for several Gamma; xi = sqrt(2)/2, mu = 1."""
    plt = _plt()
    lam = np.linspace(-1, 1, 401)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    res = {"max_rel_diff_printed_on_[-1,1]": {}, "rel_diff_printed_at_lam_1e-12": {}}
    lam_small = np.logspace(-14, 0, 300)
    for G in gammas:
        g = T.gamma(lam, mu=MU, Gamma=G, xi=XI)
        (line,) = ax.plot(lam, g, label=f"Γ = {G:g}")
        if G > 0:
            gp = printed_gamma(lam, mu=MU, Gamma=G, xi=XI)
            ax.plot(lam, gp, "k--", lw=0.8)
            nz = lam != 0
            res["max_rel_diff_printed_on_[-1,1]"][G] = float(np.max(np.abs(gp[nz] - g[nz]) / np.abs(g[nz])))
            gs = T.gamma(lam_small, mu=MU, Gamma=G, xi=XI)
            rel = np.abs(printed_gamma(lam_small, mu=MU, Gamma=G, xi=XI) - gs) / gs
            bx.loglog(lam_small, np.maximum(rel, 1e-17), color=line.get_color(), label=f"Γ = {G:g}")
            res["rel_diff_printed_at_lam_1e-12"][G] = float(np.interp(-12, np.log10(lam_small), rel))
    ax.plot([], [], "k--", lw=0.8, label="printed closed form")
    ax.set(xlabel="λ", ylabel="γ(λ)", title="scGammaPlot: γ(λ), ξ* = √2/2, μ = 1")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    bx.set(xlabel="λ", ylabel="|γ_printed − γ| / γ", title="printed closed form: rounding error",
           ylim=(1e-17, 1))
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    res["png"] = _save(fig, out_dir, "scGammaPlot")
    return res


# ---------------------------------------------------------------------------
# figure NLS-roots: A0 and the layer pencil in Fourier coordinates
# ---------------------------------------------------------------------------
def a0_matrix(y1, lam, N, *, mu=MU, Gamma=20.0, beta=BETA, xi=XI, c2=None):
    r"""The operator A0 = [[0, B12], [0, B2]] (eq. NLS-A0-partition at eps = 0), truncated to N modes.

    Coordinates (a11, a12..a1N, a21, a22..a2N): x_l = sum_k a_lk sin(k pi x).
    B2: a1k' = a2k, a2k' = -c^2 pi^2 k^2 a1k - 2 beta pi k a2k (k >= 2);
    B12 (lemma NLS-CoordinateShift): a21' = -Gamma gamma pi^2 Y sum_{k>=2} a1k sin(k pi xi),
    Y = y1 + y1*.  ``c2`` overrides c^2 (to use the printed one).
    """
    g = T.gamma(lam, mu=mu, Gamma=Gamma, xi=xi)
    c2 = T.c2(y1, lam, mu=mu, Gamma=Gamma, xi=xi) if c2 is None else c2
    Y = y1 - 2 * g * math.sin(PI * xi) / PI2
    k = np.arange(1, N + 1)
    sk = np.sin(k * PI * xi)
    A = np.zeros((2 * N, 2 * N))
    for j in range(1, N):              # modes k >= 2 (index j = k - 1)
        A[j, N + j] = 1.0
        A[N + j, j] = -c2 * PI2 * k[j] ** 2
        A[N + j, N + j] = -2 * beta * PI * k[j]
    A[N, 1:N] = -Gamma * g * PI2 * Y * sk[1:]
    return A


def layer_pencil_roots(y1, lam, N, *, mu=MU, Gamma=20.0, beta=BETA, xi=XI):
    r"""Finite eigenvalues of the truncated layer problem, eqs. TimeScale-Layer-A..C.

    z' = A0 z - D2W alpha', 0 = Dh.(D2W alpha + z) with Dh.x = -x2(xi) (eq. NLS h Function),
    D2W = (a1k = 2 gamma' s_k/(k pi)^2 for k >= 2, a21 = D2y2*) (lemma NLS-DiscontinuityGap).
    As the pencil s E v = M v, v = (z, alpha).  Its determinant is s^2 prod D_k Delta_N(s):
    the two zeros of the tangent bundle are removed; the rest are the roots of the
    N-mode characteristic function, which converge to those of Delta (eq. NLS-chfun).
    """
    kw = dict(mu=mu, Gamma=Gamma, xi=xi)
    A0 = a0_matrix(y1, lam, N, beta=beta, **kw)
    n = 2 * N
    k = np.arange(1, N + 1)
    sk = np.sin(k * PI * xi)
    d2w = np.zeros(n)
    d2w[1:N] = 2 * T.gamma_prime(lam, **kw) * sk[1:] / (k[1:] * PI) ** 2
    d2w[N] = T.d2_y2_star(y1, lam, beta=beta, **kw)
    dh = np.zeros(n)
    dh[N:] = -sk
    E = np.zeros((n + 1, n + 1))
    E[:n, :n] = np.eye(n)
    E[:n, n] = d2w
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A0
    M[n, :n] = dh
    M[n, n] = dh @ d2w
    from scipy.linalg import eig
    w = eig(M, E, right=False)
    w = w[np.isfinite(w)]
    scale = PI * math.sqrt(T.c2(y1, lam, **kw))
    small = np.argsort(np.abs(w))[:2]
    keep = np.ones(w.size, bool)
    keep[small[np.abs(w[small]) < 1e-9 * scale]] = False
    return w[keep]


def refine_delta_roots(s0, y1, lam, *, mu=MU, Gamma=20.0, beta=BETA, xi=XI, iters=30):
    """Newton's method on theory.char_function (derivative by central differences) from s0."""
    kw = dict(mu=mu, Gamma=Gamma, beta=beta, xi=xi)
    s = np.asarray(s0, dtype=complex).copy()
    for _ in range(iters):
        h = 1e-6 * np.maximum(np.abs(s), 1.0)
        f = T.char_function(s, y1, lam, **kw)
        df = (T.char_function(s + h, y1, lam, **kw) - T.char_function(s - h, y1, lam, **kw)) / (2 * h)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where((df != 0) & np.isfinite(df), f / df, 0.0)
        s = s - step
        if np.all(np.abs(step) < 1e-13 * np.maximum(np.abs(s), 1.0)):
            break
    return s, np.abs(T.char_function(s, y1, lam, **kw))


def nls_roots_data(Gamma, *, y1=1.0, lam=1.0, N=80, kmax=12):
    """Roots of Delta and eigenvalues of A0 for figure NLS-roots (modes up to kmax shown)."""
    kw = dict(mu=MU, Gamma=Gamma, xi=XI)
    c2 = T.c2(y1, lam, **kw)
    lim = (kmax + 0.5) * PI * math.sqrt(c2)
    ev = np.linalg.eigvals(a0_matrix(y1, lam, N, beta=BETA, **kw))
    ev = ev[np.abs(ev) > 1e-9 * PI * math.sqrt(c2)]          # drop the tangent bundle's zeros
    ev = ev[np.abs(ev.imag) < lim]
    pen = layer_pencil_roots(y1, lam, N, beta=BETA, **kw)
    pen = pen[np.abs(pen) < lim]                      # also drops the pencil's spurious huge eigenvalue
    roots, resid = refine_delta_roots(pen, y1, lam, beta=BETA, **kw)
    real = T.rightmost_root(y1, lam, beta=BETA, **kw)
    cp = printed_c2(y1, lam, **kw)
    evp = np.linalg.eigvals(a0_matrix(y1, lam, N, beta=BETA, c2=cp, **kw))
    evp = evp[(np.abs(evp) > 1e-9) & (np.abs(evp.imag) < lim)]
    return dict(c2=c2, c2_printed=cp, a0_eig=ev, a0_eig_printed=evp, pencil=pen, roots=roots,
                residual=resid, rightmost=real)


def fig_roots(out_dir, *, N=80):
    """Figure NLS-roots: lambda = 1, y1 = 1, mu = 1, beta = 0.1, xi = sqrt(2)/2; Gamma = 20 and 0."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    res = {}
    for ax, G in zip(axes, (20.0, 0.0)):
        d = nls_roots_data(G, N=N)
        ax.plot(d["roots"].real, d["roots"].imag, "o", mfc="none", mec="tab:green", ms=9,
                label="roots of Δ(s)")
        ax.plot(d["a0_eig"].real, d["a0_eig"].imag, ".", color="tab:red", ms=6,
                label="eigenvalues of A0 (tangent zeros removed)")
        if G > 0:
            ax.plot(d["a0_eig_printed"].real, d["a0_eig_printed"].imag, "x", color="0.5", ms=5,
                    label="eigenvalues of A0, printed c²")
        ax.axvline(0, color="k", lw=0.5)
        ax.set(xlabel="Re s", ylabel="Im s",
               title=f"NLS-roots: Γ = {G:g} (c² = {d['c2']:.3f})")
        ax.legend(fontsize=8, loc="center left")
        ax.grid(alpha=0.3)
        order = np.argsort(np.abs(d["roots"]))
        res[f"Gamma={G:g}"] = {
            "c2": d["c2"], "c2_printed": float(d["c2_printed"]),
            "rightmost_root": d["rightmost"],
            "roots_nearest_origin": [complex(z) for z in d["roots"][order[:5]]],
            "max_residual": float(np.max(d["residual"])),
            "n_roots_shown": int(d["roots"].size),
        }
    fig.tight_layout()
    res["png"] = _save(fig, out_dir, "NLS-roots")
    return res


# ---------------------------------------------------------------------------
# figure NLS-charRoot
# ---------------------------------------------------------------------------
def delta_bruteforce(s, y1, lam, *, mu=MU, Gamma=10.0, beta=BETA, xi=XI, K=200000, c2=None):
    r"""Delta(s) for real s, eq. NLS-chfun summed directly over k = 2..K plus the leading tail.

    Independent of theory.char_function's summation (used to check it and, with the printed
    c^2, to draw the printed formula's rightmost root).  Tail: s_k^2 averages 1/2, and the
    summand tends to s/(pi^2 k^2), so the tail is s/(2 pi^2 K) + O(K^-2).
    """
    g = T.gamma(lam, mu=mu, Gamma=Gamma, xi=xi)
    gp = T.gamma_prime(lam, mu=mu, Gamma=Gamma, xi=xi)
    c2 = T.c2(y1, lam, mu=mu, Gamma=Gamma, xi=xi) if c2 is None else c2
    s1 = math.sin(PI * xi)
    A = s1 * Gamma * g * PI2 * (y1 - 2 * g * s1 / PI2)
    k = np.arange(2, K + 1, dtype=float)
    sk2 = np.sin(PI * np.mod(k * xi, 2.0)) ** 2
    D = s * s + 2 * beta * PI * k * s + c2 * PI2 * k * k
    terms = sk2 * (A * (s + 2 * beta * PI * k) / (PI2 * k * k) + s * c2) / D
    return 2 * gp * (math.fsum(terms) + s / (2 * PI2 * K))


def rightmost_bruteforce(y1, lam, **kw):
    """Real root of delta_bruteforce on the side sign(d-) of 0 (bracketed geometrically, then Brent)."""
    f0 = delta_bruteforce(0.0, y1, lam, **kw)
    if f0 == 0.0:
        return 0.0
    direction = 1.0 if f0 < 0 else -1.0
    a, x = 0.0, direction * 1e-6
    while (delta_bruteforce(x, y1, lam, **kw) > 0) == (f0 > 0):
        a, x = x, 4 * x
    return optimize.brentq(lambda s: delta_bruteforce(s, y1, lam, **kw), min(a, x), max(a, x), xtol=1e-14)


def fig_char_root(out_dir, *, n_y=41, lams=(1.0, 0.5, -0.5, -1.0), n_wire=(15, 9), printed=True):
    """Figure NLS-charRoot: rightmost root of Delta and 3 (-sigma d-/d±); Gamma = 10, mu = 1, beta = 0.1."""
    plt = _plt()
    kw = dict(mu=MU, Gamma=10.0, beta=BETA, xi=XI)
    sig = T.sigma(beta=BETA)
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    yw = np.linspace(-1, 1, n_wire[0])
    lw = np.linspace(-1, 1, n_wire[1])
    Yw, Lw = np.meshgrid(yw, lw)
    Rw = T.rightmost_root(Yw, Lw, **kw)
    Qw = 3 * (-sig * T.d_minus(Yw, Lw, **kw) / T.d_pm(Yw, Lw, **kw))
    ax.plot_wireframe(Yw, Lw, Rw, color="tab:orange", lw=0.9)
    ax.plot_wireframe(Yw, Lw, Qw, color="tab:green", lw=0.9, linestyle="--")
    ax.set(xlabel="y1", ylabel="λ", zlabel="rate", title="NLS-charRoot: Γ = 10, μ = 1, β = 0.1")
    bx = fig.add_subplot(1, 2, 2)
    y = np.linspace(-1, 1, n_y)
    res = {"slices": {}}
    for i, lam in enumerate(lams):
        col = f"C{i}"
        r = T.rightmost_root(y, lam, **kw)
        q = 3 * (-sig * T.d_minus(y, lam, **kw) / T.d_pm(y, lam, **kw))
        bx.plot(y, r, "-", color=col, label=f"λ = {lam:g}: rightmost root")
        bx.plot(y, q, "--", color=col, lw=1)
        ent = {"root_min": float(r.min()), "root_max": float(r.max()),
               "3(-sigma d-/dpm)_min": float(q.min()), "3(-sigma d-/dpm)_max": float(q.max()),
               "sign_agreement": float(np.mean(np.sign(r) == np.sign(q)))}
        if printed:
            qp = 3 * (-sig * (-printed_d2_y2_star(y, lam, **kw)) / printed_d_pm(y, lam, **kw))
            bx.plot(y, qp, ":", color=col, lw=1.5)
            ent["printed_3(-sigma d-/dpm)_max_ratio"] = float(np.max(np.abs(qp)) / np.max(np.abs(q)))
        res["slices"][lam] = ent
    bx.plot([], [], "k--", lw=1, label="3 (−σ d⁻/d±), corrected")
    if printed:
        bx.plot([], [], "k:", lw=1.5, label="same, printed (d⁻ = −D2y2*, printed c²)")
    bx.axhline(0, color="k", lw=0.5)
    bx.set(xlabel="y1", ylabel="rate (positive: repelling)", title="slices at fixed λ")
    bx.legend(fontsize=7)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    res["png"] = _save(fig, out_dir, "NLS-charRoot")
    return res


# ---------------------------------------------------------------------------
# figure NLS-Crit-Phase: the skeleton model on Sigma_0
# ---------------------------------------------------------------------------
def fig_crit_phase(out_dir, *, v0=V0_NLS, n_seed=14):
    r"""Figure NLS-Crit-Phase: the skeleton model on Sigma_0; beta = 0.1, Gamma = 20, xi = sqrt(2)/2.

    (a) Utkin's closure (eq. NLS-UtkinStick): lambda solves G(y1, lambda) = 0 with ybar2 = v0/s1.
    (b) eq. NLS-CritStick-DEN (time rescaled by D2y2*): y1' = D2y2* v0/s1, lambda' = G.
    """
    plt = _plt()
    nls = NLS(Gamma=20.0)
    s1 = nls.s1
    y2s = v0 / s1
    ylo, yhi = BOX_NLS
    ygrid = np.linspace(ylo, yhi, 401)
    lgrid = np.linspace(-1, 1, 401)
    YY, LL = np.meshgrid(ygrid, lgrid)
    kw = dict(mu=MU, Gamma=20.0, xi=XI)
    Gc = T.c2(YY, LL, **kw) * (PI2 * YY - 2 * T.gamma(LL, **kw) * s1) + 2 * BETA * PI * y2s
    Gp = printed_c2(YY, LL, **kw) * (PI2 * YY - 2 * T.gamma(LL, **kw) * s1) + 2 * BETA * PI * y2s
    D2 = T.d2_y2_star(YY, LL, beta=BETA, **kw)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5))
    # (a) Utkin
    ax.contour(YY, LL, Gc, [0], colors="tab:green", linewidths=2.5)
    ax.contour(YY, LL, Gp, [0], colors="k", linewidths=1, linestyles="--")
    for lam in (-1, 1):
        ax.plot([ylo, yhi], [lam, lam], color="tab:blue", lw=2)
        for xa in np.linspace(ylo, yhi, 6)[1:-1]:
            ax.annotate("", (xa + 0.01, lam), (xa, lam), arrowprops=dict(arrowstyle="->", color="tab:blue"))
    lam_u = []
    for y1 in np.linspace(ylo, yhi, 9)[1:-1]:
        f = lambda L: nls.G(y1, y2s, L)
        if f(-1) * f(1) < 0:
            L = optimize.brentq(f, -1, 1)
            lam_u.append((float(y1), float(L)))
            ax.annotate("", (y1 + 0.004, optimize.brentq(lambda M: nls.G(y1 + 0.004, y2s, M), -1, 1)), (y1, L),
                        arrowprops=dict(arrowstyle="->", color="tab:green", lw=2))
            for lam in (-1, 1):
                ax.plot([y1, y1], [lam, L], "--", color="tab:red", lw=1)
    ax.plot([], [], color="tab:green", lw=2.5, label="stick: G = 0 (Utkin)")
    ax.plot([], [], "k--", lw=1, label="same with the printed c²")
    ax.plot([], [], color="tab:blue", lw=2, label="λ̇ = 0 (λ = ±1)")
    ax.plot([], [], "--", color="tab:red", lw=1, label="jumps of λ")
    ax.set(xlim=(ylo, yhi), ylim=(-1.05, 1.05), xlabel="ȳ1", ylabel="λ",
           title=f"NLS-Crit-Phase (a): Utkin, D2y2* = 0 (v0 = {v0:g})")
    ax.legend(fontsize=7, loc="upper left")
    # (b) rescaled skeleton
    bx.contour(YY, LL, D2, [0], colors="k", linewidths=1.5)
    bx.contour(YY, LL, Gc, [0], colors="tab:green", linewidths=2.5)

    def rhs(t, z):
        y1, lam = z
        d2 = nls.coefs(y1, lam)[5]
        return [d2 * v0 / s1, nls.G(y1, y2s, lam)]

    def hit(t, z):
        return 1.0 - abs(z[1])
    hit.terminal = True

    def out(t, z):
        return (z[0] - ylo) * (yhi - z[0])
    out.terminal = True
    crosses, circles = [], []
    seeds = [(y, L) for y in np.linspace(ylo, yhi, n_seed) for L in (-0.999, 0.999, 0.5, -0.5)]
    for y0, l0 in seeds:
        for direction in (1, -1):
            sol = integrate.solve_ivp(lambda t, z: direction * np.asarray(rhs(t, z)), (0, 50.0), [y0, l0],
                                      events=(hit, out), max_step=0.02, rtol=1e-8, atol=1e-11)
            y1, lam = sol.y
            d2 = np.array([nls.coefs(a, b)[5] for a, b in zip(y1, lam)])
            pos = d2 > 0
            # forward direction of original time: rescaled direction times sign(D2y2*)
            for mask, style in ((pos, dict(color="tab:red", lw=1)),
                                (~pos, dict(color="tab:orange", lw=1, ls="--"))):
                yy = np.where(mask, y1, np.nan)
                bx.plot(yy, np.where(mask, lam, np.nan), **style)
            if y1.size > 4:
                m = y1.size // 2
                sgn = direction * (1 if d2[m] > 0 else -1)
                j = min(m + 2, y1.size - 1) if sgn > 0 else max(m - 2, 0)
                bx.annotate("", (y1[j], lam[j]), (y1[m], lam[m]),
                            arrowprops=dict(arrowstyle="->", color="tab:red" if d2[m] > 0 else "tab:orange"))
            # crossings of D2y2* = 0 inside the box (lambda != 0 branch: Y = 0)
            for i in np.nonzero(np.diff(np.sign(d2)) != 0)[0]:
                if abs(lam[i]) > 0.98:
                    continue
                falling = (d2[i + 1] < d2[i]) == (direction > 0)     # in rescaled forward time
                lam_mark = 0.0 if lam[i] * lam[i + 1] <= 0 else float(lam[i])     # on lambda = 0 or on Y = 0
                (crosses if falling else circles).append((float(y1[i]), lam_mark))
    def snap(pts):                      # one mark per trajectory and singular line
        return sorted({(round(a / 0.01) * 0.01, round(b / 0.05) * 0.05) for a, b in pts})
    crosses, circles = snap(crosses), snap(circles)
    if crosses:
        bx.plot(*np.array(crosses).T, "kx", ms=7)
    if circles:
        bx.plot(*np.array(circles).T, "ko", mfc="none", ms=7)
    bx.plot([], [], color="tab:red", lw=1, label="D2y2* > 0")
    bx.plot([], [], color="tab:orange", ls="--", lw=1, label="D2y2* < 0")
    bx.plot([], [], color="k", lw=1.5, label="D2y2* = 0")
    bx.plot([], [], color="tab:green", lw=2.5, label="λ̇ = 0")
    bx.plot([], [], "kx", label="attracting singularity")
    bx.plot([], [], "ko", mfc="none", label="repelling singularity")
    bx.set(xlim=(ylo, yhi), ylim=(-1.05, 1.05), xlabel="ȳ1", ylabel="λ",
           title="NLS-Crit-Phase (b): eq. NLS-CritStick-DEN")
    bx.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    # the node: lambda = 0, G = 0
    y_node = optimize.brentq(lambda y: nls.G(y, y2s, 0.0), ylo, yhi)
    res = {"v0": v0, "node_y1": y_node, "utkin_stick_points": lam_u,
           "n_attracting_marks": len(crosses), "n_repelling_marks": len(circles)}
    res["png"] = _save(fig, out_dir, "NLS-Crit-Phase")
    return res


# ---------------------------------------------------------------------------
# the section-5 ROM (eq. Conc-FullSystem, corrected stick equations), hybrid integration
# ---------------------------------------------------------------------------
def rom_rhs(nls: NLS, v0, eps, mode, z, printed=False):
    r"""Right-hand side of the ROM in ybar coordinates, state z = (ybar1, ybar2, kappa, lambda).

    slip (mode = +-1, lambda = mode): ybar1' = ybar2, ybar2' = -G, kappa' = sigma kappa/eps.
    stick (mode = 0, eq. NLS-ReducedModel-atStick with its missing s1 restored):
    lambda' = (s1 G + sigma kappa/eps)/d±, kappa' = -(d+ s1 G + d- sigma kappa/eps)/d±,
    ybar2' = kappa'/s1.  ``printed=True`` uses the equations as printed (no s1).
    """
    y1, y2, kap, lam = z
    G = nls.G(y1, y2, lam)
    sk = nls.sigma * kap / eps
    if mode != 0:
        return [y2, -G, sk, 0.0]
    _, _, dpm, dpl, dmi, _ = nls.coefs(y1, lam)
    f = 1.0 if printed else nls.s1
    kd = -(dpl * f * G + dmi * sk) / dpm
    return [y2, kd / nls.s1, kd, (f * G + sk) / dpm]


def rom_trajectory(nls: NLS, v0, eps, z0, mode0, t_end, *, max_events=400, printed=False, max_step=0.01):
    """Hybrid integration of the ROM (Coulomb friction, the paper's law) from z0 in mode0.

    Slip ends when hbar = v0 - s1 ybar2 + kappa reaches 0: the state enters stick if lambda
    then moves inward (lambda' lambda < 0), else slips with the other sign.  Stick ends when
    |lambda| reaches 1.  Returns (t, z (4, n), mode (n,)).
    """
    s1 = nls.s1
    ts, zs, ms = [], [], []
    t, z, mode = 0.0, np.asarray(z0, float), mode0
    for _ in range(max_events):
        if mode == 0:
            def ev(tt, zz):
                return 1.0 - abs(zz[3])
        else:
            def ev(tt, zz, m=mode):
                return m * (v0 - s1 * zz[1] + zz[2])
        ev.terminal = True
        ev.direction = -1
        sol = integrate.solve_ivp(lambda tt, zz: rom_rhs(nls, v0, eps, mode, zz, printed), (t, t_end), z,
                                  method="Radau", events=ev, max_step=max_step, rtol=1e-8, atol=1e-11)
        ts.append(sol.t)
        zs.append(sol.y)
        ms.append(np.full(sol.t.size, mode))
        if sol.status != 1:
            break
        t, z = sol.t_events[0][0], sol.y_events[0][0].copy()
        if mode == 0:
            z[3] = math.copysign(1.0, z[3])
            mode = int(z[3])
        else:
            lam_rate = rom_rhs(nls, v0, eps, 0, z, printed)[3]
            if lam_rate * mode < 0:
                mode = 0
            else:
                mode, z[3] = -mode, -mode
                z[1] -= 1e-12 * mode          # step off hbar = 0 into the new slip
    return np.concatenate(ts), np.concatenate(zs, axis=1), np.concatenate(ms)


def rest_start(nls: NLS, v0):
    r"""The ROM's state just after the bow starts at v0 on the string at rest (ybar = kappa = 0, lambda = 0).

    lambda jumps at fixed slow state; the jump moves ybar2 by D2y2* dlambda and kappa by
    -d+ dlambda (section 5, "Equivalent reduced order model"), so hbar falls by
    int_0^lambda d± and the string sticks at the lambda0 with int_0^lambda0 d± = v0,
    if lambda0 <= 1 (else it slips with lambda = 1 at the end of the jump).
    Returns (z0, mode0).
    """
    def dpm(lam):
        return nls.coefs(0.0, lam)[2]

    def gap(lam):
        return integrate.quad(dpm, 0.0, lam, epsabs=1e-14)[0]
    lam0 = 1.0 if gap(1.0) <= v0 else optimize.brentq(lambda L: gap(L) - v0, 0.0, 1.0, xtol=1e-15)
    kw = dict(mu=nls.mu, Gamma=nls.Gamma, beta=nls.beta, xi=nls.xi)
    y2 = T.y2_star(0.0, lam0, **kw)
    kap = -integrate.quad(lambda L: nls.coefs(0.0, L)[3], 0.0, lam0, epsabs=1e-14)[0]
    return [0.0, y2, kap, lam0], (0 if lam0 < 1.0 else 1)


def sigma_trajectory(nls: NLS, v0, eps, y1, lam, t_end, *, kappa=0.0):
    """Stick dynamics on Sigma_eps from (y1, kappa, lambda) until |lambda| = 1."""
    z0 = [y1, (v0 + kappa) / nls.s1, kappa, lam]

    def ev(tt, zz):
        return 1.0 - abs(zz[3])
    ev.terminal = True
    sol = integrate.solve_ivp(lambda tt, zz: rom_rhs(nls, v0, eps, 0, zz), (0, t_end), z0, method="Radau",
                              events=ev, rtol=1e-7, atol=1e-12, max_step=0.01)
    return sol.t, sol.y


def _shade_sigma(ax, nls, ylo, yhi, v0, node=True):
    kw = dict(mu=MU, Gamma=nls.Gamma, xi=XI)
    ygrid = np.linspace(ylo, yhi, 301)
    lgrid = np.linspace(-1, 1, 301)
    YY, LL = np.meshgrid(ygrid, lgrid)
    dm = T.d_minus(YY, LL, beta=BETA, **kw)
    Gc = T.c2(YY, LL, **kw) * (PI2 * YY - 2 * T.gamma(LL, **kw) * nls.s1) + 2 * BETA * PI * v0 / nls.s1
    ax.contourf(YY, LL, (dm > 0).astype(float), [0.5, 1.5], colors=["0.85"])
    # d- = 0: lambda = 0 and Y = y1 - 2 gamma s1/pi^2 = 0
    ax.axhline(0.0, color="k", lw=1.2)
    ax.plot(2 * T.gamma(lgrid, **kw) * nls.s1 / PI2, lgrid, color="k", lw=1.2)
    ax.contour(YY, LL, Gc, [0], colors="tab:green", linewidths=2.5)
    ax.set(xlim=(ylo, yhi), ylim=(-1.05, 1.05), xlabel="ȳ1", ylabel="λ")


def fig_conc_sim(out_dir, *, v0=V0_NLS, n_seed=10, t_c=12.0, t_d=6.0):
    r"""Figure NLS-ConcSim: the ROM in Sigma, beta = 0.1, Gamma = 20, xi = sqrt(2)/2.

    (a) eps = 1e-7 from the critical manifold (kappa = 0) at several (y1, lambda);
    (b) the same near the node (lambda = 0, G = 0); (c) eps = 1 from rest, stick and slip,
    with the printed stick equations (no s1) dashed; (d) eps = 1e-4 in (y1, lambda, kappa).
    """
    plt = _plt()
    nls = NLS(Gamma=20.0)
    ylo, yhi = BOX_NLS
    fig = plt.figure(figsize=(12, 10))
    res = {"v0": v0}
    y_node = optimize.brentq(lambda y: nls.G(y, v0 / nls.s1, 0.0), ylo, yhi)
    res["node_y1"] = y_node
    # (a)
    ax = fig.add_subplot(2, 2, 1)
    _shade_sigma(ax, nls, ylo, yhi, v0)
    kmax = 0.0
    seeds = [(y0, l0) for y0 in np.linspace(ylo + 0.01, yhi - 0.01, n_seed) for l0 in (0.99, 0.5, -0.5, -0.99)]
    for l0 in (-0.8, -0.4, 0.4, 0.8):             # between the green nullcline and the line Y = 0
        yg = optimize.brentq(lambda y: nls.G(y, v0 / nls.s1, l0), ylo, yhi)
        seeds.append((0.5 * (yg + 2 * nls.gamma(l0) * nls.s1 / PI2), l0))
    for y0, l0 in seeds:
        t, z = sigma_trajectory(nls, v0, 1e-7, y0, l0, 2.0)
        ax.plot(z[0], z[3], color="tab:blue", lw=0.8)
        ax.plot(z[0][:1], z[3][:1], ".", color="tab:blue", ms=3)
        kmax = max(kmax, float(np.max(np.abs(z[2]))))
    ax.set_title("NLS-ConcSim (a): Σ, ε = 1e-7")
    res["a_max_abs_kappa"] = kmax
    # (b) near the node
    bx = fig.add_subplot(2, 2, 2)
    w = 0.02
    _shade_sigma(bx, nls, y_node - w, y_node + w, v0)
    bx.set_ylim(-0.2, 0.2)
    for y0 in np.linspace(y_node - w, y_node + w, 9):
        for l0 in (-0.15, -0.05, 0.05, 0.15):
            t, z = sigma_trajectory(nls, v0, 1e-7, y0, l0, 1.0)
            bx.plot(z[0], z[3], color="tab:blue", lw=0.8)
            bx.plot(z[0][:1], z[3][:1], ".", color="tab:blue", ms=3)
    bx.plot([y_node], [0], "k*", ms=10)
    bx.set_title("(b) near the node, ε = 1e-7")
    # (c) eps = 1, from rest
    cx = fig.add_subplot(2, 2, 3)
    _shade_sigma(cx, nls, ylo, yhi, v0)
    starts = [rest_start(nls, v0)] + [([y0, v0 / nls.s1, 0.0, l0], 0) for y0, l0 in C_STARTS]
    for i, (z0, m0) in enumerate(starts):
        t, z, m = rom_trajectory(nls, v0, 1.0, z0, m0, t_c)
        tp, zp, mp = rom_trajectory(nls, v0, 1.0, z0, m0, t_c, printed=True)
        cx.plot(z[0], z[3], color="tab:blue", lw=1, label="ROM, corrected (s1 restored)" if i == 0 else None)
        cx.plot(zp[0], zp[3], "--", color="tab:red", lw=1, label="ROM as printed (no s1)" if i == 0 else None)
        cx.plot(z0[0], z0[3], "o", color="tab:blue", ms=4)
        if i == 0:
            stick_c, stick_p = _stick_intervals(t, m), _stick_intervals(tp, mp)
    cx.legend(fontsize=7, loc="lower right")
    cx.set_title("(c) ε = 1: from rest and from three points of Σ")
    res["c_stick_intervals"] = stick_c[:6]
    res["c_stick_intervals_printed"] = stick_p[:6]
    # (d) eps = 1e-4, 3-D
    dx = fig.add_subplot(2, 2, 4, projection="3d")
    z0, m0 = rest_start(nls, v0)
    t4, z4, m4 = rom_trajectory(nls, v0, 1e-4, z0, m0, t_d, max_step=0.002)
    for mode, col in ((0, "tab:blue"), (1, "tab:purple"), (-1, "tab:purple")):
        sel = np.where(m4 == mode, 1.0, np.nan)
        dx.plot(z4[0] * sel, z4[3] * sel, z4[2] * sel, color=col, lw=0.8)
    dx.set(xlabel="ȳ1", ylabel="λ", zlabel="κ", title="(d) ε = 1e-4 (blue: Σ, purple: slip)")
    res["d_n_stick_phases"] = len(_stick_intervals(t4, m4))
    fig.tight_layout()
    res["png"] = _save(fig, out_dir, "NLS-ConcSim")
    return res


def _stick_intervals(t, m):
    """[(start, end)] of the stick phases (mode 0) of a hybrid trajectory."""
    st = m == 0
    edges = np.diff(st.astype(int))
    starts = list(t[1:][edges == 1]) if not st[0] else [t[0]] + list(t[1:][edges == 1])
    ends = list(t[1:][edges == -1])
    if len(ends) < len(starts):
        ends.append(t[-1])
    return [(float(a), float(b)) for a, b in zip(starts, ends)]


# ---------------------------------------------------------------------------
# section 2: the linear example
# ---------------------------------------------------------------------------
def skeleton_linear(y0, yd0, lam0, t_end, *, v0=V0_LIN, xi=XI_LIN, max_events=50):
    r"""Skeleton model eq. Trivial 1DOF with Filippov's closure (eq. Trivial Closure), exactly.

    slip: y'' = -pi^2 (y - lambda y*), lambda = +-1 = sign(v0 - ydot);
    stick (ydot = v0): lambda = y/y*, until |lambda| = 1.
    Returns a list of pieces (kind, t, y, ydot, lambda); kind "jump" pieces are the
    discontinuities of lambda (drawn dashed).
    """
    ys = T.linear_y_star(xi)
    pieces = []
    t, y, yd, lam = 0.0, float(y0), float(yd0), float(lam0)
    mode = 0 if (yd == v0 and abs(y / ys) <= 1) else (1 if yd < v0 else -1)
    if mode != 0:
        lam = float(mode)
    for _ in range(max_events):
        if t >= t_end:
            break
        if mode == 0:
            t1 = min(t + (ys - y) / v0, t_end)            # lambda = y/y* reaches 1
            tt = np.linspace(t, t1, 50)
            yy = y + v0 * (tt - t)
            pieces.append(("stick", tt, yy, np.full_like(tt, v0), yy / ys))
            t, y, yd, mode, lam = t1, ys, v0, 1, 1.0
            continue
        # slip: y - lam y* = R cos(pi (t - t0) + ph)
        c = y - lam * ys
        tt = np.linspace(0, 2.0, 801)
        yy = lam * ys + c * np.cos(PI * tt) + yd / PI * np.sin(PI * tt)
        vv = -PI * c * np.sin(PI * tt) + yd * np.cos(PI * tt)
        h = mode * (v0 - vv)
        hit = np.nonzero((h[1:] <= 0) & (h[:-1] > 0))[0]
        if hit.size == 0 or t + tt[hit[0] + 1] > t_end:
            # a closed slip orbit (period 2: the state comes back) or the end of the run
            n = min(tt.size, int(np.searchsorted(tt, t_end - t)) + 1)
            pieces.append(("slip", t + tt[:n], yy[:n], vv[:n], np.full(n, lam)))
            t += tt[n - 1]
            if hit.size:
                break
            continue
        # refine the crossing ydot = v0
        i = hit[0]
        f = lambda s: -PI * c * np.sin(PI * s) + yd * np.cos(PI * s) - v0
        ts = optimize.brentq(f, tt[i], tt[i + 1], xtol=1e-15)
        sel = tt < ts
        ycross = lam * ys + c * math.cos(PI * ts) + yd / PI * math.sin(PI * ts)
        pieces.append(("slip", np.r_[t + tt[sel], t + ts], np.r_[yy[sel], ycross], np.r_[vv[sel], v0],
                       np.full(sel.sum() + 1, lam)))
        t, y, yd = t + ts, ycross, v0
        new = y / ys
        if abs(new) <= 1:
            pieces.append(("jump", np.array([t, t]), np.array([y, y]), np.array([v0, v0]), np.array([lam, new])))
            mode, lam = 0, new
        else:
            newl = math.copysign(1.0, new)
            if newl != lam:
                pieces.append(("jump", np.array([t, t]), np.array([y, y]), np.array([v0, v0]),
                               np.array([lam, newl])))
            lam, mode = newl, int(newl)
            yd = v0 - mode * 1e-13
    return pieces


def fig_trivial_fil(out_dir, *, v0=V0_LIN, xi=XI_LIN):
    """Figure Trivial Fil Phase: the skeleton model eq. Trivial 1DOF in (y, lambda, ydot)."""
    plt = _plt()
    ys = T.linear_y_star(xi)
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    yr = np.array([-2.5 * ys, 2.5 * ys])
    Yp, Lp = np.meshgrid(yr, [-1, 1])
    ax.plot_surface(Yp, Lp, np.full_like(Yp, v0), color="tab:red", alpha=0.15)
    starts = [(0.0, 0.0, 1.0), (-0.5 * ys, -2 * v0, 1.0), (-1.8 * ys, 0.0, 1.0), (0.0, 3.0 * v0, -1.0),
              (-1.5 * ys, 2.5 * v0, -1.0), (ys, 0.5 * v0, 1.0)]
    n_stick = 0
    for y0, yd0, l0 in starts:
        for kind, t, y, yd, lam in skeleton_linear(y0, yd0, l0, 4.0, v0=v0, xi=xi):
            if kind == "jump":
                ax.plot(y, lam, yd, "--", color="tab:red", lw=1)
            elif kind == "stick":
                n_stick += 1
                ax.plot(y, lam, yd, color="tab:green", lw=2.5)
            else:
                ax.plot(y, lam, yd, color="tab:blue", lw=0.9)
    ax.quiver(0, 0, v0, ys * 0.3, 0.3, 0, color="tab:green", arrow_length_ratio=0.4)
    ax.view_init(elev=22, azim=-65)
    ax.set(xlabel="y", ylabel="λ", zlabel="ẏ",
           title=f"Trivial Fil Phase: skeleton model (ξ* = {xi:g}, v0 = {v0:g}, y* = {ys:.4f})")
    fig.tight_layout()
    return {"y_star": ys, "v0": v0, "n_stick_pieces": n_stick, "png": _save(fig, out_dir, "Trivial-Fil-Phase")}


def section2_rom(v0, xi, duration, dt, *, printed=False):
    r"""The section-2 reduced order model with the appendix-A delays, one sample at a time.

    y'' + pi^2 (y - lambda y*) = 0, kappa'' = pi^2 (y* lambda' - kappa) (eqs. Trivial 1DOF,
    Trivial Kappa noIC), h = v0 - ydot - beta(t) (eq. Trivial SW Final-1), Coulomb friction
    on the load line w - lambda/2 (bowsynth.friction.resolve_contact, gap 1/2), lambda held
    over each step so y and kappa advance exactly.  Corrected beta(t): lambda/2 + sum_{k>=1}
    lambda(t - 2k) - 1/2 sum_{k>=0} [lambda(t - 2 xi - 2k) + lambda(t - 2 + 2 xi - 2k)] - kappa.
    ``printed=True``: eq. Trivial BetaFin as printed, + kappa and the 2 xi series from k = 1
    (its k = 0 term lambda(t + 2 xi) lies in the future and is left out).  The delays must lie
    on the grid (2 xi/dt, 2/dt integers).  Returns (t, lambda, y, ydot).
    """
    from bowsynth.friction import resolve_contact
    n = int(round(duration / dt))
    ys = T.linear_y_star(xi)
    m1, m2, m0 = (int(round(d / dt)) for d in (2 * xi, 2 - 2 * xi, 2.0))
    lam, yo, ydo = np.zeros(n), np.zeros(n), np.zeros(n)
    y = yd = kap = kd = lam_prev = 0.0
    c, sn = math.cos(PI * dt), math.sin(PI * dt)
    branch = "stick"
    for i in range(n):
        acc = sum(lam[i - j] for j in range(m0, i + 1, m0))
        acc -= 0.5 * sum(lam[i - j] for j in range(m1 + (m0 if printed else 0), i + 1, m0))
        acc -= 0.5 * sum(lam[i - j] for j in range(m2, i + 1, m0))
        w = v0 - yd - acc - (1.0 if printed else -1.0) * kap
        _, lam_i, branch, _ = resolve_contact(w, 0.5, "coulomb", branch)
        kd += PI2 * ys * (lam_i - lam_prev)          # the jump of lambda kicks kappa'
        lam[i], yo[i], ydo[i], lam_prev = lam_i, y, yd, lam_i
        ye = ys * lam_i
        y, yd = ye + (y - ye) * c + yd / PI * sn, -(y - ye) * PI * sn + yd * c
        kap, kd = kap * c + kd / PI * sn, -kap * PI * sn + kd * c
    return np.arange(n) * dt, lam, yo, ydo


def full_linear(v0=V0_LIN, xi=XI_LIN, duration=16.0, dt=1e-3):
    r"""The full model eqs. Trivial String + Trivial SWcond from rest, exactly (waveguide reference).

    lambda(t) comes from bowsynth.reference.waveguide_exact (d'Alembert, event-driven, exact);
    y is the ROM coordinate of eq. Trivial Immersion, y = sin(pi xi*) a1 with a1 the first
    sine coefficient of u, which obeys y'' + pi^2 (y - lambda y*) = 0 (eq. Trivial 1DOF,
    exact because the correction w has no first-mode part), integrated with a first-order
    hold in lambda (scipy.signal.lsim).
    """
    sol = waveguide_exact(1.0, v0, xi, friction="coulomb", duration=duration)
    t = np.arange(0.0, duration, dt)
    lam = sol.friction(t)
    ys = T.linear_y_star(xi)
    sysm = signal.StateSpace([[0, 1], [-PI2, 0]], [[0], [PI2 * ys]], np.eye(2), np.zeros((2, 1)))
    _, _, x = signal.lsim(sysm, lam, t, X0=[0, 0], interp=True)
    return dict(t=t, lam=lam, y=x[:, 0], yd=x[:, 1], v=sol.contact_velocity(t), y_star=ys, sol=sol)


def fig_trivial_full(out_dir, *, v0=V0_LIN, xi=XI_LIN, duration=16.0):
    """Figure Trivial FullSim: the full (exact) string in the coordinates (y, lambda, ydot) of section 2,
    with the section-2 ROM as printed (dashed)."""
    plt = _plt()
    d = full_linear(v0, xi, duration)
    tp, lp, yp, ydp = section2_rom(v0, xi, duration, 1e-3, printed=True)
    ys = d["y_star"]
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    yr = np.array([min(d["y"].min(), yp.min()), max(d["y"].max(), yp.max())])
    Yp, Lp = np.meshgrid(yr, [-1, 1])
    ax.plot_surface(Yp, Lp, np.full_like(Yp, v0), color="tab:red", alpha=0.15)
    ax.plot(d["y"], d["lam"], d["yd"], color="tab:blue", lw=0.7)
    early = tp < 2.5                               # the printed ROM's first 2.5 time units only
    ax.plot(yp[early], lp[early], ydp[early], "--", color="tab:red", lw=0.6)
    ax.set(xlabel="y", ylabel="λ", zlabel="ẏ",
           title=f"Trivial FullSim: exact string from rest (ξ* = {xi:g}, v0 = {v0:g})")
    bx = fig.add_subplot(1, 2, 2)
    bx.plot(d["t"], d["lam"], label="λ (exact string)")
    bx.plot(d["t"], d["yd"] / v0, label="ẏ / v0 (first mode at ξ*)")
    bx.plot(d["t"], d["v"] / v0, lw=0.6, label="contact velocity / v0")
    bx.plot(tp, lp, "--", color="tab:red", lw=1, label="λ, section-2 ROM as printed")
    bx.set(xlabel="t", xlim=(0, min(duration, 8.0)), title="time histories")
    bx.legend(fontsize=7)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    ev = d["sol"].events
    n = min(lp.size, d["lam"].size)
    return {"y_star": ys, "v0": v0, "xi": xi, "n_stick_events": sum(1 for e in ev if e.kind == "stick"),
            "lam_range": [float(d["lam"].min()), float(d["lam"].max())],
            "printed_rom_max_abs_lambda_error": float(np.max(np.abs(lp[:n] - d["lam"][:n]))),
            "png": _save(fig, out_dir, "Trivial-FullSim")}


FIGURES = {
    "scGammaPlot": fig_gamma,
    "NLS-roots": fig_roots,
    "NLS-charRoot": fig_char_root,
    "NLS-Crit-Phase": fig_crit_phase,
    "NLS-ConcSim": fig_conc_sim,
    "Trivial-Fil-Phase": fig_trivial_fil,
    "Trivial-FullSim": fig_trivial_full,
}


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description="Redraw the paper's figures from the corrected formulas.")
    ap.add_argument("--figure", default="all", choices=["all", *FIGURES],
                    help="figure label (the paper's \\label{fig:...}, spaces as '-') or all")
    ap.add_argument("--out", default="docs/figures/paper", help="output directory for the PNGs")
    a = ap.parse_args(argv)
    names = list(FIGURES) if a.figure == "all" else [a.figure]
    report = {}
    for nm in names:
        report[nm] = FIGURES[nm](a.out)
        print(f"wrote {report[nm]['png']}", file=sys.stderr)
    print(json.dumps(_jsonable(report), indent=1))
    return report


if __name__ == "__main__":
    main()
