"""Sound checks on rendered WAV files read back with soundfile.

Pitch and spectra are measured from the audio with estimators written here
(autocorrelation refined at a multiple of the period with parabolic
interpolation; windowed FFT), never from the engine's events.
"""
import json
import math

import numpy as np
import pytest
import soundfile as sf
from scipy import signal as sps

from bowsynth import audio
from bowsynth.audio import Decimator, decimation_filter, render, render_full, write_wav
from bowsynth.controls import (Breakpoints, ControlSet, as_curve, default_curves,
                               load_control_file, parse_breakpoints)
from bowsynth.errors import InputFileError, ParameterError
from bowsynth.presets import load_preset, preset_names

FS = 48000
F_DEFAULT = load_preset("default").bow_force
BETA = load_preset("default").params["beta"]


# ---------------------------------------------------------------------------
# estimators (independent of the engine)
# ---------------------------------------------------------------------------
def period_autocorr(x, fs, fmin=30.0, fmax=3000.0):
    """Period in seconds of a steady signal.

    Unbiased autocorrelation (FFT); the coarse period is the first lag whose
    value is within 10 % of the largest peak in [1/fmax, 1/fmin]; it is refined
    at the largest multiple K of it that fits in half the segment (the error
    of the parabolic interpolation is divided by K).
    """
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    r = np.fft.irfft(np.abs(np.fft.rfft(x, nfft)) ** 2, nfft)[:n]
    r = r / (n - np.arange(n))
    r = r / r[0]
    lo, hi = int(fs / fmax), min(int(fs / fmin), n // 4)
    seg = r[lo:hi]
    top = seg.max()
    i = lo + int(np.flatnonzero(seg > 0.9 * top)[0])
    while r[i + 1] > r[i]:
        i += 1

    def peak(c, w):
        j0 = int(round(c))
        j = j0 - w + int(np.argmax(r[j0 - w:j0 + w + 1]))
        a, b, cc = r[j - 1], r[j], r[j + 1]
        return j + 0.5 * (a - cc) / (a - 2 * b + cc)

    t1 = peak(i, 2)
    k = max(1, int((n // 2) / t1))
    return peak(k * t1, max(2, int(0.01 * t1))) / k / fs


def cents(f, f_ref):
    return 1200.0 * math.log2(f / f_ref)


def harmonic_amplitudes(x, fs, f0, kmax):
    """Peak amplitudes at k f0 (k = 1..kmax) and the median floor between harmonics."""
    x = np.asarray(x, float) - np.mean(x)
    X = np.abs(np.fft.rfft(x * np.hanning(x.size), 4 * x.size))
    f = np.fft.rfftfreq(4 * x.size, 1.0 / fs)
    amp, floor = [], []
    for k in range(1, kmax + 1):
        amp.append(X[np.abs(f - k * f0) < 0.2 * f0].max())
        floor.append(np.median(X[np.abs(f - (k + 0.5) * f0) < 0.15 * f0]))
    return np.array(amp), np.array(floor)


def lockin(y, fs, f, t0s, width):
    """Complex amplitude of the component near f (Hz) in windows [t0, t0 + width]."""
    out = []
    for t0 in t0s:
        i = int(round(t0 * fs))
        x = y[i:i + int(round(width * fs))]
        t = (i + np.arange(x.size)) / fs          # absolute time: the phase is comparable
        w = np.hanning(x.size)
        out.append(2 * np.sum(w * x * np.exp(-2j * np.pi * f * t)) / np.sum(w))
    return np.array(out)


def wav(path):
    y, fs = sf.read(str(path), dtype="float64", always_2d=False)
    info = sf.info(str(path))
    return y, fs, info


# ---------------------------------------------------------------------------
# the default render, written by the CLI, read back
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def default_wav(tmp_path_factory):
    from bowsynth.cli import main
    d = tmp_path_factory.mktemp("default")
    out = d / "default.wav"
    assert main(["render", "--out", str(out), "-q"]) == 0
    return out


def test_default_wav_format(default_wav):
    y, fs, info = wav(default_wav)
    assert fs == 48000 and info.subtype == "PCM_24" and info.channels == 1
    assert y.size == 3 * 48000
    assert np.all(np.isfinite(y))
    peak_db = 20 * np.log10(np.max(np.abs(y)))
    assert peak_db == pytest.approx(-1.0, abs=0.01)
    meta = json.loads((default_wav.parent / "default.wav.json").read_text())
    assert meta["preset"] == "default" and meta["subtype"] == "PCM_24"
    assert meta["gain_db"] == pytest.approx(-1.0 - 20 * np.log10(meta["peak_raw"]), abs=1e-9)
    assert meta["clipped_samples"] == 0 and meta["dither"] == "none"
    # the bridge force is band-limited in the engine: no oversampling (issue 11, item 3)
    assert meta["params_dimensionless"]["mu"] > 0 and meta["oversample"] == 1 and meta["bandlimited"]
    assert list(default_wav.parent.iterdir()) == [default_wav, default_wav.parent / "default.wav.json"] \
        or sorted(p.name for p in default_wav.parent.iterdir()) == ["default.wav", "default.wav.json"]


def test_default_is_a_sustained_in_tune_note(default_wav):
    y, fs, _ = wav(default_wav)
    # steady amplitude: RMS of 20-period windows over the sustained part within 2 %
    blk = int(round(20 * fs / 220))
    rms = [np.std(y[s:s + blk]) for s in range(int(0.5 * fs), int(2.4 * fs) - blk, blk)]
    assert np.ptp(rms) / np.mean(rms) < 0.02
    # in tune at the preset's mezzo-forte force: flat by less than 3 cents
    f = 1.0 / period_autocorr(y[int(1.0 * fs):int(2.4 * fs)], fs)
    assert 0.0 < cents(220.0, f) < 3.0
    # the bow lifts 0.5 s before the end: a free decay, not silence
    tail = y[int(2.6 * fs):int(2.9 * fs)]
    assert 0.05 < np.std(tail) / np.mean(rms) < 0.9


@pytest.fixture(scope="module")
def low_force():
    """Default preset, no body filter, bow at xi = 0.2 with 0.3 of its force (0.36 N):
    low in the Helmholtz range, where the flattening is small."""
    return render("default", 2.5, body="none", release=0.0,
                  controls={"force": 0.3 * F_DEFAULT, "position": 0.2})


@pytest.fixture(scope="module")
def sawtooth():
    """Default preset, no body filter, its own (mezzo-forte) force."""
    return render("default", 2.5, body="none", release=0.0)


def test_pitch_at_low_bow_force_within_one_cent(low_force):
    f = 1.0 / period_autocorr(low_force[int(1.0 * FS):int(2.4 * FS)], FS)
    assert abs(cents(f, 220.0)) < 1.0


def test_pitch_estimator_on_a_known_sawtooth():
    # the estimator itself: a band-limited sawtooth at 219.873 Hz
    t = np.arange(int(1.4 * FS)) / FS
    f = 219.873
    x = sum(np.sin(2 * np.pi * k * f * t) / k for k in range(1, 60) if k * f < FS / 2)
    assert abs(cents(1.0 / period_autocorr(x, FS), f)) < 0.01


def test_harmonic_spectrum_like_a_sawtooth(sawtooth):
    seg = sawtooth[int(1.0 * FS):int(2.4 * FS)]
    f0 = 1.0 / period_autocorr(seg, FS)
    amp, floor = harmonic_amplitudes(seg, FS, f0, 16)
    # at least the first 10 harmonics stand 40 dB above the floor between harmonics
    assert np.all(20 * np.log10(amp[:10] / floor[:10]) > 40)
    # Helmholtz motion: the bridge force is a sawtooth, harmonic k ~ 1/k; the bow at
    # xi = 1/8 is a node of harmonic 8, which dips below its neighbours
    rel = amp / amp[0]
    k = np.arange(1, 8)
    slope = np.polyfit(np.log(k), np.log(rel[:7]), 1)[0]
    assert -1.4 < slope < -0.8
    assert 20 * np.log10(rel[1]) == pytest.approx(-6.0, abs=1.5)
    assert rel[7] < 0.8 * min(rel[6], rel[8])


def test_silence_before_the_bow_and_free_decay_after_it_lifts():
    F = F_DEFAULT
    y = render("default", 2.6, body="none", normalize=None, gain=0.0,
               controls={"force": f"0:0, 0.5:{F} step, 1.8:0 step"})
    # the bow rests at 0.5 s (force smoothed over 5 ms); before that exact silence
    assert np.all(y[:int(0.49 * FS)] == 0.0)
    assert np.std(y[int(0.6 * FS):int(1.7 * FS)]) > 0.1
    # after the lift at 1.8 s the string rings freely: the fundamental decays at the
    # damping rate of the free string, beta * 2 pi f0 (1/s), and no longer flattened
    f_free = 220.0 * math.sqrt(1 - BETA ** 2)
    t0s = np.arange(1.85, 2.45, 0.05)
    z = lockin(y, FS, f_free, t0s, 0.1)
    rate = -np.polyfit(t0s, np.log(np.abs(z)), 1)[0]
    assert rate == pytest.approx(BETA * 2 * np.pi * 220.0, rel=0.05)
    # its frequency from the phase progression of the fundamental
    f = f_free + np.polyfit(t0s, np.unwrap(np.angle(z)), 1)[0] / (2 * np.pi)
    assert abs(cents(f, f_free)) < 0.1


def test_bow_direction_change_flips_the_sawtooth():
    v = load_preset("default").bow_speed
    y = render("default", 2.4, body="none", release=0.0,
               controls={"v0": f"0:0, 0.1:{v}, 1.1:{v}, 1.3:{-v}"})
    d = np.diff(y)          # the sawtooth's fast edge dominates the third moment of d
    skew_a = np.mean(d[int(0.6 * FS):int(1.05 * FS)] ** 3)
    skew_b = np.mean(d[int(1.8 * FS):int(2.35 * FS)] ** 3)
    assert skew_a * skew_b < 0
    # and both halves are in tune (Helmholtz both ways)
    for a, b in ((0.6, 1.05), (1.8, 2.35)):
        f = 1.0 / period_autocorr(y[int(a * FS):int(b * FS)], FS)
        assert abs(cents(f, 220.0)) < 3.0


def test_pitch_control_transposes():
    y = render("default", 1.6, body="none", release=0.0, controls={"pitch": 7.0})
    f = 1.0 / period_autocorr(y[int(0.8 * FS):int(1.55 * FS)], FS)
    assert abs(cents(f, 220.0 * 2 ** (7 / 12))) < 3.0


def test_sample_rate_independence_of_pitch():
    fs_pitch = {}
    for fs in (44100, 48000):
        y = render("default", 1.8, fs=fs, body="none", release=0.0,
                   controls={"force": 0.3 * F_DEFAULT, "position": 0.2})
        assert y.size == round(1.8 * fs)
        fs_pitch[fs] = 1.0 / period_autocorr(y[int(0.9 * fs):int(1.75 * fs)], fs)
    assert abs(cents(fs_pitch[44100], fs_pitch[48000])) < 0.1


# ---------------------------------------------------------------------------
# every preset renders
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", preset_names())
def test_every_preset_renders(name):
    p = load_preset(name)
    dur = 0.25 if p.model == "rom" else 0.6
    r = render_full(name, dur, release=0.0)
    y = r.samples
    assert y.size == round(dur * FS) and np.all(np.isfinite(y)) and np.max(np.abs(y)) > 0
    assert r.info["body"] == ("none" if p.paper else p.body)


# ---------------------------------------------------------------------------
# WAV policy
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short():
    return render("default", 0.5, release=0.0, normalize=-3.0)


def test_pcm16_dither_seeded_tpdf(tmp_path, short):
    a, b, c = tmp_path / "a.wav", tmp_path / "b.wav", tmp_path / "c.wav"
    write_wav(a, short, FS, subtype="PCM_16", seed=1)
    write_wav(b, short, FS, subtype="PCM_16", seed=1)
    write_wav(c, short, FS, subtype="PCM_16", seed=2)
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()
    q, _, info = wav(a)
    assert info.subtype == "PCM_16"
    err = (sf.read(str(a), dtype="int16")[0] - short * 32767.0)
    # quantisation (1/12) + TPDF dither of +-1 LSB (1/6): rms 0.5 LSB, never more than 1.5
    assert np.sqrt(np.mean(err ** 2)) == pytest.approx(0.5, abs=0.05)
    assert np.max(np.abs(err)) <= 1.5
    # 24 bit: no dither, plain rounding
    d = tmp_path / "d.wav"
    meta = write_wav(d, short, FS, subtype="PCM_24")
    e = sf.read(str(d), dtype="int32")[0] / 256.0 - short * 8388607.0
    assert np.max(np.abs(e)) <= 0.5 + 1e-6 and meta["dither"] == "none"


def test_never_silently_clipped(tmp_path, short):
    loud = short * 3.0
    p = tmp_path / "loud.wav"
    meta = write_wav(p, loud, FS, subtype="PCM_24")
    n_over = int(np.count_nonzero(np.abs(loud) > 1.0))
    assert meta["clipped_samples"] == n_over > 0
    y, _, _ = wav(p)
    assert np.max(y) <= 1.0 and np.min(y) >= -1.0
    assert np.all(np.sign(y[np.abs(loud) > 1.0]) == np.sign(loud[np.abs(loud) > 1.0]))   # not wrapped
    f = tmp_path / "loud_float.wav"
    meta = write_wav(f, loud, FS, subtype="FLOAT")
    yf, _, info = wav(f)
    assert info.subtype == "FLOAT" and meta["clipped_samples"] == 0
    np.testing.assert_allclose(yf, loud.astype(np.float32), rtol=0, atol=0)


def test_no_overwrite_and_no_partial_file(tmp_path, short, monkeypatch):
    p = tmp_path / "x.wav"
    write_wav(p, short, FS)
    with pytest.raises(ParameterError, match="exists"):
        write_wav(p, short, FS)
    write_wav(p, short, FS, overwrite=True)
    before = p.read_bytes()

    def interrupted(self, *a, **k):          # Ctrl-C after the header is on disk
        self.flush()
        raise KeyboardInterrupt

    monkeypatch.setattr(sf.SoundFile, "write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_wav(p, short, FS, overwrite=True)
    assert p.read_bytes() == before
    assert sorted(q.name for q in tmp_path.iterdir()) == ["x.wav", "x.wav.json"]


def test_gain_is_fixed_and_recorded(tmp_path):
    r = render_full("default", 0.4, gain=-6.0, release=0.0)
    raw = render_full("default", 0.4, gain=0.0, release=0.0)
    np.testing.assert_allclose(r.samples, raw.samples * 10 ** (-6 / 20), rtol=1e-12, atol=0)
    assert r.info["gain_db"] == -6.0 and r.info["normalize_dbfs"] is None
    assert r.info["output_unit"] == "N"


# ---------------------------------------------------------------------------
# anti-aliasing
# ---------------------------------------------------------------------------
def test_decimation_filter_response():
    for os_f in (2, 3, 4):
        h = decimation_filter(os_f)
        fs_int = 44100 * os_f
        w, H = sps.freqz(h, worN=1 << 15, fs=fs_int)
        pb = w <= 0.4535 * 44100
        sb = w >= 0.5465 * 44100
        assert np.max(np.abs(20 * np.log10(np.abs(H[pb])))) < 0.01
        assert np.max(20 * np.log10(np.abs(H[sb]) + 1e-300)) < -95


@pytest.mark.parametrize("os_f", [1, 2, 3, 4])
def test_streaming_decimator_equals_whole_array(os_f):
    rng = np.random.default_rng(0)
    x = rng.standard_normal(5003 * os_f)
    parts = []
    d = Decimator(os_f)
    pos = 0
    for n in (1, 64, 65, 1000, 8193, 7):
        parts.append(d.process(x[pos:pos + n]))
        parts.append(d.process(x[:0]))                           # empty blocks are fine
        pos += n
    parts.append(d.process(x[pos:]))
    parts.append(d.flush())
    y = np.concatenate(parts)[:x.size // os_f]
    full = np.convolve(x, d.h)[d.D::os_f][:x.size // os_f]       # aligned: group delay removed
    np.testing.assert_allclose(y, full, rtol=0, atol=1e-12)


def test_fir_reduces_aliasing_of_a_high_note():
    # A6 (1760 Hz) at 44.1 kHz, the engine at 8x: dropping samples folds the harmonics
    # above 22 kHz back, the FIR removes them before decimating
    def nonharmonic_db(antialias):
        r = render_full("violin_a", 1.2, fs=44100, oversample=8, body="none", highpass=0.0,
                        gain=0.0, antialias=antialias,
                        controls={"pitch": 24.0, "force": 0.6 * load_preset("violin_a").bow_force})
        x = r.samples[int(0.6 * 44100):int(1.1 * 44100)]
        x = x - x.mean()
        P = np.abs(np.fft.rfft(x * sps.windows.blackmanharris(x.size))) ** 2
        f = np.fft.rfftfreq(x.size, 1 / 44100)
        f0 = f[np.argmax(P * ((f > 1600) & (f < 1900)))]
        harm = np.zeros(f.size, bool)
        for k in range(1, int(22050 / f0) + 1):
            harm |= np.abs(f - k * f0) <= 16
        band = f > f0 / 2
        return 10 * np.log10(P[band & ~harm].sum() / P[band & harm].sum())
    naive, fir = nonharmonic_db(False), nonharmonic_db(True)
    assert fir < naive - 20.0
    assert fir < -40.0


def test_oversampling_chosen_for_the_delays():
    r = render_full("violin_e", 0.2, fs=44100, controls={"position": 0.05})
    # the shortest delay (bow -> bridge, xi / dt samples) must hold >= 5 samples + taps
    assert r.info["oversample"] >= math.ceil(5 * 2 * 659.26 / (0.05 * 44100))
    with pytest.raises(ParameterError, match="too small"):
        render_full("violin_e", 0.2, fs=44100, oversample=1, controls={"position": 0.05})


def test_body_filter_modes_documented_and_stable():
    for kind in ("violin", "cello"):
        bf = audio.BodyFilter(kind, 48000)
        f = np.array([m[0] for m in audio.BODY_MODES[kind]["modes"]])
        h = np.abs(bf.response(f, 48000))
        lo, hi = np.abs(bf.response(0.93 * f, 48000)), np.abs(bf.response(1.07 * f, 48000))
        assert np.all(h[:-1] > np.maximum(lo, hi)[:-1])  # each narrow mode is a resonance
        assert abs(bf.response(np.array([1000.0]), 48000)[0]) == pytest.approx(1.0)
        imp = bf.process(np.r_[1.0, np.zeros(48000)])
        assert np.all(np.isfinite(imp)) and np.max(np.abs(imp[-4800:])) < 1e-6


# ---------------------------------------------------------------------------
# control curves
# ---------------------------------------------------------------------------
def test_breakpoint_syntax():
    c = parse_breakpoints("0:0, 0.2:0.1, 2.5:0.1, 2.8:0")
    t = np.array([-1, 0, 0.1, 0.2, 1.0, 2.65, 2.8, 5.0])
    np.testing.assert_allclose(c(t), [0, 0, 0.05, 0.1, 0.1, 0.05, 0, 0], atol=1e-15)
    e = parse_breakpoints("0:0.01, 1:1 exp")
    assert e(np.array([0.5]))[0] == pytest.approx(0.1)
    s = parse_breakpoints("0:1, 1:2 step")
    np.testing.assert_allclose(s(np.array([0.0, 0.99, 1.0, 2.0])), [1, 1, 2, 2])
    j = parse_breakpoints("0:0, 1:1, 1:5, 2:5")           # two points at one time: a jump
    np.testing.assert_allclose(j(np.array([0.5, 0.999, 1.0, 1.5, 3])), [0.5, 0.999, 5, 5, 5])
    assert parse_breakpoints(" 0.25 ").is_constant
    for bad, msg in (("0:1, 1", "cannot read"), ("1:1, 0:2", "decrease"), ("0:1, 0:2, 0:3", "two"), ("0:0, 1:1 exp", "exp"),
                     ("0:x", "not a number"), ("0:1, 1:2 cubic", "shape"), ("", "empty")):
        with pytest.raises(ParameterError, match=msg):
            parse_breakpoints(bad, name="v0")


def test_curve_specs():
    assert as_curve(0.3)(np.zeros(3)).tolist() == [0.3] * 3
    assert as_curve([[0, 1], [1, 3, "lin"]])(np.array([0.5]))[0] == 2.0
    arr = as_curve(np.array([0.0, 1.0, 2.0]), fs=2.0)
    np.testing.assert_allclose(arr(np.array([0.25, 0.5, 9.0])), [0.5, 1.0, 2.0])
    fn = as_curve(lambda t: 2 * t)
    np.testing.assert_allclose(fn(np.array([1.0])), [2.0])
    with pytest.raises(ParameterError):
        as_curve({"a": 1})


def test_control_file(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('duration = 2.0\n[controls]\nv0 = "0:0, 0.1:0.2"\nforce = [[0, 1.0], [1.5, 0, "step"]]\n'
                 'vibrato_depth = 10\n')
    specs, dur = load_control_file(f)
    assert dur == 2.0 and set(specs) == {"v0", "force", "vibrato_depth"}
    j = tmp_path / "c.json"
    j.write_text(json.dumps({"controls": {"pitch": [[0, 0], [1, 2]]}}))
    assert load_control_file(j)[0]["pitch"](np.array([0.5]))[0] == 1.0
    for text, msg in (('[controls]\nbow = 1\n', "unknown control bow"),
                      ('tempo = 1\n', "unknown key tempo"),
                      ('[controls]\nv0 = "0:a"\n', "controls.v0"),
                      ('duration = -1\n', "duration")):
        f.write_text(text)
        with pytest.raises(InputFileError, match=msg) as e:
            load_control_file(f)
        assert str(f) in str(e.value)


def test_smoothing_and_rows():
    from bowsynth.engine import CONTROL_ROWS, Voice
    p = load_preset("default")
    fs_int = 96000
    cur = default_curves(p, 1.0, attack_s=0.0, release_s=0.0)
    cur["force"] = Breakpoints([0.0, 0.5], [1.0, 2.0], ["lin", "step"])
    cur["vibrato_rate"] = as_curve(5.0)
    cur["vibrato_depth"] = as_curve(20.0)
    cs = ControlSet(cur, p, fs_int, smooth_s=0.005)
    v = Voice("exact", p.engine_params(), dt=2 * p.f0_hz / fs_int)
    rows = np.concatenate([cs.block(s, 9600, v.constant_controls(9600)) for s in range(0, 96000, 9600)], axis=1)
    mu = rows[CONTROL_ROWS["mu"]]
    t = np.arange(96000) / fs_int
    # constant stretches stay bit-exact (the engine recomputes nothing there)
    assert np.all(mu[t < 0.49] == p.mu_of(1.0)) and np.all(mu[t > 0.51] == p.mu_of(2.0))
    # the step becomes a smooth ramp of ~5 ms, symmetric about the step
    ramp = t[(mu > p.mu_of(1.0)) & (mu < p.mu_of(2.0))]
    assert 0.004 < ramp.max() - ramp.min() < 0.0055
    assert abs(0.5 * (ramp.max() + ramp.min()) - 0.5) < 1e-4
    # vibrato: dt = 2 f0 2^(c/1200) / fs with c = 20 sin(2 pi 5 t)
    dt = rows[CONTROL_ROWS["dt"]]
    c = 1200 * np.log2(dt * fs_int / (2 * p.f0_hz))
    np.testing.assert_allclose(c, 20 * np.sin(2 * np.pi * 5 * t), atol=1e-6)
    with pytest.raises(ParameterError, match="in order"):
        cs.block(0, 10, v.constant_controls(10))


def test_control_validation():
    with pytest.raises(ParameterError, match="position"):
        render_full("default", 0.2, controls={"position": "0:0.1, 0.1:1.2"})
    with pytest.raises(ParameterError, match="force"):
        render_full("default", 0.2, controls={"force": -1.0})
    with pytest.raises(ParameterError, match="unknown control"):
        render_full("default", 0.2, controls={"bow_speed": 1.0})
    with pytest.raises(ParameterError, match="v0"):
        render_full("default", 0.2, controls={"v0": 1000.0})
