"""Render a bowed note to an array or a WAV file.

The block loop is :class:`bowsynth.driver.Driver`; the filters live in
:mod:`bowsynth.dsp`, the WAV policy in :mod:`bowsynth.wavio` (their public
names are re-exported here).

The chain::

    controls (seconds, preset units) --ControlSet--> engine rows at fs*os   } block by
    Voice.process (exact or rom) at fs*os --> one signal in physical units  } block
    anti-aliasing FIR + decimation by os --> fs                            } (streamed)
    DC-blocking high-pass (10 Hz) --> optional body filter (modal bank)   } (state carried)
    kept in memory, or spooled to disk (``spool``: constant memory)
    then gain (fixed, or normalised to a stated sample peak), and for a WAV:
    clip-and-count (PCM), TPDF dither (16 bit only), soundfile with an
    explicit subtype, written to a temporary file in the target folder and
    renamed at the end together with a sidecar JSON ``<out>.wav.json``
    (``note.wav`` -> ``note.wav.json``, so it can never be a user's
    ``note.json`` control file) holding the parameters and the gain.

Signals (``output``): ``bridge_force`` T0 u_x(0) in N (the natural audio
output), ``contact_velocity`` the string velocity at the bow in m/s,
``friction`` the friction force T0 mu lambda = mu_s F_N lambda in N;
dimensionless presets have T0 = c = 1.  Rows are converted at the internal
rate, before decimation.

Oversampling: the engine runs at ``fs * os``.  The exact model's bridge force
is band-limited in the engine (``Voice(bandlimit=True)``: BLEP/BLAMP at every
jump and kink of the arriving wave, docs/engine.md), so ``os`` is what the
delay lines need (each at least :data:`MIN_DELAY` samples plus its loss taps:
high notes and a bow close to the bridge need more), usually 1.  The other
signals, and ``bandlimit=False``, take the larger of that,
:data:`DEFAULT_OVERSAMPLE` and ``ALIAS_RATIO f0 / fs`` (anti-aliasing by
oversampling, measured in ``benchmarks/aliasing.py``); ``oversample=N``
forces N (an error if N is too small for the delays).  The decimation
filter is a linear-phase Kaiser-window FIR (100 dB stopband) with its
cutoff at fs/2 and the transition band fs/2 +- 0.0465 fs: everything that
folds back lands above 0.4535 fs (20 kHz at 44.1 kHz).  It is aligned (its
group delay removed), so the output starts at t = 0 like the engine.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from .controls import CONTROL_NAMES, ControlSet, as_curve, default_curves, load_control_file
from .driver import Driver, NoteSource
from .dsp import (BODY_MODES, BodyFilter, BodyFilterStream, Decimator, SosChain,  # noqa: F401 (re-exported)
                  butter2_highpass, decimation_filter)
from .errors import InstabilityError, ParameterError
from .validate import choice, integer, number
from .presets import Preset, load_preset
from .wavio import (DEFAULT_SUBTYPE, MAX_SEED, SUBTYPES, Spool, _jsonable,  # noqa: F401
                    apply_gain, check_target, db, output_gain, quantize, sidecar_path, write_wav)

OUTPUTS = ("bridge_force", "contact_velocity", "friction")
DEFAULT_FS = 48000
DEFAULT_DURATION = 3.0
DEFAULT_NORMALIZE_DB = -1.0
DEFAULT_OVERSAMPLE = 2
ALIAS_RATIO = 200.0              # internal rate >= 200 f0 (see antialias_oversampling)
MAX_OVERSAMPLE = 64
MIN_DELAY = 5.0
BLOCK = 4096                     # output samples per engine block
MIN_HIGHPASS = 0.1               # Hz: a lower corner is numerically no filter (poles at 1 - 1e-11)



# ---------------------------------------------------------------------------
# the render
# ---------------------------------------------------------------------------
@dataclass
class Rendered:
    """What :func:`render_full` returns: ``samples`` at ``fs`` (gain applied; None when
    the render went to a ``spool``, which then holds the raw samples and the gain),
    ``info`` (everything the sidecar records), ``events`` (the engine's switch
    records, times in the engine's dimensionless time)."""

    samples: np.ndarray | None
    fs: int
    info: dict
    events: np.ndarray | None = None
    spool: Any = None


def _post_block(post, x: np.ndarray, pieces: list, spool) -> float:
    """Post-filter one output block (state carried), check it, keep or spool it; its peak."""
    for f in post:
        x = f.process(x)
    if not np.all(np.isfinite(x)):
        raise InstabilityError("the rendered signal is not finite")
    if spool is None:
        pieces.append(x)
    else:
        spool.write(x)
    return float(np.max(np.abs(x)))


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
    shortest = min(xi_lo, 2.0 * (1.0 - xi_hi))          # do = xi/dt, dn = 2(1-xi)/dt
    for k in range(1, MAX_OVERSAMPLE + 1):
        dt = 2.0 * f_hi / (fs * k)
        delay = shortest / dt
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
                antialias: bool = True, bandlimit: bool | None = None, spool=None) -> Rendered:
    """Render a bowed note; see :func:`render` for the parameters.

    ``spool`` (a :class:`bowsynth.wavio.Spool`): write the raw samples there
    block by block instead of keeping them (a render of any length in
    constant memory; :func:`bowsynth.wavio.write_wav` then takes the spool).

    ``keep_events`` returns the engine's switch records too; ``antialias=False``
    decimates by dropping samples (no filter) and leaves the engine's output as it is
    (for measuring aliasing only).  ``bandlimit``: the exact model's band-limited bridge
    force (None: on with ``antialias`` for ``output="bridge_force"``; False: the point
    values, anti-aliased by oversampling alone, as before it existed).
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
    # exact: the bridge force is band-limited in the engine (BLEP/BLAMP at the sub-sample
    # jumps and kinks), so it needs no oversampling for anti-aliasing; the other signals do
    can_bandlimit = antialias and model == "exact" and output == "bridge_force"
    bandlimit = can_bandlimit if bandlimit is None else bool(bandlimit) and can_bandlimit
    if oversample is None:
        # rom: 1 (the paper's research model is smooth between its located events, and
        # slow: ~15-50 us/sample today)
        alias = antialias_oversampling(pre, bounds, fs) if model == "exact" and not bandlimit else 1
        os_f = max(alias, need)
    else:
        oversample = integer(oversample, "oversample", 1, MAX_OVERSAMPLE)
        if oversample < need:
            raise ParameterError(f"oversample = {oversample} is too small: the delay lines need "
                                 f"at least {need} here (high note or bow close to the bridge)")
        os_f = int(oversample)
    fs_int = fs * os_f

    from .engine import Voice
    params = pre.engine_params(model)
    cents_lo = 100.0 * bounds["pitch"][0] - bounds["vibrato_depth"][1]
    f_lo = pre.f0_hz * 2.0 ** (cents_lo / 1200.0)
    dt0 = 2.0 * pre.f0_hz / fs_int
    voice = Voice(model, params, dt=dt0, max_delay=fs_int / f_lo + 8.0,
                  bandlimit=bandlimit)
    ctl = ControlSet(curves, pre, fs_int, smooth_s=smooth)
    dec = Decimator(os_f, None if antialias else np.r_[np.zeros(os_f - 1), 1.0, np.zeros(os_f - 1)])
    hp = SosChain(butter2_highpass(highpass, fs)) if highpass > 0 else None
    bf = BodyFilterStream(body, fs, 1) if body != "none" else None

    n_out = int(round(duration * fs))
    n_int = n_out * os_f
    scale = {"contact_velocity": pre.c, "friction": pre.T0, "bridge_force": pre.T0}[output]
    src = NoteSource(voice, ctl, output, scale, keep_events=keep_events)
    # the post-filters run block by block with their state carried (the same samples as
    # filtering the whole signal); the blocks are kept, or spooled to disk (constant memory)
    post = [f for f in (hp, bf) if f is not None]
    pieces, n_done, peak_raw = [], 0, 0.0
    for x in Driver(src, [dec]).blocks(n_int, BLOCK * os_f, progress):
        x = x[0][:n_out - n_done]
        if x.size == 0:
            continue
        n_done += x.size
        peak_raw = max(peak_raw, _post_block(post, x, pieces, spool))
    if n_done < n_out:                       # the decimator's flush falls short: zeros, filtered too
        peak_raw = max(peak_raw, _post_block(post, np.zeros(n_out - n_done), pieces, spool))
    t_engine, n_events, n_slips, evs = src.t_engine, src.n_events, src.n_slips, src.events
    g_db = output_gain(peak_raw, normalize, gain)
    if spool is None:
        y = apply_gain(np.concatenate(pieces) if pieces else np.zeros(0), g_db)
    else:
        y = None
        spool.gain_db = g_db
    peak_out = float(apply_gain(np.array([peak_raw]), g_db)[0])   # = max |y| (scaling is monotone)
    elapsed = time.perf_counter() - t_start
    info = {
        "bowsynth_version": __version__,
        "preset": pre.name, "preset_file": pre.path, "description": pre.description,
        "kind": pre.kind, "paper": pre.paper,
        "model": model, "fs": fs, "oversample": os_f, "fs_internal": fs_int, "bandlimited": bandlimit,
        "duration_s": duration, "samples": n_out, "output": output,
        "output_unit": ("m/s" if output == "contact_velocity" else "N")
        if pre.kind == "instrument" else "dimensionless",
        "f0_hz": pre.f0_hz, "body": body, "highpass_hz": highpass, "smooth_s": smooth,
        "gain_db": g_db, "normalize_dbfs": normalize if gain is None else None,
        "peak_raw": peak_raw, "peak_dbfs": db(peak_out) if n_out else -math.inf,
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
    return Rendered(samples=y, fs=fs, info=info, events=events, spool=spool)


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
