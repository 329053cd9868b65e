"""Render a bowed note to an array or a WAV file.

The chain::

    controls (seconds, preset units) --ControlSet--> engine rows at fs*os   } block by
    Voice.process (exact or rom) at fs*os --> one signal in physical units  } block
    anti-aliasing FIR + decimation by os --> fs                            } (streamed)
    DC-blocking high-pass (10 Hz) --> optional body filter (modal bank)
    then gain (fixed, or normalised to a stated sample peak), and for a WAV:
    clip-and-count (PCM), TPDF dither (16 bit only), soundfile with an
    explicit subtype, written to a temporary file in the target folder and
    renamed at the end, plus a sidecar JSON ``<out>.wav.json`` (``note.wav`` ->
    ``note.wav.json``, so it can never be a user's ``note.json`` control
    file) with the parameters and the gain.

Signals (``output``): ``bridge_force`` T0 u_x(0) in N (the natural audio
output), ``contact_velocity`` the string velocity at the bow in m/s,
``friction`` the friction force T0 mu lambda = mu_s F_N lambda in N;
dimensionless presets have T0 = c = 1.  Rows are converted at the internal
rate, before decimation.

Oversampling: the engine runs at ``fs * os``.  ``os`` is the larger of
:data:`DEFAULT_OVERSAMPLE` and ``ALIAS_RATIO f0 / fs`` (anti-aliasing:
measured in ``benchmarks/aliasing.py``) and what the exact model needs
(each delay line at least :data:`MIN_DELAY` samples plus its loss taps:
high notes and a bow close to the bridge need more); ``oversample=N``
forces N (an error if N is too small for the delays).  The decimation
filter is a linear-phase Kaiser-window FIR (100 dB stopband) with its
cutoff at fs/2 and the transition band fs/2 +- 0.0465 fs: everything that
folds back lands above 0.4535 fs (20 kHz at 44.1 kHz).  It is aligned (its
group delay removed), so the output starts at t = 0 like the engine.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
from scipy import signal as sps

from .controls import CONTROL_NAMES, ControlSet, as_curve, default_curves, load_control_file
from .errors import BowsynthWarning, OutputFileError, ParameterError
from .validate import choice, clip, integer, number
from .presets import Preset, load_preset

OUTPUTS = ("bridge_force", "contact_velocity", "friction")
SUBTYPES = ("PCM_16", "PCM_24", "FLOAT")
DEFAULT_FS = 48000
DEFAULT_DURATION = 3.0
DEFAULT_SUBTYPE = "PCM_24"
DEFAULT_NORMALIZE_DB = -1.0
DEFAULT_OVERSAMPLE = 2
ALIAS_RATIO = 200.0              # internal rate >= 200 f0 (see antialias_oversampling)
MAX_OVERSAMPLE = 64
MIN_DELAY = 5.0
BLOCK = 4096                     # output samples per engine block
MAX_QUIET_GAIN_DB = 60.0         # a normalisation gain above this is reported (a nearly silent note)
MAX_SEED = 2 ** 63 - 1
MIN_HIGHPASS = 0.1               # Hz: a lower corner is numerically no filter (poles at 1 - 1e-11)

#: Body filters: a first-order tilt (+6 dB/octave from ``tilt_hz[0]`` to
#: ``tilt_hz[1]``: the radiated pressure follows the body's velocity rather
#: than the bridge force, so it is brighter than the force's 1/k sawtooth), then
#: a direct path plus a parallel bank of constant-peak band-pass biquads, one
#: per mode (frequency Hz, Q, gain relative to the direct path).  The modes
#: are typical values of the lowest "signature" modes from the
#: violin-acoustics literature: the f-hole air mode A0, the corpus modes CBR,
#: B1-, B1+, and the broad "bridge hill" (e.g. Woodhouse, "The acoustics of
#: the violin: a review", Rep. Prog. Phys. 77 (2014) 115901; Bissinger's
#: signature-mode surveys).  They describe no particular instrument; the
#: cello set is the same pattern at the lower frequencies reported for
#: cellos (A0 ~ 100 Hz, B1 modes ~ 170-220 Hz).  A sketch of a body, not a
#: measured response.  The whole filter is scaled to unit gain at 1 kHz.
BODY_MODES = {
    "violin": {"tilt_hz": (250.0, 4000.0), "direct": 1.0, "modes": [
        (275.0, 15.0, 0.8),     # A0 (f-hole air mode)
        (405.0, 20.0, 0.4),     # CBR
        (470.0, 25.0, 1.0),     # B1-
        (540.0, 25.0, 1.0),     # B1+
        (2500.0, 2.5, 0.8),     # bridge hill
    ]},
    "cello": {"tilt_hz": (100.0, 2000.0), "direct": 1.0, "modes": [
        (100.0, 15.0, 0.8),     # A0
        (145.0, 20.0, 0.4),     # CBR-like
        (175.0, 25.0, 1.0),     # B1-
        (220.0, 25.0, 1.0),     # B1+
        (1000.0, 2.5, 0.8),     # bridge hill
    ]},
}


# ---------------------------------------------------------------------------
# streaming filters
# ---------------------------------------------------------------------------
def decimation_filter(os_factor: int, *, atten_db: float = 100.0) -> np.ndarray:
    """Kaiser-window lowpass for decimating by ``os_factor``: cutoff at the output
    Nyquist, transition +-0.0465 fs_out, length 2 os K + 1 (linear phase)."""
    if os_factor == 1:
        return np.ones(1)
    width = 2 * 0.093 / os_factor          # transition 0.4535..0.5465 fs_out, in internal-Nyquist units
    beta = sps.kaiser_beta(atten_db)
    n_est = (atten_db - 7.95) / (2.285 * math.pi * width) + 1     # Kaiser's length estimate
    k = int(math.ceil((n_est - 1) / (2 * os_factor)))
    n = 2 * os_factor * k + 1
    return sps.firwin(n, 1.0 / os_factor, window=("kaiser", beta))


class Decimator:
    """Streaming FIR decimation by an integer factor with the group delay removed.

    Output sample m is sum_j h[j] x[m os + D - j], D = (len(h) - 1) / 2; the
    input before the start is zero (the string at rest).  ``flush`` feeds the
    D zeros that the last outputs need.
    """

    def __init__(self, os_factor: int, h: np.ndarray | None = None):
        self.os = int(os_factor)
        self.h = decimation_filter(self.os) if h is None else np.asarray(h, float)
        self.D = (self.h.size - 1) // 2
        self.buf = np.zeros(self.D)          # pending input, buf[0] = x[m_next os - D]

    def process(self, x: np.ndarray) -> np.ndarray:
        if self.os == 1:
            return np.asarray(x, float)
        b = np.concatenate((self.buf, x))
        N = self.h.size
        if b.size < N:
            self.buf = b
            return np.empty(0)
        full = sps.oaconvolve(b, self.h, mode="valid") if b.size > 4 * N else \
            np.convolve(b, self.h, mode="valid")
        y = full[::self.os]
        self.buf = b[y.size * self.os:]
        return y

    def flush(self) -> np.ndarray:
        if self.os == 1:
            return np.empty(0)
        return self.process(np.zeros(self.D + self.os))


class SosChain:
    """Cascade of second-order sections with state carried between blocks."""

    def __init__(self, sos: np.ndarray):
        self.sos = np.atleast_2d(sos)
        self.zi = np.zeros((self.sos.shape[0], 2))

    def process(self, x):
        y, self.zi = sps.sosfilt(self.sos, x, zi=self.zi)
        return y


class BodyFilter:
    """Tilt, then a direct path plus a parallel bank of band-pass resonators (BODY_MODES)."""

    def __init__(self, kind: str, fs: float):
        if kind not in BODY_MODES:
            raise ParameterError(f"body = {kind!r}; valid: none, {', '.join(BODY_MODES)}")
        spec = BODY_MODES[kind]
        f1, f2 = spec["tilt_hz"]
        w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
        bt, at = sps.bilinear([1.0 / w1, 1.0], [1.0 / w2, 1.0], fs=fs)
        self.tilt = (bt, at)
        self.direct = spec["direct"]
        self.bank = []
        for f, q, g in spec["modes"]:
            if f < 0.45 * fs:
                self.bank.append((g,) + tuple(sps.iirpeak(f, q, fs=fs)))
        h = self.response(np.array([1000.0]), fs, scaled=False)
        self.scale = 1.0 / abs(h[0])

    def response(self, freqs, fs, *, scaled=True):
        """Complex frequency response at ``freqs`` (Hz)."""
        _, ht = sps.freqz(*self.tilt, worN=freqs, fs=fs)
        h = np.full(freqs.shape, self.direct, dtype=complex)
        for g, b, a in self.bank:
            h = h + g * sps.freqz(b, a, worN=freqs, fs=fs)[1]
        return ht * h * (self.scale if scaled else 1.0)

    def process(self, x):
        """Filter a whole signal (starting from rest)."""
        xt = sps.lfilter(*self.tilt, x)
        y = self.direct * xt
        for g, b, a in self.bank:
            y = y + g * sps.lfilter(b, a, xt)
        return self.scale * y


# ---------------------------------------------------------------------------
# the render
# ---------------------------------------------------------------------------
@dataclass
class Rendered:
    """What :func:`render_full` returns: ``samples`` at ``fs`` (gain applied),
    ``info`` (everything the sidecar records), ``events`` (the engine's switch
    records, times in the engine's dimensionless time)."""

    samples: np.ndarray
    fs: int
    info: dict
    events: np.ndarray | None = None


def _db(x: float) -> float:
    return 20.0 * math.log10(x) if x > 0 else -math.inf


def needed_oversampling(preset: Preset, bounds: Mapping, fs: float, model: str) -> int:
    """Smallest factor for which every delay line of the exact model has at least
    MIN_DELAY samples plus its loss taps over the whole range of the controls."""
    if model != "exact":
        return 1
    beta = preset.params["beta"]
    om = math.sqrt(1.0 - beta * beta)
    xi_lo, xi_hi = bounds["position"]
    cents_hi = 100.0 * bounds["pitch"][1] + bounds["vibrato_depth"][1]
    f_hi = preset.f0_hz * 2.0 ** (cents_hi / 1200.0)
    shortest = min(xi_lo, 2.0 * (1.0 - xi_hi))          # do = xi/(om dt), dn = 2(1-xi)/(om dt)
    for k in range(1, MAX_OVERSAMPLE + 1):
        dt = 2.0 * f_hi / (fs * k)
        delay = shortest / (om * dt)
        taps = math.ceil(6.0 * beta * delay / om)
        if delay >= MIN_DELAY + taps:
            return k
    raise ParameterError(f"the delay lines need more than {MAX_OVERSAMPLE}x oversampling "
                         f"(f0 up to {f_hi:.1f} Hz, bow at xi = {xi_lo:.4g}..{xi_hi:.4g}): "
                         "move the bow away from the bridge or lower the note")


def antialias_oversampling(preset: Preset, bounds: Mapping, fs: float) -> int:
    """At least DEFAULT_OVERSAMPLE, and fs * os >= ALIAS_RATIO x the highest f0.

    Measured (benchmarks/aliasing.py): the non-harmonic energy of a steady
    note falls with os until fs * os ~ 200 f0 and then stays at a floor
    (~ -46 dB at 1760 Hz, ~ -49 dB at 220 Hz) that is not aliasing.
    """
    cents_hi = 100.0 * bounds["pitch"][1] + bounds["vibrato_depth"][1]
    f_hi = preset.f0_hz * 2.0 ** (cents_hi / 1200.0)
    return min(MAX_OVERSAMPLE, max(DEFAULT_OVERSAMPLE, math.ceil(ALIAS_RATIO * f_hi / fs - 1e-9)))


def _resolve_curves(preset: Preset, duration: float, fs: float, controls, control_file,
                    attack_s, release_s) -> tuple[dict, float]:
    specs = {}
    if control_file is not None:
        fspecs, fdur = load_control_file(control_file)
        specs.update(fspecs)
        if fdur is not None and duration is None:
            duration = fdur
    if duration is None:
        duration = DEFAULT_DURATION
    duration = number(duration, "duration", 0.0, 3600.0, True, False, what="seconds")
    if round(duration * fs) < 1:
        raise ParameterError(f"duration = {duration:g} s is shorter than half a sample at {fs} Hz")
    if controls:
        if not isinstance(controls, Mapping):
            raise ParameterError("controls must be a mapping name -> curve")
        for k, v in controls.items():
            if k not in CONTROL_NAMES:
                raise ParameterError(f"unknown control {k!r}; known: {', '.join(CONTROL_NAMES)}")
            if v is not None:
                specs[k] = v
    curves = default_curves(preset, float(duration), attack_s=attack_s, release_s=release_s)
    for k, v in specs.items():
        curves[k] = as_curve(v, name=k, fs=fs)
    return curves, float(duration)


def render_full(preset: "str | os.PathLike | Preset" = "default", duration: float | None = None, *,
                fs: int = DEFAULT_FS, model: str | None = None,
                controls: Mapping[str, Any] | None = None, control_file=None,
                output: str = "bridge_force", oversample: int | None = None,
                body: str | None = None, highpass: float = 10.0,
                normalize: float | None = DEFAULT_NORMALIZE_DB, gain: float | None = None,
                attack: float | None = None, release: float | None = None,
                smooth: float = 0.005, keep_events: bool = False,
                progress: Callable[[float], None] | None = None,
                antialias: bool = True) -> Rendered:
    """Render a bowed note; see :func:`render` for the parameters.

    ``keep_events`` returns the engine's switch records too; ``antialias=False``
    decimates by dropping samples (no filter; for measuring aliasing only).
    """
    from . import __version__          # here, not at import: __init__ may import this module
    t_start = time.perf_counter()
    pre = load_preset(preset)
    fs = integer(fs, "fs", 8000, 384000, what="sample rate in Hz")
    model = pre.model if model is None else model
    choice(model, "model", ("exact", "rom"))
    choice(output, "output", OUTPUTS)
    if gain is not None:
        normalize = None                     # a fixed gain replaces the normalisation
    if normalize is not None:
        normalize = number(normalize, "normalize", -120.0, 0.0, what="sample peak in dBFS")
    if gain is not None:
        gain = number(gain, "gain", -300.0, 300.0, what="dB")
    highpass = number(highpass, "highpass", 0.0, 0.2 * fs, False, True, what="Hz, 0 = off")
    if 0.0 < highpass < MIN_HIGHPASS:
        raise ParameterError(f"highpass = {highpass:g} Hz: 0 (off) or at least {MIN_HIGHPASS:g} Hz")
    smooth = number(smooth, "smooth", 0.0, 0.1, what="seconds")
    attack = None if attack is None else number(attack, "attack", 0.0, 3600.0, what="seconds")
    release = None if release is None else number(release, "release", 0.0, 3600.0, what="seconds")
    body = ("none" if pre.paper else pre.body) if body is None else body
    choice(body, "body", ("none",) + tuple(BODY_MODES))

    curves, duration = _resolve_curves(pre, duration, fs, controls, control_file, attack, release)
    cs_probe = ControlSet(curves, pre, fs)
    bounds = cs_probe.check(duration)
    need = needed_oversampling(pre, bounds, fs, model)
    if oversample is None:
        # rom: 1 (the paper's research model is smooth between its located events, and
        # slow: ~15-50 us/sample today); exact: at least DEFAULT_OVERSAMPLE
        os_f = max(antialias_oversampling(pre, bounds, fs) if model == "exact" else 1, need)
    else:
        if isinstance(oversample, bool) or not isinstance(oversample, (int, np.integer)) \
                or not 1 <= oversample <= MAX_OVERSAMPLE:
            raise ParameterError(f"oversample = {oversample!r} must be an integer in [1, {MAX_OVERSAMPLE}]")
        if oversample < need:
            raise ParameterError(f"oversample = {oversample} is too small: the delay lines need "
                                 f"at least {need} here (high note or bow close to the bridge)")
        os_f = int(oversample)
    fs_int = fs * os_f

    from .engine import Voice
    params = pre.engine_params(model)
    cents_lo = 100.0 * bounds["pitch"][0] - bounds["vibrato_depth"][1]
    f_lo = pre.f0_hz * 2.0 ** (cents_lo / 1200.0)
    om = math.sqrt(1.0 - params["beta"] ** 2)
    dt0 = 2.0 * pre.f0_hz / fs_int
    voice = Voice(model, params, dt=dt0, max_delay=2.0 / (om * 2.0 * f_lo / fs_int) + 8.0)
    ctl = ControlSet(curves, pre, fs_int, smooth_s=smooth)
    dec = Decimator(os_f, None if antialias else np.r_[np.zeros(os_f - 1), 1.0, np.zeros(os_f - 1)])
    hp = SosChain(sps.butter(2, highpass, "highpass", fs=fs, output="sos")) if highpass > 0 else None
    bf = BodyFilter(body, fs) if body != "none" else None

    n_out = int(round(duration * fs))
    n_int = n_out * os_f
    blk = BLOCK * os_f
    pieces = []
    evs = []
    n_events = 0
    n_slips = 0
    sig_row = {"contact_velocity": 0, "friction": 1, "bridge_force": 2}[output]
    scale = {"contact_velocity": pre.c, "friction": pre.T0, "bridge_force": pre.T0}[output]
    from .engine import CONTROL_ROWS
    mu_row = CONTROL_ROWS["mu"]

    t_engine = 0.0
    for start in range(0, n_int, blk):
        n = min(blk, n_int - start)
        rows = ctl.block(start, n, voice.constant_controls(n))
        t0 = time.perf_counter()
        sig, ev = voice.process(n, rows)
        t_engine += time.perf_counter() - t0
        x = sig[sig_row] * scale
        if output == "friction":
            x = x * rows[mu_row]
        n_events += ev.size
        n_slips += int(np.count_nonzero(ev["kind"] == "slip"))
        if keep_events:
            evs.append(ev)
        pieces.append(dec.process(x))
        if progress is not None:
            progress((start + n) / n_int)
    pieces.append(dec.flush())
    y = np.concatenate(pieces)[:n_out] if pieces else np.zeros(0)
    if y.size < n_out:
        y = np.concatenate((y, np.zeros(n_out - y.size)))
    if hp is not None:
        y = hp.process(y)
    if bf is not None:
        y = bf.process(y)
    if not np.all(np.isfinite(y)):
        from .errors import InstabilityError
        raise InstabilityError("the rendered signal is not finite")

    peak_raw = float(np.max(np.abs(y))) if y.size else 0.0
    if gain is not None:
        g_db = float(gain)
    elif normalize is not None:
        g_db = (normalize - _db(peak_raw)) if peak_raw > 0 else 0.0
    else:
        g_db = 0.0
    if peak_raw == 0.0:
        warnings.warn("the output is all zero (silent): the bow never set the string moving "
                      "(check v0, the force and the position)", BowsynthWarning, stacklevel=2)
    elif normalize is not None and g_db > MAX_QUIET_GAIN_DB:
        warnings.warn(f"normalising to {normalize:g} dBFS takes a gain of {g_db:+.1f} dB (raw peak "
                      f"{peak_raw:.3g}): the signal is nearly silent (check v0, the force and the "
                      "position)", BowsynthWarning, stacklevel=2)
    if g_db < 6000.0:
        y = y * 10.0 ** (g_db / 20.0)
    else:                                    # a subnormal peak: 10^(g/20) alone would overflow
        y = y * 10.0 ** (g_db / 40.0) * 10.0 ** (g_db / 40.0)
    elapsed = time.perf_counter() - t_start
    info = {
        "bowsynth_version": __version__,
        "preset": pre.name, "preset_file": pre.path, "description": pre.description,
        "kind": pre.kind, "paper": pre.paper,
        "model": model, "fs": fs, "oversample": os_f, "fs_internal": fs_int,
        "duration_s": duration, "samples": n_out, "output": output,
        "output_unit": ("m/s" if output == "contact_velocity" else "N")
        if pre.kind == "instrument" else "dimensionless",
        "f0_hz": pre.f0_hz, "body": body, "highpass_hz": highpass, "smooth_s": smooth,
        "gain_db": g_db, "normalize_dbfs": normalize if gain is None else None,
        "peak_raw": peak_raw, "peak_dbfs": _db(float(np.max(np.abs(y)))) if y.size else -math.inf,
        "params_dimensionless": params, "scales": {"T0_N": pre.T0, "c_m_s": pre.c, "L_m": pre.L},
        "physical": pre.physical if pre.kind == "instrument" else None,
        "controls": {k: curves[k].describe() for k in CONTROL_NAMES},
        "control_units": {"v0": pre.velocity_unit, "force": pre.force_unit,
                          "position": "xi (fraction of the vibrating length)",
                          "pitch": "semitones", "vibrato_rate": "Hz", "vibrato_depth": "cents"},
        "events": n_events, "releases": n_slips,
        "render_seconds": elapsed, "engine_seconds": t_engine,
        "decimation_taps": int(dec.h.size),
    }
    events = np.concatenate(evs) if keep_events and evs else None
    return Rendered(samples=y, fs=fs, info=info, events=events)


def render(preset="default", duration: float | None = None, *, fs: int = DEFAULT_FS,
           model: str | None = None, controls: Mapping[str, Any] | None = None,
           control_file=None, output: str = "bridge_force", oversample: int | None = None,
           body: str | None = None, highpass: float = 10.0,
           normalize: float | None = DEFAULT_NORMALIZE_DB, gain: float | None = None,
           attack: float | None = None, release: float | None = None, smooth: float = 0.005,
           out=None, subtype: str = DEFAULT_SUBTYPE, overwrite: bool = False, seed: int = 0,
           progress: Callable[[float], None] | None = None) -> np.ndarray:
    """Render a bowed note and return it as a float array (optionally also write a WAV).

    Parameters
    ----------
    preset : str, path or Preset
        A bundled preset name (``bowsynth presets``) or a ``.toml`` file.
    duration : float, optional
        Seconds (default 3, or the control file's ``duration``).
    fs : int
        Output sample rate in Hz.
    model : {"exact", "rom"}, optional
        Default: the preset's.
    controls : mapping, optional
        ``v0, force, position, pitch, vibrato_rate, vibrato_depth`` -> a number,
        breakpoint string, list of [t, v(, shape)], array (one value per
        output sample) or callable of time (see :mod:`bowsynth.controls`).
        Missing controls follow the preset's default stroke.
    control_file : path, optional
        TOML or JSON control file; ``controls`` override it.
    output : {"bridge_force", "contact_velocity", "friction"}
    oversample : int, optional
        Force the internal oversampling factor (default: automatic).
    body : {"none", "violin", "cello"}, optional
        Body filter (default: the preset's; always "none" for paper presets).
    highpass : float
        DC-blocking 2nd-order high-pass in Hz (0 = off).
    normalize : float or None
        Target sample peak in dBFS (default -1); ignored when ``gain`` is given.
    gain : float, optional
        Fixed gain in dB applied to the signal in physical units (N or m/s).
    attack, release : float, optional
        Override the preset's default stroke (bow-speed ramp; time from bow
        lift to the end).
    smooth : float
        Width of the control smoothing window in s.
    out : path, optional
        Also write a WAV there (see :func:`write_wav`).
    subtype, overwrite, seed : WAV options.

    Returns
    -------
    samples : ndarray [shape=(n,)]
        float64 at ``fs``, the gain applied (before the WAV's clipping and dither).
    """
    if normalize is not None and gain is not None:
        normalize = None
    if out is not None:
        integer(seed, "seed", 0, MAX_SEED, what="dither seed")
        check_target(out, overwrite)
    r = render_full(preset, duration, fs=fs, model=model, controls=controls,
                    control_file=control_file, output=output, oversample=oversample, body=body,
                    highpass=highpass, normalize=normalize, gain=gain, attack=attack,
                    release=release, smooth=smooth, progress=progress)
    if out is not None:
        write_wav(out, r.samples, r.fs, subtype=subtype, overwrite=overwrite, seed=seed, info=r.info)
    return r.samples


# ---------------------------------------------------------------------------
# WAV writing
# ---------------------------------------------------------------------------
def sidecar_path(out) -> Path:
    """The sidecar JSON of a WAV: ``note.wav`` -> ``note.wav.json``."""
    p = Path(out)
    return p.with_name(p.name + ".json")


def check_target(out, overwrite: bool) -> Path:
    """Raise OutputFileError unless ``out`` is a .wav path whose WAV, sidecar and temporary
    names are legal in a writable folder and may be (over)written: an existing file or
    symlink (dangling too) needs ``overwrite``, a folder in the way is always refused."""
    if not isinstance(out, (str, os.PathLike)) or "\0" in os.fspath(out):
        raise OutputFileError(f"out = {clip(repr(out), 200)}: the output must be a path without NUL")
    try:
        return _check_target(Path(out), out, overwrite)
    except OSError as e:                             # a folder name too long, a loop of links
        raise OutputFileError(f"out = {clip(out, 200)!r}: {e.strerror or type(e).__name__}") from None


def _check_target(p: Path, out, overwrite: bool) -> Path:
    if p.suffix.lower() != ".wav":
        raise OutputFileError(f"out = {clip(out, 200)!r}: the output must be a .wav file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise OutputFileError(f"out = {clip(out, 200)!r}: folder {clip(folder, 200)!r} does not exist")
    name_max = _name_max(folder)
    for q in (p, sidecar_path(p)):
        if len(os.fsencode(q.name)) > name_max:
            raise OutputFileError(f"out = {clip(out, 200)!r}: the name {clip(q.name)!r} is longer than "
                                  f"the folder allows ({name_max} bytes; the sidecar adds '.json')")
        if q.is_dir():
            raise OutputFileError(f"{clip(q, 200)} is a folder; choose another output name")
        if not overwrite and os.path.lexists(q):
            what = "exists" if q.exists() else "exists (a dangling symlink)"
            raise OutputFileError(f"{clip(q, 200)} {what}; use --force (overwrite=True) to replace it")
    try:
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as e:
        raise OutputFileError(f"out = {clip(out, 200)!r}: cannot create a file in folder "
                              f"{clip(folder, 200)!r} ({e.strerror or type(e).__name__})") from None
    return p


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def quantize(x: np.ndarray, subtype: str, *, seed: int = 0) -> tuple[np.ndarray, int]:
    """Samples for soundfile and the number of clipped samples.

    PCM: clip to [-1, 1] (counted), TPDF dither of +-1 LSB for PCM_16 only
    (seeded), round to integers (int16, or int32 with the 24 bits on top for
    PCM_24).  FLOAT: float32, nothing clipped (overs kept, counted).
    """
    if subtype not in SUBTYPES:
        raise ParameterError(f"subtype = {subtype!r}; valid: {', '.join(SUBTYPES)}")
    over = int(np.count_nonzero(np.abs(x) > 1.0))
    if subtype == "FLOAT":
        return x.astype(np.float32), over
    xc = np.clip(x, -1.0, 1.0)
    if subtype == "PCM_16":
        rng = np.random.default_rng(seed)
        d = rng.random(x.size) - rng.random(x.size)          # TPDF, +-1 LSB
        q = np.rint(xc * 32767.0 + d)
        clipped = over + int(np.count_nonzero(np.abs(q) > 32767.0))   # dither past full scale
        return np.clip(q, -32768, 32767).astype(np.int16), clipped
    q = np.rint(xc * 8388607.0).astype(np.int32) << 8
    return q, over


def _atomic_write(path: Path, writer: Callable[[str], None]):
    """Write through a temporary file in the target folder, renamed at the end."""
    folder = path.parent if str(path.parent) else Path(".")
    name_max = _name_max(folder)
    while True:                    # like mkstemp, but with the umask's permissions
        tail = f".{os.getpid()}.{os.urandom(4).hex()}.part"
        stem = "." + path.name
        while len(os.fsencode(stem + tail)) > name_max:    # never longer than a legal name
            stem = stem[:-1]
        tmp = str(folder / (stem + tail))
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:
            continue
    try:
        writer(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_wav(out, samples: np.ndarray, fs: int, *, subtype: str = DEFAULT_SUBTYPE,
              overwrite: bool = False, seed: int = 0, info: dict | None = None) -> dict:
    """Write a mono WAV (explicit subtype) and its sidecar JSON; return the sidecar dict.

    Samples beyond +-1 are clipped (PCM) and counted, never wrapped; 16 bit
    gets seeded TPDF dither; 24 bit and float none.  Both files go through a
    temporary file in the target folder; nothing is overwritten unless
    ``overwrite``.
    """
    import soundfile as sf
    integer(seed, "seed", 0, MAX_SEED, what="dither seed")
    p = check_target(out, overwrite)
    data, clipped = quantize(np.asarray(samples, dtype=float), subtype, seed=seed)
    meta = dict(info or {})
    meta.update({"wav": p.name, "subtype": subtype, "clipped_samples": clipped if subtype != "FLOAT" else 0,
                 "over_full_scale_samples": int(np.count_nonzero(np.abs(samples) > 1.0)),
                 "dither": "TPDF +-1 LSB" if subtype == "PCM_16" else "none",
                 "dither_seed": seed if subtype == "PCM_16" else None})

    def w_wav(tmp):
        sf.write(tmp, data, fs, subtype=subtype, format="WAV")

    def w_json(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(_jsonable(meta), f, indent=1, allow_nan=True)
            f.write("\n")

    _atomic_write(p, w_wav)
    _atomic_write(sidecar_path(p), w_json)
    return meta


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating,)):
        x = float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
