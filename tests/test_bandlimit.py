"""The exact model's band-limited bridge force (BLEP/BLAMP in the engine, issue 11 item 3).

The references are independent of the engine's tables: the band-limited step is
integrated here by scipy's adaptive quadrature, and the signal it is applied to
is the exact travelling-wave solution of the lossless string
(``reference.waveguide_exact``), whose jumps are known in closed form.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal.windows import blackmanharris

import bowsynth._kernels as K
from bowsynth.audio import render_full
from bowsynth.engine import Voice, VoiceBank
from bowsynth.errors import ParameterError
from bowsynth.reference import waveguide_exact

W = K.BLEP_W


def kernel(u):
    """The band-limiting kernel as documented: Kaiser-windowed sinc, cutoff BLEP_FC."""
    w = np.i0(K.BLEP_KAISER * math.sqrt(max(0.0, 1.0 - (u / W) ** 2))) / np.i0(K.BLEP_KAISER)
    return 2.0 * K.BLEP_FC * np.sinc(2.0 * K.BLEP_FC * u) * w


AREA = quad(kernel, -W, W, limit=400, epsabs=1e-14)[0]


def step_ref(u):
    """Band-limited unit step at offset u (samples), by adaptive quadrature."""
    if u <= -W:
        return 0.0
    if u >= W:
        return 1.0
    return 0.5 + quad(kernel, 0.0, u, limit=400, epsabs=1e-14)[0] / AREA


def test_tables_match_quadrature():
    rng = np.random.default_rng(7)
    for u in np.r_[rng.uniform(-W, W, 40), -W + 1e-9, -0.3, 0.0, 1e-9, 0.5, W - 1e-9]:
        assert abs(K.blep_hermite(0, 1, u) - step_ref(u)) < 2e-9, u
    # the ramp: Q(u) = int H, Q(W) = W; the residual rows vanish at both ends
    assert K.BLEP_TAB[0, 0] == 0.0 and K.BLEP_TAB[0, -1] == 1.0
    assert abs(K.BLEP_TAB[2, -1] - W) < 1e-12
    u = 3.7
    q = quad(step_ref, -W, u, limit=200, epsabs=1e-12)[0]
    assert abs(K.blep_hermite(2, 0, u) - q) < 1e-8
    for r in (0, 2, 3):             # the step's, the ramp's and the half parabola's residuals
        t = K.BLEP_TAPS[r]
        assert np.max(np.abs(t[:, 0])) < 1e-3 and np.max(np.abs(t[:, -1])) < 1e-3


def test_rounded_jump_cell_means_match_quadrature():
    """psi_core (the running integral of a unit step's response to the Poisson kernel cut to
    |t| < R, which jump_corrections differences into a rounded jump's cell means) against
    scipy's quadrature of that definition, with its constants from jump_constants' formulas."""
    for a, R in ((0.3, 2.5), (0.44, 2.5), (1.75, 6.5), (4.0, 12.5)):
        fR = math.atan(R / a) / math.pi
        p1R = (R * math.atan(R / a) - 0.5 * a * math.log(a * a + R * R)) / math.pi

        def step(s, a=a, R=R):          # int_{-R}^{min(s, R)} a / (pi (a^2 + t^2)) dt
            if s <= -R:
                return 0.0
            return (math.atan(min(s, R) / a) + math.atan(R / a)) / math.pi

        for x in (-R - 1.0, -R + 0.1, -0.7, 0.0, 0.31, R - 0.2, R + 2.0):
            ref = 0.0
            if x > -R:
                kinks = [p for p in (0.0, R) if p < x] or None      # inside (-R, x)
                ref = quad(step, -R, x, limit=200, epsabs=1e-13, points=kinks)[0]
            assert abs(K.psi_core(x, a, R, fR, p1R) - ref) < 1e-11, (a, R, x)


def bandlimited_reference(ref, xi, t):
    """The exact bridge force (piecewise constant) convolved with the kernel, at times t."""
    times = ref.times + xi
    vals = 2.0 * ref.left
    y = np.zeros(t.size)
    dt = t[1] - t[0]
    prev = 0.0
    for tk, v in zip(times, vals):
        jmp = v - prev
        prev = v
        if jmp == 0.0:
            continue
        u = (t - tk) / dt
        near = np.abs(u) < W
        y[u >= W] += jmp
        y[near] += jmp * np.array([step_ref(x) for x in u[near]])
    return y


def test_lossless_coulomb_equals_the_bandlimited_exact_solution():
    # off the grid, lossless, Coulomb: the waves are piecewise constant with jumps at
    # sub-sample times, which the cells keep exactly (Harten); band-limited by the engine
    # they must equal the exact solution band-limited by quadrature
    mu, v0, xi, dt = 0.3117, 0.0513, 0.2137, 2 * 220 / 44100
    dur = 12.0
    ref = waveguide_exact(mu, v0, xi, "coulomb", duration=dur + 1.0)
    v = Voice("exact", dict(mu=mu, v0=v0, xi=xi, beta=0.0), dt=dt, bandlimit=True)
    n = int(dur / dt)
    sig, _ = v.process(n + v.latency)
    y = sig[2, v.latency:]
    t = np.arange(n) * dt
    yr = bandlimited_reference(ref, xi, t)
    scale = np.ptp(yr)
    err = np.abs(y - yr)
    assert np.max(err) < 1e-7 * scale
    # the point values differ from it by the aliasing the band-limiting removes
    p = Voice("exact", dict(mu=mu, v0=v0, xi=xi, beta=0.0), dt=dt).process(n)[0][2]
    assert np.max(np.abs(p - yr)) > 0.1 * scale


def nonharmonic_db(x, f0):
    """Energy between the harmonics of f0 (cycles/sample) over the energy at them, in dB."""
    x = x - x.mean()
    P = np.abs(np.fft.rfft(x * blackmanharris(x.size))) ** 2
    f = np.fft.rfftfreq(x.size)
    df = f[1]
    harm = np.zeros(f.size, bool)
    k = 1
    while k * f0 < 0.5:
        harm |= np.abs(f - k * f0) <= 8 * df
        k += 1
    band = f > f0 / 2
    return 10 * np.log10(P[band & ~harm].sum() / P[band & harm].sum())


def test_bandlimiting_removes_the_aliases_of_a_lossless_note():
    # the same string bowed steadily: 1 s at 44.1 kHz, off the grid
    mu, v0, xi, dt = 0.8, 0.1, 0.1234, 2 * 219.73 / 44100
    par = dict(mu=mu, v0=v0, xi=xi, beta=0.0, friction="coulomb")
    n = 44100
    point = Voice("exact", par, dt=dt).process(2 * n)[0][2, n:]
    v = Voice("exact", par, dt=dt, bandlimit=True)
    blep = v.process(2 * n + v.latency)[0][2, n + v.latency:]
    f0 = dt / 2.0
    a_point, a_blep = nonharmonic_db(point, f0), nonharmonic_db(blep, f0)
    assert a_point > -30.0          # measured -24 dB
    assert a_blep < -65.0           # measured -70 dB


HYP = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}


@pytest.mark.parametrize("params", [
    dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP),
    dict(mu=0.3117, v0=0.0513, xi=0.2, beta=0.0),                      # constant reconstruction
    dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP, Gamma=1.0),
], ids=["damped", "on-grid", "kirchhoff-carrier"])
def test_bandlimited_output_is_block_size_invariant(params):
    dt = 1 / 200 if params["beta"] == 0.0 else 2 * 220 / 48000
    n = 6000
    ref = Voice("exact", params, dt=dt, bandlimit=True).process(n)[0]
    for block in (1, 64, 257, 4099):
        v = Voice("exact", params, dt=dt, bandlimit=True)
        out = np.concatenate([v.process(min(block, n - s))[0] for s in range(0, n, block)], axis=1)
        assert np.array_equal(out, ref), block
    # the other rows are the point-output voice's, bit for bit
    pv = Voice("exact", params, dt=dt).process(n)[0]
    assert np.array_equal(pv[:2], ref[:2])
    assert np.all(np.isfinite(ref[2])) and np.max(np.abs(ref[2])) > 0


def test_bandlimited_bank_and_state():
    p = dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    lone = Voice("exact", p, dt=dt, bandlimit=True, latency=16)
    a = lone.process(3000)[0]
    bank = VoiceBank([p, dict(p, xi=0.3)], dt=dt, bandlimit=True, latency=16, refits=None, prefit=())
    assert list(bank.latency) == [16, 16]
    b = bank.process(3000, bank.constant_controls(3000))
    assert np.array_equal(b[0], a)
    # save, run, restore, run again: the same samples
    v = Voice("exact", p, dt=dt, bandlimit=True)
    v.process(1234)
    st = v.get_state()
    x1 = v.process(2000)[0]
    v.set_state(st)
    assert np.array_equal(v.process(2000)[0], x1)


def test_cached_taps_follow_the_phase():
    """blep_weights keeps the taps of one sub-sample phase in the voice's scratch (not its
    state): a state restored into a voice whose scratch holds another phase's taps plays
    the samples of the voice it came from."""
    p = dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP)
    dt = 2 * 220 / 48000
    v = Voice("exact", p, dt=dt, bandlimit=True)
    v.process(1234)
    st = v.get_state()
    ctrl = v.constant_controls(2000)
    x1 = v.process(2000, ctrl)[0]
    w = Voice("exact", dict(p, xi=0.25), dt=dt, bandlimit=True)
    w.process(500)
    assert w.work[K.W_BLEP, 1] != v.work[K.W_BLEP, 1]        # another phase cached
    w.set_state(st)
    assert np.array_equal(w.process(2000, ctrl)[0], x1)
    assert w.work[K.W_BLEP, 1] == v.work[K.W_BLEP, 1]


def test_latency_is_checked():
    p = dict(mu=0.8, v0=0.1, xi=0.2137, beta=0.01, friction=HYP)
    with pytest.raises(ParameterError, match="latency"):
        Voice("exact", p, dt=0.01, bandlimit=True, latency=W - 1)
    with pytest.raises(ParameterError, match="latency"):
        Voice("exact", p, dt=0.01, bandlimit=True, latency=K.BLEP_MAX_LAG + 1)
    with pytest.raises(ParameterError, match="bandlimit"):
        Voice("exact", p, dt=0.01, latency=W)
    assert Voice("exact", p, dt=0.01).latency == 0
    assert Voice("rom", p, dt=0.01, bandlimit=True).latency == 0


def _harmonic_lag_and_level(a, b, fs, f_top=10000.0):
    """Sub-sample lag of a behind b (samples) and their level ratio, at b's harmonics below
    f_top: the cross-spectrum's phase at each harmonic over 2 pi f, averaged with the
    harmonics' amplitudes as weights, and the ratio of the harmonics' energies."""
    from scipy.signal.windows import blackmanharris
    w = blackmanharris(a.size)
    A = np.fft.rfft((a - a.mean()) * w)
    B = np.fft.rfft((b - b.mean()) * w)
    f = np.fft.rfftfreq(a.size, 1.0 / fs)
    P = np.abs(B) ** 2
    lo = np.flatnonzero((f > 150.0) & (f < 300.0))
    f0 = f[lo[np.argmax(P[lo])]]
    bins = []
    for k in range(1, int(f_top / f0) + 1):
        j = int(round(k * f0 / f[1]))
        bins.append(j - 3 + int(np.argmax(P[j - 3:j + 4])))
    bins = np.array(bins)
    lag = -np.angle(A[bins] * np.conj(B[bins])) / (2 * np.pi * f[bins]) * fs
    wt = np.abs(B[bins])
    return float(np.sum(lag * wt) / wt.sum()), float(np.sqrt(np.sum(np.abs(A[bins]) ** 2) / np.sum(P[bins])))


def test_render_runs_without_oversampling_and_is_aligned():
    # the default note band-limited at 1x against its point values at 1x (the same model and
    # step, only the output stage and its lag differ), and at 4x against the FIR decimation:
    # the lag is removed, so each pair lines up to a fraction of a sample.  (Renders at
    # different steps are no reference for the alignment: the attack leaves 1x, 2x, 4x and
    # 8x up to 3 samples apart in phase, 8-21 % rms, at the same steady pitch.)  The lag and
    # level are measured at the harmonics below 10 kHz: the rest of the difference is the
    # point values' aliases (the exact model's corners are sharp: at 1x they differ from the
    # band-limited output by 2.0 % rms, spread evenly over the band).
    kw = dict(body="none", highpass=0.0, normalize=None, gain=0.0, release=0.0)
    for os_ in (1, 4):
        rb = render_full("default", 0.3, fs=44100, oversample=os_, **kw)
        assert rb.info["oversample"] == os_ and rb.info["bandlimited"]
        rp = render_full("default", 0.3, fs=44100, oversample=os_, bandlimit=False, **kw)
        a, b = rb.samples[4000:13000], rp.samples[4000:13000]
        lags = np.arange(-3, 4)
        c = [np.dot(a[10:-10], np.roll(b, k)[10:-10]) for k in lags]
        assert lags[int(np.argmax(c))] == 0
        lag, level = _harmonic_lag_and_level(a, b, 44100.0)
        assert abs(lag) < 0.02            # measured -0.003 (1x) and -0.007 sample (4x)
        assert abs(level - 1.0) < 1e-3    # measured 5e-5 and 7e-5
        if os_ > 1:
            # measured 0.39 %
            assert np.sqrt(np.mean((a - b) ** 2)) < 0.005 * np.sqrt(np.mean(b ** 2))
    assert render_full("default", 0.3, fs=44100, **kw).info["oversample"] == 1