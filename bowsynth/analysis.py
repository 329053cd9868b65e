"""Steady-state analysis of a bowed string: period, pitch, regime, from events and from audio.

Two independent period measurements:

* **from events** (:func:`analyse_events`, :func:`analyze`): the engine locates every release
  (``"slip"`` event) inside its sample, so the spacing of the releases over the steady window
  gives the period to ~1e-12 of a time unit, whatever the sample rate;
* **from audio** (:func:`period_from_audio`): YIN's difference function on the samples
  (de Cheveigne & Kawahara 2002) with parabolic interpolation of its minimum, for any
  signal (a WAV file, a recording).

Pitch is in cents, **positive = flat** (the period is longer than the nominal one):
``cents = 1200 log2(P / P0)``.  The nominal period ``P0 = 2 / sqrt(1 - beta^2)`` is the
damped linear string's own period (units of DESIGN.md section 1: length, tension and wave
speed 1; each mode k oscillates at k pi sqrt(1 - beta^2)).  For Gamma > 0 (the
Kirchhoff-Carrier string) :attr:`Analysis.cents_nl` is also given against the nonlinear
string's own small-amplitude period about the mean static deflection,
``2 / sqrt(c^2 - beta^2)`` with ``c^2 = theory.c2(y1*, <lambda>)`` (eq. NLS-FinalWaveSpeed,
corrected: the tension raised by the static deflection under the mean friction force).

Regimes (:data:`REGIMES`), from the releases in the steady window ``[t1 - window, t1]``:

``silent``      no release ever, or stuck through the whole window;
``sliding``     no event in the window and slipping (steady sliding, no note);
``aperiodic``   fewer than 4 releases, or no k <= 8 such that the spacing of every k-th
                release repeats (std < 1e-3);
``bursting``    trains of releases separated by stick phases longer than 3 P0 (the ``rom`` at
                high force: the note stops and restarts);
``helmholtz``   one release per nominal period (within 10 %), the motion repeating after k
                releases (k > 1: a period-k modulation of the release times, e.g. a subharmonic);
``multi_slip``  otherwise (several releases per nominal period, or an octave).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import InputFileError, ParameterError

REGIMES = ("helmholtz", "multi_slip", "aperiodic", "bursting", "sliding", "silent")
WINDOW = 40.0        # default steady window (dimensionless time, 20 nominal periods)
BURST_GAP = 3.0      # a release interval > BURST_GAP * P0 marks bursting
SPREAD_TOL = 1e-3    # std of the k-release spacing below which the motion is periodic


def period0(beta: float) -> float:
    """The damped linear string's own period, 2 / sqrt(1 - beta^2) (dimensionless)."""
    return 2.0 / math.sqrt(1.0 - beta * beta)


def period_nonlinear(beta: float, *, mu: float, Gamma: float, xi: float, lam: float) -> float:
    """Small-amplitude period of the Kirchhoff-Carrier string about its static deflection.

    ``2 / sqrt(c^2 - beta^2)``, ``c^2 = theory.c2(y1*(lam), lam)`` (eq. NLS-FinalWaveSpeed,
    corrected, at the stuck equilibrium y1 = y1*, eq. NLS y1Star) for the mean friction
    ``lam``; equals :func:`period0` at Gamma = 0.
    """
    from . import theory
    y1 = float(theory.y1_star(lam, mu=mu, Gamma=Gamma, xi=xi))
    c2 = float(theory.c2(y1, lam, mu=mu, Gamma=Gamma, xi=xi))
    return 2.0 / math.sqrt(c2 - beta * beta)


def debounce(times, kinds, tau):
    """Drop pairs of consecutive events closer than ``tau`` (Gibbs blips of a truncated modal
    string); returns (times, kinds, number of pairs dropped)."""
    ot, ok = [], []
    n = 0
    for t, k in zip(times, kinds):
        if ot and t - ot[-1] < tau:
            ot.pop()
            ok.pop()
            n += 1
        else:
            ot.append(t)
            ok.append(k)
    return np.asarray(ot, float), np.asarray(ok, dtype="U5"), n


def events_of(res):
    """(times, kinds) arrays from an engine Result (structured) or a reference Result (list of Event)."""
    ev = res.events
    if isinstance(ev, np.ndarray):
        return np.asarray(ev["time"], float), np.asarray(ev["kind"], dtype="U5")
    return (np.array([e.time for e in ev], float), np.array([e.kind for e in ev], dtype="U5"))


def analyse_events(times, kinds, beta, t1, t0=None, *, window=WINDOW):
    """Steady-state figures from the events in ``[t0, t1]`` (default ``t0 = t1 - window``), as a dict.

    Keys: ``regime`` (module docstring; ``helmholtz_mod`` marks Helmholtz motion whose release
    spacing repeats only every k > 1 releases), ``P`` (motion period: the mean of the k-release
    spacing), ``k``, ``m`` (``round(P0 / P)``, 2 for an octave), ``cents``
    (``1200 log2(m P / (n P0))``, n = round(P / P0) for a motion over n nominal periods),
    ``slip`` (slip fraction between the first and last release), ``spread``, ``rel_per_P0``
    (releases per nominal period), ``releases``, ``n_rel``; ``split`` (k = 2), ``gap``,
    ``cents_range`` (bursting), ``spread1``, ``P1`` (helmholtz_mod) when they apply.
    """
    t0 = t1 - window if t0 is None else t0
    P0 = period0(beta)
    out = dict(regime="", P=math.nan, cents=math.nan, m=1, k=0, slip=math.nan, spread=math.nan,
               rel_per_P0=math.nan, releases=np.empty(0), n_rel=0)
    late = (times >= t0) & (times <= t1)
    rel = times[late & (kinds == "slip")]
    out["n_rel"] = int(rel.size)
    out["releases"] = rel
    if not np.any(kinds == "slip"):
        out["regime"] = "silent"
        return out
    if not np.any(late):
        before = kinds[times < t0]
        out["regime"] = "silent" if before.size and before[-1] == "stick" else "sliding"
        return out
    if rel.size < 4:
        out["regime"] = "aperiodic"
        return out
    d1 = np.diff(rel)
    out["rel_per_P0"] = P0 / d1.mean()
    if d1.max() > BURST_GAP * P0:
        # trains of releases separated by long stick phases (the note stops and restarts)
        intra = d1[d1 < 1.5 * P0]
        out["regime"] = "bursting"
        out["gap"] = float(d1.max())
        if intra.size:
            c = 1200.0 * np.log2(intra / P0)
            out["cents"] = float(np.median(c))
            out["cents_range"] = (float(c.min()), float(c.max()))
    best = None
    for k in range(1, 9):
        if rel.size < k + 3:
            break
        dk = rel[k:] - rel[:-k]
        if dk.std() < SPREAD_TOL:
            best = (k, dk.mean(), dk.std())
            break
    # slip fraction between the first and last release of the window
    slip_time = 0.0
    start = None
    for t, kd in zip(times, kinds):
        if t < rel[0] or t > rel[-1]:
            continue
        if kd == "slip":
            start = t
        elif kd == "stick" and start is not None:
            slip_time += t - start
            start = None
    out["slip"] = slip_time / (rel[-1] - rel[0])
    if out["regime"] == "bursting":
        return out
    if best is None:
        out["regime"] = "aperiodic"
        out["spread"] = float(d1.std())
        return out
    k, P, sd = best
    m = max(1, int(round(P0 / P)))
    nn = max(1, int(round(P / P0)))           # motion repeating over nn nominal periods (subharmonic)
    out.update(k=k, P=P, spread=sd, m=m, cents=1200.0 * math.log2(m * P / (nn * P0)))
    if k == 2:
        out["split"] = float(min(d1[0], d1[1]) / P)
    elif k == 1 and m == 2:
        out["split"] = 0.5
    if k == 1 and m == 1 and abs(P / P0 - 1.0) < 0.1:
        out["regime"] = "helmholtz"
    elif k > 1 and abs(d1.mean() / P0 - 1.0) < 0.1 and d1.std() < 0.01 * P0:
        # one release per nominal period, but the spacing repeats only every k releases (spread > 1e-3
        # at k = 1): Helmholtz motion with a period-k modulation of the release times
        out["regime"] = "helmholtz_mod"
        out["spread1"] = float(d1.std())
        out["P1"] = P / k
    else:
        out["regime"] = "multi_slip"
    return out


def regime_label(a, split=False):
    """A readable label of an :func:`analyse_events` dict (with details when ``split``)."""
    if a["regime"] == "multi_slip":
        extra = f", split {a['split']:.2f}" if split and "split" in a else ""
        return f"multi_slip ({a['rel_per_P0']:.0f}/P0{extra})"
    if a["regime"] == "helmholtz_mod":
        return (f"helmholtz, period-{a['k']} modulated (spacing spread {a['spread1']:.1e})" if split
                else f"helmholtz, period-{a['k']} modulated")
    if a["regime"] == "bursting" and split:
        return f"bursting (stick gaps up to {a['gap']:.1f})"
    return a["regime"]


def time_to_steady(times, kinds, P, k, *, rtol=0.005):
    """Time of the first release from which every k-release spacing stays within rtol * P of P.

    ``nan`` when the motion is not periodic (P is nan).
    """
    if not math.isfinite(P) or k < 1:
        return math.nan
    rel = times[kinds == "slip"]
    if rel.size < k + 1:
        return math.nan
    bad = np.abs((rel[k:] - rel[:-k]) - P) > rtol * P
    if not np.any(bad):
        return float(rel[0])
    last = int(np.nonzero(bad)[0][-1])        # the spacing rel[last + k] - rel[last] is off
    return float(rel[min(last + 1, rel.size - 1)])


@dataclass
class Analysis:
    """The steady state of one run; the same fields in every regime (nan where one does not apply).

    Attributes
    ----------
    regime : str
        One of :data:`REGIMES`.
    period : float
        Motion period from the release events (dimensionless), over ``motion_releases`` releases.
    period_audio : float
        Period from the bridge force's samples (:func:`period_from_audio`), nan if not measured.
    nominal_period : float
        ``2 / sqrt(1 - beta^2)``, the damped string's own period.
    cents : float
        ``1200 log2(P / P0)`` reduced to the nominal period (octaves and subharmonics folded,
        see ``octave``); positive = flat.  For ``bursting``: the median within the trains.
    cents_nl : float
        The same against :func:`period_nonlinear` (Gamma > 0; equals ``cents`` at Gamma = 0).
    f0_hz : float
        ``f0_nominal * P0 / (m P / n)``: the played frequency in Hz if a nominal frequency
        was given (the frequency of the string's own period at beta = 0), else nan.
    stick_fraction, slips_per_period : float
        Fraction of time sticking; releases per nominal period.
    amplitude : float
        RMS of the bridge force minus its mean over the window (nan without the signal).
    time_to_steady : float
        Time of the release from which the release spacing stays within 0.5 % of the period.
    motion_releases : int
        k: the release spacing repeats after k releases (0 if aperiodic).
    octave : int
        m = round(P0 / P) (2: the motion plays the octave).
    n_releases : int
        Releases in the window.
    window : tuple of float
        The analysed time interval.
    """

    regime: str
    period: float
    period_audio: float
    nominal_period: float
    cents: float
    cents_nl: float
    f0_hz: float
    stick_fraction: float
    slips_per_period: float
    amplitude: float
    time_to_steady: float
    motion_releases: int
    octave: int
    n_releases: int
    window: tuple

    def as_dict(self) -> dict:
        return asdict(self)


def analyze(result, *, window=WINDOW, t_end=None, f0_hz=None, debounce_tau=None, audio=True) -> Analysis:
    """Analyse an engine ``Result`` or a ``bowsynth.reference`` result.

    Parameters
    ----------
    result : Result
        With ``events`` and ``params`` (engine: a ``StringParams``; reference: a dict with
        ``beta``); ``signals["bridge_force"]`` for the amplitude and the audio period,
        ``signals["friction"]`` for ``cents_nl``, ``signals["contact_velocity"]`` to tell
        sliding from silence when there is no event at all.
    window : float
        Length of the steady window ending at ``t_end`` (default: the last sample time).
    f0_hz : float, optional
        Nominal frequency (Hz) of the string at rest (period 2); fills ``f0_hz``.
    debounce_tau : float, optional
        Drop event pairs closer than this (a modal reference with N modes: 4 / N).
    audio : bool
        Also measure the period from the bridge force's samples.
    """
    p = result.params
    get = (lambda k, d=0.0: getattr(p, k, d)) if not isinstance(p, dict) else (lambda k, d=0.0: p.get(k, d))
    times, kinds = events_of(result)
    if debounce_tau:
        times, kinds, _ = debounce(times, kinds, debounce_tau)
    return analyze_arrays(times, kinds, result.t, result.signals,
                          {k: float(get(k)) for k in ("mu", "v0", "xi", "beta", "Gamma")},
                          window=window, t_end=t_end, f0_hz=f0_hz, audio=audio)


def analyze_arrays(times, kinds, t, signals, params, *, window=WINDOW, t_end=None, f0_hz=None,
                   audio=True) -> Analysis:
    """:func:`analyze` on plain arrays: event times and kinds, sample times ``t``, a mapping of
    signals (any of ``bridge_force``, ``friction``, ``contact_velocity``, sampled at ``t``) and
    the parameters ``mu, v0, xi, beta, Gamma`` (``v0`` as constant during the window)."""
    times = np.asarray(times, float)
    kinds = np.asarray(kinds, dtype="U5")
    beta, Gamma = float(params["beta"]), float(params.get("Gamma", 0.0))
    t = np.asarray(t, float)
    t1 = float(t[-1]) if t_end is None else float(t_end)
    t0 = t1 - window
    a = analyse_events(times, kinds, beta, t1, t0)
    regime = "helmholtz" if a["regime"] == "helmholtz_mod" else a["regime"]
    sel = (t >= t0) & (t <= t1)
    cv = signals.get("contact_velocity")
    if regime == "silent" and times.size == 0 and cv is not None and np.any(sel):
        # never stuck and never released: slipping from the first sample on
        h = float(params["v0"]) - np.asarray(cv)[sel]
        if np.min(np.abs(h)) > 1e-9:
            regime = "sliding"
    P0 = period0(beta)
    bf = signals.get("bridge_force")
    amp = math.nan
    per_audio = math.nan
    if bf is not None and np.count_nonzero(sel) > 8:
        w = np.asarray(bf)[sel]
        amp = float(np.sqrt(np.mean((w - w.mean()) ** 2)))
        if audio and regime not in ("silent", "sliding") and amp > 0:
            dt = float(np.median(np.diff(t[sel])))
            per_audio = period_from_audio(w, 1.0 / dt, fmin=0.5 / (4.0 * P0), fmax=8.0 / P0)
            if math.isfinite(per_audio) and math.isfinite(a["P"]):
                # the audio sees the nominal period where the events see a k-release motion
                # period: report it over the same number of nominal periods
                ratio = a["P"] / per_audio
                if ratio > 1.5:
                    per_audio *= round(ratio)
    P = float(a["P"])
    cents_nl = a["cents"]
    fr = signals.get("friction")
    if Gamma > 0 and math.isfinite(P) and fr is not None:
        lam = float(np.mean(np.asarray(fr)[sel]))
        Pn = period_nonlinear(beta, mu=float(params["mu"]), Gamma=Gamma, xi=float(params["xi"]), lam=lam)
        nn = max(1, int(round(P / P0)))
        cents_nl = 1200.0 * math.log2(a["m"] * P / (nn * Pn))
    f0 = math.nan
    if f0_hz is not None and math.isfinite(a["cents"]):
        f0 = float(f0_hz) * 2.0 / P0 * 2.0 ** (-a["cents"] / 1200.0)
    if math.isfinite(a["slip"]):
        stick = 1.0 - float(a["slip"])
    else:
        stick = 1.0 if regime == "silent" else 0.0 if regime == "sliding" else math.nan
    return Analysis(regime=regime, period=P, period_audio=float(per_audio), nominal_period=P0,
                    cents=float(a["cents"]), cents_nl=float(cents_nl), f0_hz=f0, stick_fraction=stick,
                    slips_per_period=float(a["rel_per_P0"]) if math.isfinite(a["rel_per_P0"]) else 0.0,
                    amplitude=amp, time_to_steady=time_to_steady(times, kinds, P, a["k"]),
                    motion_releases=int(a["k"]), octave=int(a["m"]), n_releases=int(a["n_rel"]),
                    window=(t0, t1))


# ---------------------------------------------------------------------------
# pitch from audio

def _difference(x, tau_max):
    """YIN's difference function d(tau) = sum_j (x_j - x_{j+tau})^2, j < n - tau_max, tau <= tau_max."""
    n = x.size
    w = n - tau_max
    nfft = 1 << int(math.ceil(math.log2(n + w)))
    r = np.fft.irfft(np.fft.rfft(x, nfft) * np.conj(np.fft.rfft(x[:w], nfft)), nfft)[:tau_max + 1]
    cs = np.concatenate(([0.0], np.cumsum(x * x)))
    e0 = cs[w]
    etau = cs[np.arange(tau_max + 1) + w] - cs[np.arange(tau_max + 1)]
    return e0 + etau - 2.0 * r


def period_from_audio(x, fs, *, fmin=20.0, fmax=4000.0, threshold=0.1):
    """Period (in the units of 1/fs) of a periodic signal by YIN with parabolic interpolation.

    The cumulative-mean-normalised difference picks the first dip below ``threshold`` (or
    the global minimum); the period is the vertex of the parabola through the raw difference
    function at that lag and its neighbours.  Returns nan if the signal is too short (less
    than two periods of ``fmin``) or has no dip.
    """
    x = np.asarray(x, float)
    x = x - x.mean()
    tau_min = max(2, int(fs / fmax))
    tau_max = int(math.ceil(fs / fmin))
    if x.size < 2 * tau_max + 2 or not np.any(x):
        return math.nan
    d = _difference(x, tau_max)
    cm = np.ones_like(d)
    cs = np.cumsum(d[1:])
    cm[1:] = d[1:] * np.arange(1, d.size) / np.where(cs > 0, cs, 1.0)
    below = np.nonzero(cm[tau_min:tau_max] < threshold)[0]
    if below.size:
        i = tau_min + int(below[0])
        while i + 1 < tau_max and cm[i + 1] < cm[i]:
            i += 1
    else:
        i = tau_min + int(np.argmin(cm[tau_min:tau_max]))
        if cm[i] > 0.5:
            return math.nan
    if i <= 0 or i >= tau_max:
        return math.nan
    return _refine(x, i, tau_max) / fs


def _refine(x, i, tau_max, up=8):
    """Sub-sample minimum of the difference function near lag i: the signal upsampled ``up``
    times (polyphase, band-limited), d evaluated at the fine lags around up * i, and the vertex
    of the parabola through the fine minimum and its neighbours (the parabola's bias, from
    d's quartic term, shrinks as 1/up^2: 0.013 sample at up = 1 on a 29-harmonic sawtooth)."""
    from scipy.signal import resample_poly
    xu = resample_poly(x, up, 1)
    edge = 16 * up                                 # the filter's edge transients
    w = xu.size - 2 * edge - up * (tau_max + 1)
    if w < up * 8:
        w = xu.size - 2 * edge - up * (i + 2)
    seg = xu[edge:edge + w]
    lags = np.arange(up * (i - 1), up * (i + 1) + 1)
    dd = np.array([np.sum((seg - xu[edge + L:edge + L + w]) ** 2) for L in lags])
    j = int(np.argmin(dd))
    if j == 0 or j == lags.size - 1:
        return float(lags[j]) / up
    a, b, c = dd[j - 1], dd[j], dd[j + 1]
    den = a - 2.0 * b + c
    off = 0.5 * (a - c) / den if den > 0 else 0.0
    return (lags[j] + off) / up


def nearest_note(f_hz, a4=440.0):
    """(note name, its frequency, cents of f_hz against it; positive = flat, i.e. below the note)."""
    names = ("C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B")
    m = int(round(69 + 12 * math.log2(f_hz / a4)))
    fn = a4 * 2.0 ** ((m - 69) / 12.0)
    return f"{names[m % 12]}{m // 12 - 1}", fn, 1200.0 * math.log2(fn / f_hz)


def pitch_track(x, fs, *, frame=None, hop=None, fmin=30.0, fmax=2000.0):
    """(times s, f0 Hz) of a signal by :func:`period_from_audio` on overlapping frames
    (default frame: 4 periods of fmin, hop: a quarter frame); nan where no pitch."""
    frame = int(frame or 4 * fs / fmin)
    hop = int(hop or frame // 4)
    ts, fs_ = [], []
    for s in range(0, max(1, x.size - frame + 1), hop):
        w = x[s:s + frame]
        per = period_from_audio(w, fs, fmin=fmin, fmax=fmax) if np.ptp(w) > 0 else math.nan
        ts.append((s + frame / 2) / fs)
        fs_.append(1.0 / per if math.isfinite(per) and per > 0 else math.nan)
    return np.asarray(ts), np.asarray(fs_)


def analyze_wav(path, *, f0=None, fmin=30.0, fmax=2000.0, plot=None) -> dict:
    """Pitch of a WAV file: JSON-ready dict with ``f0_hz`` (median of the pitch track over the
    frames whose level is within 20 dB of the loudest), ``cents`` against ``f0`` or the nearest
    equal-tempered note (positive = flat), and the ``pitch_track``; optional PNG ``plot``
    (waveform, spectrum, pitch track in cents)."""
    import soundfile as sf
    try:
        x, fs = sf.read(str(path), always_2d=True)
    except (RuntimeError, sf.LibsndfileError) as e:    # pragma: no cover - message depends on libsndfile
        raise InputFileError(f"{path}: cannot read as audio ({e})") from e
    except FileNotFoundError as e:
        raise InputFileError(f"{path}: no such file") from e
    if f0 is not None and not (isinstance(f0, (int, float)) and 0 < f0 < fs / 2):
        raise ParameterError(f"--f0 = {f0!r} must be in (0, fs/2 = {fs / 2:g}) Hz")
    x = x.mean(axis=1)
    if x.size < 4 * fs / fmin:
        raise InputFileError(f"{path}: {x.size} samples is too short (need {int(4 * fs / fmin)} at {fs} Hz)")
    tt, ff = pitch_track(x, fs, fmin=fmin, fmax=fmax)
    frame = int(4 * fs / fmin)
    lev = np.array([np.sqrt(np.mean(x[int(t * fs - frame / 2):int(t * fs + frame / 2)] ** 2)) for t in tt])
    loud = lev >= 0.1 * lev.max() if lev.size and lev.max() > 0 else np.zeros(tt.size, bool)
    good = loud & np.isfinite(ff)
    out = {"file": str(path), "fs": int(fs), "duration_s": x.size / fs}
    if not np.any(good):
        out.update(f0_hz=None, cents=None, reference_hz=f0, note=None, pitch_track=[])
    else:
        f_med = float(np.median(ff[good]))
        if f0 is None:
            note, fref, cents = nearest_note(f_med)
        else:
            note, fref, cents = None, float(f0), 1200.0 * math.log2(f0 / f_med)
        out.update(f0_hz=f_med, cents=cents, reference_hz=fref, note=note)
        out["pitch_track"] = [{"t_s": float(t), "f0_hz": float(f) if np.isfinite(f) else None,
                               "cents": float(1200.0 * math.log2(fref / f)) if np.isfinite(f) else None}
                              for t, f in zip(tt, ff)]
    if plot:
        _plot_wav(plot, x, fs, tt, ff, out)
    return out


def _plot_wav(path, x, fs, tt, ff, info):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, figsize=(7, 7))
    ax[0].plot(np.arange(x.size) / fs, x, lw=0.4)
    ax[0].set(xlabel="time (s)", ylabel="signal", title=str(info["file"]))
    n = min(x.size, 1 << 16)
    seg = x[(x.size - n) // 2:(x.size + n) // 2] * np.hanning(n)
    spec = np.abs(np.fft.rfft(seg))
    fr = np.fft.rfftfreq(n, 1.0 / fs)
    ax[1].plot(fr[1:], 20 * np.log10(spec[1:] / spec.max() + 1e-12), lw=0.5)
    ax[1].set(xscale="log", xlabel="frequency (Hz)", ylabel="dB", ylim=(-100, 3))
    if info.get("f0_hz"):
        ref = info["reference_hz"]
        ax[2].plot(tt, 1200.0 * np.log2(ref / ff), ".-", ms=2)
        ax[2].set(ylabel=f"cents vs {ref:.2f} Hz (+ = flat)")
    ax[2].set(xlabel="time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=72)
    plt.close(fig)


def add_parser(sub):
    """Register ``bowsynth analyze`` on the CLI's subparsers."""
    a = sub.add_parser("analyze", help="pitch of a WAV file (JSON on stdout)", allow_abbrev=False,
                       description="Pitch of any WAV file (ours or a recording) by YIN on frames: "
                       "JSON on stdout with f0_hz (median over the loud frames), cents against the "
                       "nearest equal-tempered note (A4 = 440 Hz) or --f0 (positive = flat), and the "
                       "pitch track; --plot writes waveform, spectrum and pitch track in cents.")
    a.add_argument("file", metavar="FILE.wav")
    a.add_argument("--f0", type=float, default=None, metavar="HZ", help="reference frequency for cents")
    a.add_argument("--fmin", type=float, default=30.0, metavar="HZ", help="lowest pitch (default: %(default)s)")
    a.add_argument("--fmax", type=float, default=2000.0, metavar="HZ", help="highest pitch (default: %(default)s)")
    a.add_argument("--plot", default=None, metavar="FIG.png", help="write a figure (needs matplotlib)")
    a.set_defaults(func=cmd_analyze)


def cmd_analyze(args) -> int:
    import json
    if not 0 < args.fmin < args.fmax:
        raise ParameterError(f"--fmin {args.fmin:g} / --fmax {args.fmax:g}: need 0 < fmin < fmax")
    from .wavio import _jsonable
    out = analyze_wav(args.file, f0=args.f0, fmin=args.fmin, fmax=args.fmax, plot=args.plot)
    print(json.dumps(_jsonable(out), allow_nan=False))        # strict JSON: NaN -> null
    return 0
