"""The measured distance of ``rom`` and ``exact`` from the full modal string, bounded at three points.

The numbers come from ``benchmarks/rom_vs_string.py`` (analysis: ``bowsynth.analysis``) (see ``docs/rom-vs-string.md``);
this test re-measures them cheaply and checks they stay where they were found.
Hyperbolic friction (r = 0.5, v_c = 0.05), xi = 0.2, bowing from rest, audio
step dt = 2*220/48000 for the engine.

Modal settings: N = 400, dt = 1/2000 (N dt = 0.2), the cheapest resolution the
benchmark checked against its N = 800, dt = 1/4000 reference.  Its own
uncertainty: pitch moved by 0.07-0.16 cent and slip fraction by <= 0.001 from
N = 400 to N = 800 at the Helmholtz points (+1.58..+1.78 cents over
N = 400..1600 at mu = 0.8, v0 = 0.1, beta = 0.01), so a 1-cent bound on
|exact - modal| is meaningful: measured here ~0.06-0.1 cent at the Helmholtz
points and ~0.6 cent at the double-slip point, against a reference
uncertainty of ~0.2 cent.  Slip fractions agree to ~0.004 (bound 0.02), the
double-slip split to ~0.001 (bound 0.02).  The ROM bounds (50..90 cents,
slip 0.40..0.50) bracket its measured +71.4 cents / 0.453 with room for
integrator changes, and are far from the string's (+1.7 cents, 0.22).
Durations: each point is steady (release-spacing spread < 1e-3) well before
the end of the run used here, and measured in its last 20 time units.
Not bounded here: `exact`'s static bridge offset (in the doc), and the point
mu = 0.8, v0 = 0.05, where both models need more than 100 time units to
settle (the benchmark: exact +4.13, string +4.02 cents at t = 240).
"""
import math

import pytest

from bowsynth.analysis import analyse_events, debounce, events_of
from bowsynth.engine import simulate
from bowsynth.reference import modal_string

HYP = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
XI = 0.2
DT = 2 * 220 / 48000
N_MODAL, DT_MODAL = 400, 1.0 / 2000


def _engine(model, mu, v0, beta, T):
    r = simulate(model, dict(mu=mu, v0=v0, xi=XI, beta=beta, Gamma=0.0, friction=HYP), T, dt=DT,
                 outputs=["bridge_force"])
    t, k = events_of(r)
    return analyse_events(t, k, beta, T, T - 20.0)


def _modal(mu, v0, beta, T):
    r = modal_string(mu, v0, XI, beta=beta, friction=HYP, n_modes=N_MODAL, dt=DT_MODAL, duration=T,
                     output_every=50)
    t, k = events_of(r)
    t, k, _ = debounce(t, k, 4.0 / N_MODAL)
    return analyse_events(t, k, beta, T, T - 20.0)


# (mu, v0, beta, run length for exact/modal, expected regime,
#  bound on |exact - modal| cents, bound on |exact - modal| slip fraction)
POINTS = [
    (0.8, 0.1, 0.01, 70.0, "helmholtz", 1.0, 0.02),
    (0.5, 0.05, 0.01, 70.0, "helmholtz", 1.0, 0.02),
    # high force: +3.8 cents flat in both (measured exact - modal = -0.11 cent at t = 100)
    (1.2, 0.1, 0.01, 100.0, "helmholtz", 1.0, 0.02),
    # double slip (two releases per nominal period): exact and modal agree on the regime and the split;
    # the pitch agrees less well there (exact - modal = +0.5 cent measured at N = 800)
    (0.3, 0.1, 0.02, 70.0, "multi_slip", 1.0, 0.02),
]


@pytest.mark.parametrize("mu,v0,beta,T,regime,dcents,dslip", POINTS,
                         ids=[f"mu{p[0]}-v0{p[1]}-beta{p[2]}" for p in POINTS])
def test_exact_is_close_to_the_modal_string(mu, v0, beta, T, regime, dcents, dslip):
    e = _engine("exact", mu, v0, beta, T)
    m = _modal(mu, v0, beta, T)
    assert e["regime"] == m["regime"] == regime
    assert e["k"] == m["k"] and e["m"] == m["m"]
    assert abs(e["cents"] - m["cents"]) < dcents, (e["cents"], m["cents"])
    assert abs(e["slip"] - m["slip"]) < dslip, (e["slip"], m["slip"])
    if regime == "multi_slip":
        assert abs(e["split"] - m["split"]) < 0.02, (e["split"], m["split"])
    if regime == "helmholtz":
        # Helmholtz motion: slip ~ xi, pitch within a few cents of the string's own period
        assert abs(m["slip"] - XI) < 0.04 and abs(e["slip"] - XI) < 0.04
        # (flattening grows with bow force: +1.7 cents at mu = 0.8, +3.8 at mu = 1.2)
        assert 0.0 < e["cents"] < (3.0 if mu <= 0.8 else 5.0)


def _modal_limit(mu, v0, beta, T):
    """The modal string refined at fixed N dt = 0.2 (N = 400, 800, 1600) and extrapolated
    (Richardson with the observed order, as benchmarks/reference_convergence.py): its pitch
    in cents, its slip at N = 1600 and the three regimes."""
    levels = []
    for n in (400, 800, 1600):
        r = modal_string(mu, v0, XI, beta=beta, friction=HYP, n_modes=n, dt=0.2 / n, duration=T,
                         output_every=50)
        t, k = events_of(r)
        t, k, _ = debounce(t, k, 4.0 / n)
        levels.append(analyse_events(t, k, beta, T, T - 20.0))
    c0, c1, c2 = (a["cents"] for a in levels)
    p = min(2.0, max(0.5, math.log2((c0 - c1) / (c1 - c2)))) if (c0 - c1) * (c1 - c2) > 0 else 1.0
    return c2 - (c1 - c2) / (2.0 ** p - 1.0), levels[-1]["slip"], [a["regime"] for a in levels]


def test_exact_is_in_tune_with_the_string_at_heavy_damping():
    """beta = 0.03, mu = 0.8 (Helmholtz motion, ~3.6 cents flat) against the modal string
    refined to its limit (N = 400 .. 1600: 3.94, 3.74, 3.66 cents; limit 3.63; the 400-mode
    string alone is 0.3 cent flat of it): the delays at the undamped speed
    (``_kernels.exact_delays``) put `exact` at +0.13 cent of it, the free modes' speed w' at
    +0.91, the speed w'^(-1/2) at -0.27 (docs/engine.md, "The delays at O(beta^2)").  Bound
    0.4 cent."""
    e = _engine("exact", 0.8, 0.1, 0.03, 70.0)
    limit, slip, regimes = _modal_limit(0.8, 0.1, 0.03, 70.0)
    assert e["regime"] == "helmholtz" and regimes == ["helmholtz"] * 3
    assert abs(e["cents"] - limit) < 0.4, (e["cents"], limit)
    assert 3.0 < limit < 5.0 and abs(e["slip"] - slip) < 0.005


def test_exact_holds_helmholtz_motion_at_low_damping_and_low_force():
    """A point of benchmarks/exact_grid.py: mu 0.2388 (the middle of Schelleng's range),
    v0 0.1, xi 0.2, beta 0.003.  The 800-mode string plays Helmholtz motion +0.02 cent flat
    (benchmarks/results_exact_grid.json), and so did `exact` before the jumps were recorded
    where the bow writes them (+0.015).  Now every ~12 periods a capture is followed by a
    release and a second capture in the same step: a recorded jump of 3e-5 turned its cell
    from the PPM parabola into the rest's linear part, a change of the cell's curvature
    (1e-3), more than the stick margin at this force.  Mended by keeping the rest's whole
    parabola in the jump's cell (``_kernels.recon_marked``): +0.00 cent."""
    T = 240.0
    r = simulate("exact", dict(mu=0.2388, v0=0.1, xi=0.2, beta=0.003, Gamma=0.0, friction=HYP), T,
                 dt=DT, outputs=["bridge_force"])
    t, k = events_of(r)
    e = analyse_events(t, k, 0.003, T, T - 40.0)
    assert e["regime"] == "helmholtz" and abs(e["cents"] - 0.021) < 0.2, (e["regime"], e["cents"])


def test_rom_is_a_flat_friction_oscillator():
    """At mu = 0.8, v0 = 0.1, beta = 0.01 the single-mode ROM plays one release per period (measured
    +71.4 cents, slip 0.453 at the end of a 600-unit run); the string plays Helmholtz motion
    (+1.7 cents, slip 0.22).  Bounds: 50..90 cents flat, slip 0.40..0.50."""
    beta = 0.01
    r = _engine("rom", 0.8, 0.1, beta, 400.0)   # first release at t ~ 48 (kappa leaks over ~1/beta)
    assert r["regime"] == "helmholtz" and r["k"] == 1   # one release per period, period near 2
    assert 50.0 < r["cents"] < 90.0, r["cents"]
    assert 0.40 < r["slip"] < 0.50, r["slip"]
    m = _modal(0.8, 0.1, beta, 70.0)
    assert r["cents"] - m["cents"] > 45.0
    assert r["slip"] - m["slip"] > 0.15


def test_rom_bursts_at_high_force():
    """Found by the benchmark: at mu = 1.2, v0 = 0.1, beta = 0.01 the ROM plays trains of releases separated
    by stick phases of ~10-16 time units (the string plays steady Helmholtz motion there)."""
    beta = 0.01
    r = simulate("rom", dict(mu=1.2, v0=0.1, xi=XI, beta=beta, Gamma=0.0, friction=HYP), 800.0, dt=DT,
                 outputs=["bridge_force"])
    t, k = events_of(r)
    a = analyse_events(t, k, beta, 800.0, 600.0)
    assert a["regime"] == "bursting"
    assert 8.0 < a["gap"] < 25.0, a["gap"]
