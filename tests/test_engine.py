"""The engine: the exact delay model and the ROM at audio rate, tested against
references the engine did not compute (bowsynth.reference, bowsynth.friction)."""
import math

import numpy as np
import pytest

from bowsynth import _kernels as K
from bowsynth.engine import Voice, simulate
from bowsynth.errors import InstabilityError, ParameterError
from bowsynth.friction import contact_solutions
from bowsynth.analysis import debounce, events_of
from bowsynth.reference import modal_string, waveguide_exact

HYP = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}


def steady_period(events, t_from):
    """Mean period and its spread from the release ("slip") events after t_from."""
    rel = events["time"][(events["kind"] == "slip") & (events["time"] > t_from)]
    p = np.diff(rel)
    return p.mean(), p.std(), rel


def cents(period, reference):
    return 1200.0 * np.log2(period / reference)


# ---------------------------------------------------------------------------
# exact model against the exact travelling-wave solution
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("friction", ["coulomb", HYP], ids=["coulomb", "hyperbolic"])
def test_exact_equals_reference_waveguide_on_grid(friction):
    # lossless, xi and 1 on the grid of dt: the delay model is exact; 50 periods
    mu, v0, xi, dt = 0.3117, 0.0513, 0.2, 1 / 200
    ref = waveguide_exact(mu, v0, xi, friction, duration=100.0)
    r = simulate("exact", dict(mu=mu, v0=v0, xi=xi, beta=0.0, friction=friction), 100.0, dt=dt)
    rs = ref.sample(r.t)
    for name in ("contact_velocity", "friction", "bridge_force"):
        assert np.max(np.abs(r.signals[name] - rs.signals[name])) <= 1e-9, name
    ref_events = [e for e in ref.events if e.time < 100.0 - 1e-9]   # the engine's last step ends at 100
    assert len(r.events) == len(ref_events) > (50 if friction != "coulomb" else 0)
    t_ref = np.array([e.time for e in ref_events])
    # the engine puts grid-aligned events on the sample instant: exact times
    assert np.max(np.abs(r.events["time"] - t_ref)) <= 1e-9
    assert [str(k) for k in r.events["kind"]] == [e.kind for e in ref_events]
    lam_ref = np.array([e.lam_after for e in ref_events])
    assert np.max(np.abs(r.events["lam_after"] - lam_ref)) <= 1e-9


def test_exact_off_grid_keeps_sub_sample_jumps():
    # xi off the grid: every jump keeps its sub-sample time through the cell
    # averages (sub-cell reconstruction); the Coulomb case stays exact
    mu, v0, xi, dt = 0.3117, 0.0513, 0.2137, 1 / 200
    ref = waveguide_exact(mu, v0, xi, "coulomb", duration=60.0)
    r = simulate("exact", dict(mu=mu, v0=v0, xi=xi, beta=0.0), 60.0, dt=dt)
    rs = ref.sample(r.t)
    err = np.abs(r.signals["contact_velocity"] - rs.signals["contact_velocity"])
    # a point sample that falls on a jump to rounding may take either side of it
    assert np.mean(err > 1e-9) < 1e-3
    assert np.median(err) <= 1e-13
    # velocity weakening: the first events (before two jumps share a cell) agree to 1e-9
    ref = waveguide_exact(mu, v0, xi, HYP, duration=8.0)
    r = simulate("exact", dict(mu=mu, v0=v0, xi=xi, beta=0.0, friction=HYP), 8.0, dt=1 / 2000)
    n = 8
    t_ref = np.array([e.time for e in ref.events[:n]])
    assert np.max(np.abs(r.events["time"][:n] - t_ref)) <= 1e-9
    lam_ref = np.array([e.lam_after for e in ref.events[:n]])
    assert np.max(np.abs(r.events["lam_after"][:n] - lam_ref)) <= 1e-9


def test_pieces_longer_than_piece_min_are_read_on_their_side_of_a_jump():
    """A step's piece is fitted through w at its ends and its middle (exact_process).  line_at
    puts a jump within LINE_TOL of theta on the side asked for, so a piece of under 2 LINE_TOL
    ending at a jump would read its middle after the jump: a fake curvature of the jump's size
    (this made a capture, release and capture within 1e-14 of each other at a step end).
    Pieces up to PIECE_MIN are skipped; over any longer one the middle is on the piece's side."""
    assert K.PIECE_MIN > 2.0 * K.LINE_TOL
    cells = np.zeros((K.CELL_ROWS, 10))
    start1, t_jump = 0.8181818181819835, 0.18181818181699327      # the jump at 1 - 1.02e-12
    cells[1, [0, 1, 2, 4, 5, 6, 7]] = [1, 0.6878, 0.0036, -0.3104, 0.0036, t_jump, start1]
    cells[0, 7] = start1 - 1.0
    tb = start1 + t_jump
    before = K.line_at(cells, 0, tb, False)
    for length in (K.PIECE_MIN * (1.0 + 1e-6), 2.0 * K.PIECE_MIN, 1e-9):
        mid = K.line_at(cells, 0, tb - 0.5 * length, True)
        assert abs(mid - before) < 1e-9, length
    assert abs(K.line_at(cells, 0, tb - 0.5 * 1.14e-12, True) - before) > 0.9    # why they are skipped


@pytest.mark.parametrize("model", ["exact", "rom"])
def test_block_size_invariance_bit_identical(model):
    p = dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    dur = 3000 * dt
    base = simulate(model, p, dur, dt=dt, block_size=8193)
    for bs in (1, 64, 65, 8192):
        r = simulate(model, p, dur, dt=dt, block_size=bs)
        for name in base.signals:
            assert np.array_equal(r.signals[name], base.signals[name]), (bs, name)
        assert np.array_equal(r.events, base.events), bs
    again = simulate(model, p, dur, dt=dt, block_size=8193)
    assert np.array_equal(again.signals["bridge_force"], base.signals["bridge_force"])


def test_state_save_and_restore():
    p = dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP)
    v = Voice("exact", p, dt=2 * 220 / 48000)
    v.process(5000)
    saved = v.get_state()
    a, _ = v.process(3000)
    v.set_state(saved)
    b, _ = v.process(3000)
    assert np.array_equal(a, b)


def test_exact_pitch_independent_of_sample_rate():
    # a 220 Hz note rendered at 44.1, 48 and 96 kHz: the steady period agrees within 0.1 cent
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    periods = []
    for fs in (44100.0, 48000.0, 96000.0):
        r = simulate("exact", p, 100.0, dt=2 * 220 / fs, block_size=4096)
        P, spread, _ = steady_period(r.events, 60.0)
        assert spread < 1e-3
        periods.append(P)
    periods = np.array(periods)
    assert np.ptp(cents(periods, periods[0])) < 0.1, cents(periods, periods[0])


def test_exact_damped_event_times_converge_under_step_refinement():
    # with damping each delay line's loss kernel is defined in time (core, boxes, reach),
    # so refining the step resolves the same model; the reference is a 256x finer step.
    # From rest, the first 14 events (7 stick-slip cycles, the transient included).
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    runs = {f: simulate("exact", p, 8.0, dt=dt / f, outputs=["contact_velocity"],
                        block_size=8192).events[:14] for f in (4, 16, 64, 256)}
    ref = runs[256]
    assert len(ref) == 14
    err = {}
    for f in (4, 16, 64):
        assert list(runs[f]["kind"]) == list(ref["kind"])
        err[f] = np.max(np.abs(runs[f]["time"] - ref["time"])) / dt
    # measured (audio steps): 4x 0.050, 16x 0.012, 64x 0.0009: second order from 16x on
    # (x13 per 4x refinement); before issue 11's loss fits 0.0105, 0.0011, 0.0002 (the fitted
    # rings' fractional edges make the step's error constant larger, not its order)
    assert err[4] < 0.08 and err[16] < err[4] / 3 and err[64] < err[16] / 8 and err[64] < 0.0015, err
    # measured against the 800-mode string in the test below: 4x 1.46, 64x 1.41 audio steps


def _modal_transient():
    m = modal_string(0.8, 0.1, 0.2, beta=0.01, friction=HYP, n_modes=800, dt=1 / 4000, duration=8.0,
                     output_every=50)
    t, k = events_of(m)
    t, k, _ = debounce(t, k, 4.0 / 800)
    return t, k


def test_exact_damped_transient_follows_the_modal_string():
    # the same transient against an independent reference, the 800-mode string (N = 800 and
    # 1600 agree to 0.15 audio steps here).  At 4x the audio rate: the same 14 events in the
    # same order, each within 2 audio steps (measured 1.46).  At the audio step itself and
    # steps within 3 % of it: the first six events (to t = 4.1; then the transient passes by a
    # slip the string does not take, and takes it at the audio step) within 1.5 audio steps
    # (measured 1.18-1.20).  The loss filters before issue 11 (the bridge line's fundamental
    # pinned, the round trip fitted on 5-13 geometric boxes) released first at t = 1.361 where
    # the string does at 1.306 (6 audio steps) and took the extra slip at every step.
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    t, k = _modal_transient()
    ev = simulate("exact", p, 8.0, dt=dt / 4, outputs=["contact_velocity"], block_size=8192).events[:14]
    assert list(ev["kind"]) == list(k[:14])
    assert np.max(np.abs(ev["time"] - t[:14])) < 2 * dt
    for f in (0.97, 0.99, 1.0, 1.01, 1.03):
        ev = simulate("exact", p, 4.2, dt=dt / f, outputs=["contact_velocity"], block_size=8192).events[:6]
        assert list(ev["kind"]) == list(k[:6])
        assert np.max(np.abs(ev["time"] - t[:6])) < 1.5 * dt, f


@pytest.mark.parametrize("fs", [48000.0, 192000.0])
@pytest.mark.parametrize("beta", [0.0005, 0.01])
def test_exact_loss_filters_give_the_modal_damping(beta, fs):
    # the modal string's mode k decays at beta k pi in time; the loop's pole at harmonic k
    # decays at a w / D (a: the round trip's Poisson half-width, D: its delay, 2 time units
    # at the undamped speed of exact_delays), so the round trip loses exp(-2 beta k pi) at
    # w = k pi w' (a = 2 beta / w'); each line passes DC exactly
    om = np.sqrt(1 - beta ** 2)
    dt = 2 * 220 / fs
    v = Voice("exact", dict(mu=0.8, v0=0.1, xi=0.2, beta=beta, friction=HYP), dt=dt)
    v.process(1)
    nb, nn = v.xi[K.XI_NBOXB], v.xi[K.XI_NBOXN]
    assert nb > 0 and nn > 0
    for q, nbox in ((0, nb), (1, nn)):
        assert abs(K.line_gain(v.taps, q, v.xi[K.XI_MB + q], nbox, 0.0) - 1.0) < 1e-12
    for k in range(1, 31):
        th = k * np.pi * om * dt
        g = np.prod([K.line_gain(v.taps, q, v.xi[K.XI_MB + q], nbox, th)
                     for q, nbox in ((0, nb), (1, nn))])
        ratio = -np.log(g) / (2 * beta * k * np.pi)
        assert abs(ratio - 1.0) < (1e-6 if k == 1 else 0.03), (k, ratio)


def _line_kernel(taps, q, m, nbox):
    """Line q's loss kernel written out cell by cell (core taps plus boxes of real half-width)."""
    reach = int(np.ceil(taps[K.T_BOXR + 2 * q, nbox - 1])) + 1 if nbox else m
    k = np.zeros(2 * reach + 1)
    k[reach - m: reach + m + 1] += taps[q, :2 * m + 1]
    for b in range(nbox):
        rr, h = taps[K.T_BOXR + 2 * q, b], taps[K.T_BOXH + 2 * q, b]
        r = int(rr)
        k[reach - r: reach + r + 1] += h
        k[[reach - r - 1, reach + r + 1]] += h * (rr - r)
    return k


@pytest.mark.parametrize("dt", [0.002, 0.01])
def test_exact_loss_filters_are_passive(dt):
    # each line is its own loop while the bow sticks, so each must have gain <= 1 at every
    # frequency (a short, heavily damped line once got gains up to 13 from the corrections
    # and the note grew without bound); checked by an FFT of the written-out kernel
    for beta in (0.0005, 0.01, 0.05, 0.3, 0.9):
        for xi in (0.03, 0.1, 0.2, 0.5):
            if 2 * xi / dt < 12:                       # the bridge line's delay (exact_delays)
                continue
            v = Voice("exact", dict(mu=0.8, v0=0.1, xi=xi, beta=beta, friction=HYP), dt=dt)
            v.process(1)
            for q in (0, 1):
                k = _line_kernel(v.taps, q, v.xi[K.XI_MB + q], v.xi[K.XI_NBOXB + q])
                H = np.abs(np.fft.rfft(k, 64 * k.size))
                assert abs(k.sum() - 1.0) < 1e-12
                assert H.max() <= 1.0 + 1e-9, (beta, xi, q, H.max())


def test_exact_short_heavily_damped_line_stays_bounded():
    # xi = 0.1 at dt = 0.01: a 21-sample bridge line with beta = 0.05 (the case that blew up)
    r = simulate("exact", dict(mu=0.8, v0=0.1, xi=0.1, beta=0.05), 40.0, dt=0.01)
    assert np.max(np.abs(r.signals["bridge_force"])) < 1.0       # measured 0.76


@pytest.mark.parametrize("model", ["exact", "rom"])
def test_coulomb_with_damping_ends_in_steady_sliding(model):
    # DESIGN.md section 3: with static = kinetic friction the bow cannot inject energy
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.05)
    r = simulate(model, p, 80.0, dt=2 * 220 / 48000, block_size=4096)
    late = r.t > 60.0
    assert not np.any(r.events["time"] > 60.0)
    lam = r.signals["friction"][late]
    assert np.all(np.abs(lam - 1.0) < 1e-9)       # sliding with lambda = 1


@pytest.mark.parametrize("model", ["exact", "rom"])
def test_velocity_weakening_sustains_a_note_with_constant_amplitude(model):
    # 10 s of a 220 Hz note (dimensionless 4400) is long; the steady state is reached
    # well before t = 120 and checked over the 10 s that follow
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    dur = 120.0 + 10.0 * 2 * 220
    r = simulate(model, p, dur, dt=dt, block_size=8192, outputs=["bridge_force"])
    P, spread, rel = steady_period(r.events, 120.0)
    assert rel[-1] > dur - 2 * P           # still playing at the end
    assert spread / P < 1e-4
    bf = r.signals["bridge_force"]
    n = int(round(100 * P / dt))                # 100 periods: the RMS is phase-independent to ~1e-4
    seg1 = bf[int(130.0 / dt): int(130.0 / dt) + n]
    seg2 = bf[-n - 10:-10]
    a1, a2 = np.std(seg1), np.std(seg2)
    assert abs(a2 / a1 - 1.0) < 1e-3


def test_rom_limit_cycle_is_a_friction_oscillator():
    # DESIGN.md section 3 / issue: about 70 cents flat, slip about 45 % of the period
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    r = simulate("rom", p, 400.0, dt=2 * 220 / 48000, block_size=8192)
    P, spread, rel = steady_period(r.events, 300.0)
    om = np.sqrt(1 - 0.01 ** 2)
    c = cents(P, 2 / om)
    stk = r.events["time"][(r.events["kind"] == "stick") & (r.events["time"] > rel[0])][0]
    slip_fraction = (stk - rel[0]) / P
    assert 60.0 < c < 80.0, c
    assert 0.40 < slip_fraction < 0.50, slip_fraction
    assert spread < 1e-5


def test_rom_event_times_match_a_1000x_finer_step():
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    coarse = simulate("rom", p, 52.0, dt=dt, block_size=8192)
    # the reference: the same equations with 1000x smaller steps from a restored state
    v = Voice("rom", p, dt=dt, harmonics=0)
    v.process(int(46.0 / dt))
    fine = Voice("rom", p, dt=dt / 1000, harmonics=0)
    fine.set_state(v.get_state())
    ctrl = fine.constant_controls(int(6.0 / (dt / 1000)))
    _, ev_fine = fine.process(ctrl.shape[1], ctrl)
    ev_c = coarse.events[coarse.events["time"] > v.time]
    n = min(len(ev_c), len(ev_fine))
    assert n >= 4
    dt_err = np.abs(ev_c["time"][:n] - ev_fine["time"][:n])
    # as accurate as stepping 1000x finer: within a thousandth of a coarse step
    assert np.max(dt_err) < dt / 1000, np.max(dt_err) / dt


@pytest.mark.parametrize("law, vc, Gamma", [("hyperbolic", 0.05, 0.0),     # slip ends at a fold
                                             ("exponential", 0.05, 0.0),
                                             ("hyperbolic", 0.05, 1.0),
                                             ("hyperbolic", 0.5, 0.0)])     # ends at h = 0
def test_rom_event_times_converge_at_order_4(law, vc, Gamma):
    """Issue 12: the rom's event times converge at its nominal order (RK4) under step
    refinement, also where slip ends at a fold of the friction law (integrated there in the
    slip velocity: in time the solution has a square-root singularity, which held the
    order at 1.5) and where it ends at h = 0 (the root continued past the branch's end, not
    clamped: a clamp put a kink into the Runge-Kutta stages and held the order at 2).
    Measured: largest event-time error over 40 time units against dt = 1/1280, dt = 1/40,
    1/80, 1/160: 1.0e-6, 7.3e-8, 4.8e-9 (fold; before 1.6e-4, 5.3e-5, 1.8e-5), 6.1e-7,
    3.7e-8, 2.3e-9 (no fold; before 1.8e-6, 5.0e-7, 1.3e-7)."""
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.05, Gamma=Gamma,
             friction={"law": law, "ratio": 0.5, "vc": vc})

    def events(dt):
        return simulate("rom", p, 40.0, dt=dt, outputs=["friction"], block_size=4096).events

    ref = events(1 / 640)
    err = []
    for dt in (1 / 40, 1 / 80):
        e = events(dt)
        assert len(e) == len(ref) >= 12 and np.array_equal(e["kind"], ref["kind"])
        err.append(np.max(np.abs(e["time"] - ref["time"])))
    order = np.log2(err[0] / err[1])
    assert err[0] < 3e-6 and order > 3.5, (err, order)


def _rom_reference_events(mu, v0, xi, beta, r, vc, T):
    """The section-5 ROM at Gamma = 0 with hyperbolic friction, written out here and
    integrated phase by phase by scipy's DOP853 (rtol 1e-13) with its own event location:
    stick until |w| = d, slip until w = g_min (the fold, or d without one), McIntyre-Woodhouse
    branch choice.  State (ybar1, ybar2, kappatilde), w = v0 - s1 ybar2 + kappatilde."""
    from scipy.integrate import solve_ivp
    s1 = math.sin(math.pi * xi)
    d = mu * math.acos(beta) / (math.pi * math.sqrt(1 - beta * beta))
    k = d * (1 - r) * vc
    hs = math.sqrt(k) - vc if k > vc * vc else 0.0

    def phi(h):
        return r + (1 - r) * vc / (vc + h)
    gmin = hs + d * phi(hs)

    def lam(y, br):
        w = v0 - s1 * y[1] + y[2]
        if br == 0:
            return w / d
        b, c = vc + d * r - br * w, vc * (d - br * w)       # (h + vc)(h + d r - w) + d (1-r) vc = 0
        return br * phi(max(0.5 * (-b + math.sqrt(max(b * b - 4 * c, 0.0))), hs))

    def rhs(t, y, br):
        lm = lam(y, br)
        return [y[1], -(math.pi ** 2 * y[0] - 2 * mu * lm * s1 + 2 * beta * math.pi * y[1]),
                -2 * math.pi * beta * (y[2] - d * lm)]

    def end(t, y, br):
        w = v0 - s1 * y[1] + y[2]
        return d - abs(w) if br == 0 else br * w - gmin
    end.terminal, end.direction = True, -1
    t, y, br, times, kinds = 0.0, np.zeros(3), 0, [], []
    while True:
        sol = solve_ivp(rhs, (t, T), y, method="DOP853", rtol=1e-13, atol=1e-15, events=end, args=(br,))
        if sol.status != 1:
            return np.array(times), kinds
        t, y = sol.t_events[0][0], sol.y_events[0][0]
        times.append(t)
        kinds.append("slip" if br == 0 else "stick")
        br = (1 if v0 - s1 * y[1] + y[2] > 0 else -1) if br == 0 else 0


@pytest.mark.parametrize("vc", [0.05, 0.5])     # slip ends at a fold / at h = 0
def test_rom_event_times_against_an_independent_integration(vc):
    """The engine's rom against scipy's DOP853 on the same equations (an integrator and an
    event location bowsynth did not write): every switch of 40 time units from rest.
    Measured at dt = 1/40, 1/80, 1/160: 1.0e-6, 7.3e-8, 4.8e-9 (vc = 0.05), 6.1e-7, 3.7e-8,
    2.3e-9 (vc = 0.5), the self-convergence figures: the engine converges to the solution."""
    ref_t, ref_k = _rom_reference_events(0.8, 0.1, 0.2, 0.05, 0.5, vc, 40.0)
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.05, friction={"law": "hyperbolic", "ratio": 0.5, "vc": vc})
    err = []
    for dt in (1 / 40, 1 / 80):
        e = simulate("rom", p, 40.0, dt=dt, outputs=["friction"], block_size=4096).events
        assert list(e["kind"]) == ref_k and len(ref_k) >= 12
        err.append(np.max(np.abs(e["time"] - ref_t)))
    assert err[0] < 2e-6 and np.log2(err[0] / err[1]) > 3.5, err


def test_rom_plays_an_instrument_preset():
    """The default preset through the rom (Gamma = 75, a tiny vc): its slip velocity can turn
    inside a fold's zone (x' = 0), where the slip velocity is no variable to integrate in; a
    first version of the fold integration then stepped backwards in time (a chattering-contact
    error at 1.56 s). It bursts (runs of one release per period, 2.05-2.15 time units: the
    rom's friction oscillator is flat), with 126 releases as before the fold integration."""
    from bowsynth.audio import render_full
    r = render_full("default", 2.0, model="rom", keep_events=True)
    assert np.all(np.isfinite(r.samples)) and np.max(np.abs(r.samples)) > 0.5
    rel = r.events["time"][r.events["kind"] == "slip"]
    iv = np.diff(rel)
    assert rel.size > 100 and 2.0 < np.median(iv) < 2.2, (rel.size, np.median(iv))


@pytest.mark.parametrize("model", ["exact", "rom"])
def test_jumps_land_on_the_friction_curve(model):
    # a release jumps from lambda = 1 to the stable slip root at w = d (the load line),
    # computed here by the independent reference friction module
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, friction=HYP)
    r = simulate(model, p, 100.0, dt=2 * 220 / 48000, block_size=4096)
    d = 0.8 * np.arccos(0.01) / (np.pi * np.sqrt(1 - 0.01 ** 2))
    sols = [s for s in contact_solutions(d, d, HYP) if s.branch == "slip+" and s.stable]
    lam_release = sols[-1].lam
    # in the steady state (the transient's first releases can be triggered by a sharp
    # arriving corner, a jump of w past the threshold, which is also exact)
    rel = r.events[(r.events["kind"] == "slip") & (r.events["time"] > 30.0)]
    assert len(rel) > 10 if model == "exact" else len(rel) > 5
    assert np.max(np.abs(rel["lam_before"] - 1.0)) < 1e-9
    assert np.max(np.abs(rel["lam_after"] - lam_release)) < 1e-9


def test_bad_inputs_give_clear_errors():
    with pytest.raises(ParameterError, match="model"):
        simulate("nope", dict(mu=1, v0=0.1, xi=0.2), 1.0, dt=0.01)
    with pytest.raises(ParameterError, match="xi"):
        simulate("exact", dict(mu=1, v0=0.1, xi=1.2), 1.0, dt=0.01)
    with pytest.raises(ParameterError, match="friction"):
        simulate("exact", dict(mu=1, v0=0.1, xi=0.2, friction={"law": "magic"}), 1.0, dt=0.01)
    with pytest.raises(ParameterError, match="delay"):
        simulate("exact", dict(mu=1, v0=0.1, xi=0.01), 1.0, dt=0.01)
    with pytest.raises(InstabilityError, match="Kirchhoff-Carrier tension reached T = .*Gamma=100000"):
        simulate("exact", dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, Gamma=1e5, friction=HYP), 5.0,
                 dt=2 * 220 / 48000)


def test_coulomb_switches_keep_lambda_continuous():
    # with static = kinetic friction and d > 0 every stick/slip switch of the (smooth) ROM is
    # continuous in lambda.  (In the delay model a sharp travelling corner makes w, and so
    # lambda = clamp(w / d), jump when it arrives, as in the exact string.)
    p = dict(mu=0.5, v0=0.05, xi=0.2, beta=0.02)
    r = simulate("rom", p, 200.0, dt=2 * 220 / 48000, block_size=4096, outputs=["friction"])
    assert len(r.events) >= 1
    assert np.max(np.abs(r.events["lam_after"] - r.events["lam_before"])) < 1e-12


def test_rom_exact_linear_phases_do_not_depend_on_substeps():
    # stick and Coulomb slip are integrated exactly (matrix exponential): the substep count
    # only changes rounding
    p = dict(mu=0.5, v0=0.05, xi=0.2, beta=0.02)
    dt = 2 * 220 / 48000
    a = simulate("rom", p, 200.0, dt=dt)
    v = Voice("rom", p, dt=dt, substeps=7)
    out, ev = v.process(a.t.size)
    assert len(ev) == len(a.events) >= 1
    assert np.max(np.abs(out[0] - a.signals["contact_velocity"])) < 1e-10
    assert np.max(np.abs(ev["time"] - a.events["time"])) < 1e-10


@pytest.mark.parametrize("Gamma", [1.0, 10.0])
def test_rom_nonlinear_string_runs_at_the_papers_parameters(Gamma):
    # the paper's nonlinear example (mu = 1, beta = 0.1, xi = sqrt(2)/2) with a
    # velocity-weakening law: finite, lambda within [-1, 1], a stick-slip cycle at
    # Gamma = 1; at Gamma = 10 the string is released once and keeps sliding
    p = dict(mu=1.0, v0=0.2, xi=np.sqrt(2) / 2, beta=0.1, Gamma=Gamma, friction=HYP)
    r = simulate("rom", p, 40.0, dt=2 * 220 / 48000, block_size=4096)
    lam = r.signals["friction"]
    assert np.all(np.isfinite(lam)) and np.all(np.abs(lam) <= 1.0 + 1e-12)
    assert len(r.events) > (20 if Gamma == 1.0 else 0)
    # every capture lands inside the stick range and every release on the slip branch
    assert np.all(np.abs(r.events["lam_after"]) < 1.0)


def test_rom_jump_map_follows_the_curved_load_line():
    # Gamma > 0: d_pm, d_plus and D2y2* depend on lambda, so a jump integrates along lambda
    # at fixed ybar1.  The kernel's load-line integrals (Gauss-Legendre in gamma) against
    # bowsynth.theory's closed forms and adaptive quadrature of theory.d_pm.
    from scipy.integrate import quad

    from bowsynth import _kernels as K
    from bowsynth import theory

    mu, xi, beta, Gamma, y1 = 1.0, np.sqrt(2) / 2, 0.1, 10.0, 0.05
    kw = dict(mu=mu, Gamma=Gamma, beta=beta, xi=xi)
    ctrl = np.array([[0.2], [mu], [xi], [0.01], [beta], [0.5], [0.05]])
    cf = np.zeros(K.CF_LEN)
    K.rom_coefs(ctrl, 0, K.LAW_HYPERBOLIC, Gamma, 1.0, cf)
    assert cf[K.CF_S3] == pytest.approx(theory.s3(xi), rel=1e-9)
    for lam in (-0.8, 0.3, 1.0):
        D, Y2, dD, dY = K.rom_integrals(y1, K.rom_gamma(lam, cf), cf)
        Dq = quad(lambda l: theory.d_pm(y1, l, **kw), 0.0, lam, epsabs=0, epsrel=1e-13)[0]
        assert D == pytest.approx(Dq, rel=1e-10)
        assert Y2 == pytest.approx(theory.y2_star(y1, lam, **kw), rel=1e-9, abs=1e-15)
        assert dY == pytest.approx(theory.d1_y2_star(y1, lam, **kw), rel=1e-8, abs=1e-15)
        e = 1e-6
        dDq = (quad(lambda l: theory.d_pm(y1 + e, l, **kw), 0.0, lam, epsrel=1e-13)[0]
               - quad(lambda l: theory.d_pm(y1 - e, l, **kw), 0.0, lam, epsrel=1e-13)[0]) / (2 * e)
        assert dD == pytest.approx(dDq, rel=1e-6, abs=1e-10)
    D1 = quad(lambda l: theory.d_pm(y1, l, **kw), 0.0, 1.0, epsrel=1e-13)[0]
    for w in (0.3 * D1, 0.95 * D1):                 # stick: D(lambda) = w
        lam = K.rom_stick_lambda(w, y1, cf)
        assert quad(lambda l: theory.d_pm(y1, l, **kw), 0.0, lam, epsrel=1e-13)[0] == pytest.approx(w, rel=1e-10)
    for w in (1.05 * D1, 1.5 * D1):                 # slip: h + D(phi(h)) = w on the stable root
        x = K.rom_slip_h(w, y1, 1, K.LAW_HYPERBOLIC, cf)
        lam = 0.5 + 0.5 * 0.05 / (0.05 + x)
        Dl = quad(lambda l: theory.d_pm(y1, l, **kw), 0.0, lam, epsrel=1e-13)[0]
        assert x + Dl == pytest.approx(w, rel=1e-10)
        assert 1.0 + theory.d_pm(y1, lam, **kw) * (-0.5 * 0.05 / (0.05 + x) ** 2) > 0.0


def test_rom_stick_dynamics_are_the_corrected_paper_equations():
    # eq. NLS-ReducedModel-atStick with the factor s1 restored:
    #   lambda' = (s1 G + sigma kappa/eps)/d_pm, kappa' = -(d_plus s1 G + d_minus sigma kappa/eps)/d_pm,
    #   ybar2' = kappa'/s1.
    # The kernel integrates load-line coordinates; its physical derivatives (by a tiny
    # exact-flow step) must match these, with d_pm, d_plus, d_minus from bowsynth.theory.
    from bowsynth import _kernels as K
    from bowsynth import theory

    mu, xi, beta, Gamma, eps, v0 = 1.0, np.sqrt(2) / 2, 0.1, 10.0, 1.0, 0.2
    kw = dict(mu=mu, Gamma=Gamma, beta=beta, xi=xi)
    ctrl = np.array([[v0], [mu], [xi], [0.01], [beta], [0.5], [0.05]])
    cf = np.zeros(K.CF_LEN)
    K.rom_coefs(ctrl, 0, K.LAW_HYPERBOLIC, Gamma, eps, cf)
    s1 = np.sin(np.pi * xi)
    sig = -2 * np.pi * beta
    lam0, y1, kap0 = 0.4, 0.05, 0.01
    # physical state (ybar1, ybar2, kappa, lambda) on the stick branch: h = v0 - s1 ybar2 + kappa = 0
    y2b = (v0 + kap0) / s1
    D, Y2, _, _ = K.rom_integrals(y1, K.rom_gamma(lam0, cf), cf)
    y = np.array([y1, y2b - Y2, kap0 + (D - s1 * Y2)])
    assert K.rom_lambda(y, 0, v0, K.LAW_HYPERBOLIC, cf) == pytest.approx(lam0, rel=1e-12)

    def physical(state):
        lam = K.rom_lambda(state, 0, v0, K.LAW_HYPERBOLIC, cf)
        yb2, kap = K.rom_physical(state, lam, cf)
        return np.array([state[0], yb2, kap, lam])

    dy = np.zeros(3)
    K.rom_rhs(y, 0, v0, K.LAW_HYPERBOLIC, cf, dy)
    h = 1e-6
    rates = (physical(y + h * dy) - physical(y - h * dy)) / (2 * h)
    g = theory.gamma(lam0, mu=mu, Gamma=Gamma, xi=xi)
    c2 = theory.c2(y1, lam0, mu=mu, Gamma=Gamma, xi=xi)
    G = c2 * (np.pi ** 2 * y1 - 2 * g * s1) + 2 * beta * np.pi * y2b
    dpm = theory.d_pm(y1, lam0, **kw)
    dplus = theory.d_plus(y1, lam0, **kw)
    dminus = theory.d_minus(y1, lam0, **kw)
    lam_rate = (s1 * G + sig * kap0 / eps) / dpm
    kap_rate = -(dplus * s1 * G + dminus * sig * kap0 / eps) / dpm
    assert rates[3] == pytest.approx(lam_rate, rel=1e-6)
    assert rates[2] == pytest.approx(kap_rate, rel=1e-6)
    assert rates[1] == pytest.approx(kap_rate / s1, rel=1e-6)
    # as printed (no s1 on G) the friction rate is wrong by an O(1) factor
    assert abs((G + sig * kap0 / eps) / dpm / lam_rate - 1.0) > 0.2


# ---------------------------------------------------------------------------
# exact with the Kirchhoff-Carrier tension (section 5's string in the delay model)
# ---------------------------------------------------------------------------
def _exact_voice_in_mode_1(A, Gamma, xi=0.2, dt=2 * 220 / 48000):
    """A free exact voice (bow lifted) holding u = A sin(pi x), u_t = 0 at t = 0.

    The lines hold the waves that left the bow in the past: u = A sin(pi x) cos(pi t)
    is (A/2)[sin pi(x - t) + sin pi(x + t)], so the wave leaving the bow (x = xi)
    towards the bridge (x = 0) is (A pi / 2) cos pi(xi + t), towards the nut
    -(A pi / 2) cos pi(t - xi); each cell holds its launch interval's mean."""
    v = Voice("exact", dict(mu=0.8, v0=0.0, xi=xi, beta=0.0, Gamma=Gamma), dt=dt)
    mask = v.buf.shape[1] - 1
    n0 = int(2.5 / dt)
    ks = np.arange(n0)
    t0 = (ks - n0) * dt
    t1 = t0 + dt

    def mean_cos(shift):
        return (np.sin(np.pi * (shift + t1)) - np.sin(np.pi * (shift + t0))) / (np.pi * dt)

    v.buf[K.L_XB, ks & mask] = (A * np.pi / 2) * mean_cos(xi)
    v.buf[K.L_XN, ks & mask] = -(A * np.pi / 2) * mean_cos(-xi)
    for q in (0, 1):
        v.buf[K.L_SB + q, np.arange(1, n0 + 1) & mask] = np.cumsum(v.buf[K.L_XB + q, ks & mask])
    v.buf[K.L_SIG, np.arange(1, n0 + 1) & mask] = np.arange(1, n0 + 1)   # at rest tension so far
    v.xi[K.XI_N] = n0
    v.xf[K.XF_PB], v.xf[K.XF_PN], v.xf[K.XF_PO] = n0 - 2 * xi / dt, n0 - 2 * (1 - xi) / dt, n0 - xi / dt
    v.xf[K.XF_C] = 1.0
    return v


def test_exact_kirchhoff_carrier_single_mode_is_the_duffing_oscillator():
    # u = q(t) sin(pi x) solves the Kirchhoff-Carrier string exactly when
    # q'' = -pi^2 (1 + Gamma pi^2 q^2 / 4) q (T = 1 + Gamma/2 int u_x^2): its period by scipy
    from scipy.integrate import solve_ivp
    A, Gamma = 0.02, 25.0

    def rhs(t, y):
        return [y[1], -np.pi ** 2 * (1 + Gamma / 4 * np.pi ** 2 * y[0] ** 2) * y[0]]

    def upward(t, y):
        return y[1]
    upward.direction = 1
    sol = solve_ivp(rhs, (0, 60), [A, 0.0], rtol=1e-12, atol=1e-14, events=upward)
    P_ref = np.diff(sol.t_events[0]).mean()
    v = _exact_voice_in_mode_1(A, Gamma)
    ctrl = v.constant_controls(int(40 / v.dt))
    ctrl[K.C_MU] = 0.0                                  # bow lifted: free vibration
    out, _ = v.process(ctrl.shape[1], ctrl)
    bf = out[2]
    i = np.where((bf[:-1] < 0) & (bf[1:] >= 0))[0]
    tc = (i + -bf[i] / (bf[i + 1] - bf[i])) * v.dt
    P = np.diff(tc[2:]).mean()
    shift = cents(2.0, P_ref)
    assert 15.0 < shift < 17.0                          # 15.9 cents sharp
    # measured 0.06 cent; travel times alone (no parametric term) give ~5 cents flat of it
    assert abs(cents(P, P_ref)) < 0.3, cents(P, P_ref)


def test_exact_kirchhoff_carrier_pitch_rise_matches_the_modal_string():
    # bowed, Gamma = 1: the tension rises ~3.5 % and the note goes ~33 cents sharp;
    # the pitch shift against Gamma = 0 of each model (measured: exact -34.02, modal -33.46 cents)
    from bowsynth.reference import modal_string
    shifts = {}
    for Gamma in (0.0, 1.0):
        p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, Gamma=Gamma, friction=HYP)
        r = simulate("exact", p, 70.0, dt=2 * 220 / 48000, block_size=4096, outputs=["friction"])
        Pe, _, _ = steady_period(r.events, 50.0)
        m = modal_string(0.8, 0.1, 0.2, beta=0.01, Gamma=Gamma, friction=HYP, n_modes=400,
                         dt=1 / 2000, duration=70.0, output_every=50)
        rel = np.array([e.time for e in m.events if e.kind == "slip" and e.time > 50.0])
        Pm = np.diff(rel).mean()
        shifts[Gamma] = (Pe, Pm)
    se = cents(shifts[1.0][0], shifts[0.0][0])
    sm = cents(shifts[1.0][1], shifts[0.0][1])
    assert -36.0 < sm < -31.0, sm
    assert abs(se / sm - 1.0) < 0.03, (se, sm)


def test_exact_kirchhoff_carrier_block_size_invariance():
    p = dict(mu=0.8, v0=0.1, xi=0.2, beta=0.01, Gamma=1.0, friction=HYP)
    ref = simulate("exact", p, 12.0, dt=2 * 220 / 48000, block_size=8192)
    for bs in (1, 65):
        r = simulate("exact", p, 12.0, dt=2 * 220 / 48000, block_size=bs)
        for k in ref.signals:
            assert np.array_equal(r.signals[k], ref.signals[k])
