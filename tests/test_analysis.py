"""bowsynth.analysis: periods from events against the exact waveguide solution, audio periods
against event periods, and each regime label on a case built to show it."""
import json
import math

import numpy as np
import pytest
import soundfile as sf

from bowsynth import cli
from bowsynth.analysis import REGIMES, analyze, nearest_note, period0, period_from_audio
from bowsynth.engine import simulate
from bowsynth.reference import waveguide_exact

HYP = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.05}
DT = 2 * 220 / 48000


def _exact(mu, v0=0.1, xi=0.2, beta=0.01, T=100.0, friction=HYP, model="exact", bandlimit=False, **kw):
    return simulate(model, dict(mu=mu, v0=v0, xi=xi, beta=beta, friction=friction, **kw), T, dt=DT,
                    bandlimit=bandlimit)


def test_simulate_band_limited_bridge_force_lines_up():
    """bandlimit=True changes the bridge force alone, and removes its lag: the same motion
    and events, and a bridge force that lines up with the point values to a sample."""
    p, b = _exact(0.8, T=30.0), _exact(0.8, T=30.0, bandlimit=True)
    assert np.array_equal(p.events, b.events)
    assert np.array_equal(p.signals["friction"], b.signals["friction"])
    x, y = p.signals["bridge_force"][1000:-20], b.signals["bridge_force"][1000:-20]
    lags = np.arange(-3, 4)
    c = [np.dot(y[10:-10], np.roll(x, k)[10:-10]) for k in lags]
    assert lags[int(np.argmax(c))] == 0
    assert np.sqrt(np.mean((x - y) ** 2)) < 0.05 * np.sqrt(np.mean(x ** 2))


def test_period_against_the_exact_waveguide():
    """The lossless string's Helmholtz motion repeats exactly every 2 (d'Alembert); the
    event-driven waveguide and the engine (off the sample grid) must both give it."""
    s = waveguide_exact(0.8, 0.1, 0.2, friction=HYP, duration=60.0)
    a = analyze(s.sample(dt=1 / 200), window=30.0, audio=False)
    assert a.regime == "helmholtz"
    assert abs(a.period - 2.0) < 1e-9
    # the ideal Helmholtz stick fraction is 1 - xi (the corner spends 2 xi of 2 between bow and bridge)
    assert abs(a.stick_fraction - 0.8) < 0.03
    # the engine on the sample grid (2 xi / dt, 1 / dt integers) equals the waveguide to ~1e-14
    e = analyze(simulate("exact", dict(mu=0.8, v0=0.1, xi=0.2, beta=0.0, friction=HYP), 60.0, dt=1 / 200),
                window=30.0, audio=False)
    assert e.regime == "helmholtz"
    assert abs(e.period - a.period) < 1e-10
    assert abs(e.stick_fraction - a.stick_fraction) < 1e-10


def test_audio_and_event_periods_agree():
    # the audio period of the band-limited bridge force: the point values of the exact
    # model's sharp corners alias, and their audio period is 0.26 cent off at this point
    r = _exact(0.8, bandlimit=True)
    a = analyze(r, f0_hz=220.0)
    assert a.regime == "helmholtz" and a.motion_releases == 1
    # the string is a little flat (measured +1.61 cents at this point, docs/rom-vs-string.md: +1.7)
    assert 1.0 < a.cents < 2.5
    assert abs(1200 * math.log2(a.period_audio / a.period)) < 0.1    # measured 0.009 cent
    assert a.f0_hz == pytest.approx(220.0 * 2 / period0(0.01) * 2 ** (-a.cents / 1200), rel=1e-12)
    assert a.nominal_period == period0(0.01)
    assert 0.0 < a.time_to_steady < 60.0 and a.amplitude > 0


def test_audio_period_is_sub_sample():
    """A band-limited sawtooth of 109.37 samples per period: within 1e-4 sample (measured 2e-6)."""
    fs, per = 48000.0, 109.37
    n = np.arange(8192)
    x = sum(np.sin(2 * np.pi * k * n / per) / k for k in range(1, 30))
    assert abs(period_from_audio(x, fs, fmin=100.0) * fs - per) < 1e-4
    assert math.isnan(period_from_audio(np.zeros(4096), fs))


@pytest.mark.parametrize("case,regime", [
    (dict(mu=0.8), "helmholtz"),
    (dict(mu=0.3), "multi_slip"),          # two releases per period
    # above the maximum bow force (2.2 here): raucous.  (At mu = 3 the exact model since
    # issue 11's loss fits locks into a subharmonic by t = 100 while the 800-mode string
    # stays aperiodic; at mu = 4 both are aperiodic.)
    (dict(mu=4.0), "aperiodic"),
    (dict(mu=0.8, friction="coulomb"), "sliding"),   # Coulomb friction cannot sustain a note (DESIGN 3)
    (dict(mu=0.05), "sliding"),            # below the minimum force: slipping from the first sample
    (dict(mu=0.8, v0=0.0, T=20.0), "silent"),        # the bow does not move
])
def test_regime_labels(case, regime):
    a = analyze(_exact(**case))
    assert a.regime == regime
    assert set(a.as_dict()) == set(analyze(_exact(0.8, T=30.0)).as_dict())   # same fields everywhere
    if regime == "multi_slip":
        assert a.slips_per_period == pytest.approx(2.0, abs=0.05)
    if regime == "sliding":
        assert a.stick_fraction == 0.0 and a.slips_per_period == 0.0
    if regime == "helmholtz":
        assert a.slips_per_period == pytest.approx(1.0, abs=0.01)
    assert regime in REGIMES


def test_rom_bursting_label():
    """The ROM at high force plays trains of releases separated by long stick phases
    (docs/rom-vs-string.md); its first release waits ~1/beta."""
    r = _exact(1.2, T=800.0, model="rom")
    a = analyze(r, window=200.0, audio=False)
    assert a.regime == "bursting"


def test_nonlinear_nominal():
    """Gamma > 0: the static deflection raises the tension, so the Kirchhoff-Carrier string's own
    period is shorter than the linear one and the same note is flatter against it."""
    fr = {"law": "hyperbolic", "ratio": 0.5, "vc": 0.005}
    a = analyze(_exact(0.08, v0=0.01, Gamma=10.0, friction=fr), window=30.0)
    assert a.regime == "helmholtz"
    # measured: -2.03 cents against the linear period, -0.40 against the deflected string's own
    assert a.cents < 0 and a.cents_nl > a.cents + 1.0
    b = analyze(_exact(0.08, v0=0.01, friction=fr), window=30.0)
    assert b.cents_nl == b.cents


def test_nearest_note():
    note, f, c = nearest_note(438.0)
    assert note == "A4" and f == 440.0 and c == pytest.approx(1200 * math.log2(440 / 438))


def test_analyze_cli_on_a_wav(tmp_path, capsys):
    fs = 44100
    n = np.arange(fs)
    f = 196.0 * 2 ** (-10 / 1200)           # G3, 10 cents flat
    x = 0.3 * sum(np.sin(2 * np.pi * k * f * n / fs) / k for k in range(1, 12))
    path = tmp_path / "tone.wav"
    sf.write(path, x, fs, subtype="PCM_24")
    png = tmp_path / "a.png"
    assert cli.main(["analyze", str(path), "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["note"] == "G3"
    assert out["cents"] == pytest.approx(10.0, abs=0.2)
    assert out["f0_hz"] == pytest.approx(f, rel=1e-4)
    assert len(out["pitch_track"]) > 5
    assert png.stat().st_size > 10000
    assert cli.main(["analyze", str(path), "--f0", str(f)]) == 0
    assert abs(json.loads(capsys.readouterr().out)["cents"]) < 0.2
    assert cli.main(["analyze", str(tmp_path / "missing.wav")]) == 2
    assert "missing.wav" in capsys.readouterr().err
