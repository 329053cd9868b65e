"""MIDI files as bowed-string performances: reading, timing, instruments, the per-note report.

``render_midi(path)`` reads a Standard MIDI File with mido, builds the tempo
map itself and plays every channel on a bowed instrument through
:class:`bowsynth.stream.MidiStream` (the same object a live performance
uses), then normalises the stereo mix like ``render`` and analyses every note
from the engine's release events.

Timing (:func:`read_midi`).  Types 0 and 1 (type 2 is refused).  Every
track's delta times are summed as integers to absolute ticks; the
``set_tempo`` events of *all* tracks form one tempo map (the latest event
wins at equal ticks); the time of tick T is integrated exactly, in rational
arithmetic, over the tempo segments: t(T) = t_k + (T - T_k) tempo_k /
ticks_per_beat microseconds; each event is rounded once to the nearest output
sample (ties to even).  SMPTE division is refused.  Events at one tick keep
the order of their tracks and of the file.

Instruments (:func:`plan_instruments`): General MIDI programs 40 violin, 41
viola, 42 cello, 43 contrabass; 44 tremolo strings, 45 pizzicato (bowed,
with a notice), 48-51 string ensembles and 110 fiddle play the instrument
whose lowest string best fits the channel's lowest note (the highest
instrument whose lowest open string is at or below it: violin G3, viola C3,
cello C2, else bass); every other melodic program likewise (with a notice),
or the instrument of ``preset``.  Channel 10 is percussion and is skipped.

The per-note report (:func:`analyse_note`): from the release ("slip") events
of the note's string between its onset and the moment the bow left it.
Each interval is divided by the nominal period at its start (the pitch bend
in effect included); those within 10 % of 1 give a reference; an
interval within 3 % of it is Helmholtz-like; runs of at least 5 such
intervals are established Helmholtz motion.  ``regime``: ``helmholtz`` when
the longest run covers at least half of the intervals of the note's second
half, ``multi_slip`` when sums of k = round(P_nominal / median interval)
successive intervals repeat within 3 % there, ``raucous`` when the string
sticks and slips otherwise, ``no_stick`` with fewer than 4 releases.  The
frequency is measured over the longest run (first to last release, sub-sample
event times), ``cents`` = 1200 log2(f_nominal / f) (positive = flat, as
everywhere in bowsynth), ``attack_s`` = the start of the first run minus
the onset; ``helmholtz_force_start`` / ``_end`` are the bow force at the first
and last release of Helmholtz motion (a force ramp shows the hysteresis).
"""
from __future__ import annotations

import contextlib
import math
import sys
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import InputFileError, InstabilityError, ParameterError
from .presets import load_preset
from .instruments import INSTRUMENTS, REACH, TOP_REACH, key_of
from .validate import choice, integer, number
from .wavio import (MAX_SEED, Spool, apply_gain, atomic_outputs, check_json_target, check_target, db,
                    DEFAULT_SUBTYPE, SUBTYPES, json_writer, output_gain, wav_max_frames, write_wav)

DEFAULT_FS = 48000
DEFAULT_TAIL_S = 10.0
#: silence after the last sound that is kept (the file's closing rests, for aligning stems);
#: a file whose events run on longer than this after every string is at rest ends there
SILENT_END_S = 60.0
BLOCK = 1024                      # output samples per stream block in render_midi
FIXED_PROGRAMS = {40: "violin", 41: "viola", 42: "cello", 43: "bass"}
STRING_PROGRAMS = {44, 45, 48, 49, 50, 51, 110}
PRESET_INSTRUMENT = {"violin_g": "violin", "violin_d": "violin", "violin_a": "violin", "violin_e": "violin",
                     "viola_c": "viola", "cello_c": "cello", "cello_a": "cello", "default": "cello",
                     "bass_e": "bass"}


@dataclass
class Score:
    """A MIDI file on the sample grid: ``events`` = [(sample, seconds, track, mido.Message)]
    sorted by sample (then track and file order), channel messages only."""

    path: str
    fs: int
    type: int
    ticks_per_beat: int
    tempo_map: list                 # [(tick, microseconds at that tick, tempo us/beat)]
    events: list
    end_sample: int                 # the last event's sample (any event, end-of-track included)

    @property
    def last_note_sample(self) -> int:
        """The sample of the last note-on or note-off (0 without notes)."""
        return max((e[0] for e in self.events if e[3].type in ("note_on", "note_off")), default=0)


def _tempo_map(tempos: list, tpb: int) -> list:
    segs = [(0, Fraction(0), 500000)]
    for tick, _, tempo in sorted(tempos, key=lambda e: (e[0], e[1])):
        t0, us0, tp0 = segs[-1]
        us = us0 + Fraction((tick - t0) * tp0, tpb)
        if tick == t0:
            segs[-1] = (tick, us0, tempo)
        else:
            segs.append((tick, us, tempo))
    return segs


def tick_to_us(tick: int, segs: list, tpb: int) -> Fraction:
    """Exact time in microseconds of an absolute tick on the tempo map."""
    lo, hi = 0, len(segs) - 1
    while lo < hi:                              # last segment starting at or before tick
        mid = (lo + hi + 1) // 2
        if segs[mid][0] <= tick:
            lo = mid
        else:
            hi = mid - 1
    t0, us0, tp = segs[lo]
    return us0 + Fraction((tick - t0) * tp, tpb)


def held_to_the_end(info) -> bool:
    """Whether a note of the plan's channels (plan_instruments' info) has no note-off."""
    return any(d.get("unterminated") for d in info.values())


def sounding_end(score, info) -> int:
    """The sample up to which the performance must sound at least: the file's end when a
    note is held to it (held_to_the_end), else the last note event."""
    return score.end_sample if held_to_the_end(info) else score.last_note_sample


def read_midi(path, fs: int = DEFAULT_FS) -> Score:
    """Read a Standard MIDI File onto the sample grid at ``fs`` (module docstring)."""
    import mido
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{p}: MIDI file not found")
    try:
        mf = mido.MidiFile(str(p))
    except (OSError, EOFError, ValueError, KeyError, IndexError, TypeError, mido.KeySignatureError) as e:
        why = str(e) or type(e).__name__
        if isinstance(e, EOFError):
            why = "the file ends inside a chunk (truncated)"
        raise InputFileError(f"{p}: not a readable MIDI file: {' '.join(why.split())}") from None
    tpb = mf.ticks_per_beat
    if tpb <= 0:
        raise InputFileError(f"{p}: SMPTE time division (frames per second) is not supported; "
                             "export with ticks per quarter note (PPQ)")
    if mf.type == 2:
        raise InputFileError(f"{p}: MIDI file type 2 (independent sequences) is not supported; "
                             "types 0 and 1 are")
    tempos, raw = [], []
    end_tick = 0
    for ti, tr in enumerate(mf.tracks):
        tick = 0
        for k, msg in enumerate(tr):
            tick += int(msg.time)
            if msg.is_meta and msg.type == "set_tempo":
                tempos.append((tick, (ti, k), int(msg.tempo)))
            elif not msg.is_meta and hasattr(msg, "channel"):
                raw.append((tick, ti, k, msg))
        end_tick = max(end_tick, tick)
    segs = _tempo_map(tempos, tpb)
    events = []
    for tick, ti, k, msg in sorted(raw, key=lambda e: (e[0], e[1], e[2])):
        us = tick_to_us(tick, segs, tpb)
        events.append((round(us * fs / 1_000_000), float(us) / 1e6, ti, msg))
    end = round(tick_to_us(end_tick, segs, tpb) * fs / 1_000_000)
    return Score(path=str(p), fs=fs, type=mf.type, ticks_per_beat=tpb, tempo_map=segs,
                 events=events, end_sample=max(end, events[-1][0] if events else 0))


def instrument_for_program(program: int, low_key: int | None, preset: str | None = None) -> str | None:
    """The instrument of a GM program (0-127) given the channel's lowest key (module docstring)."""
    if program in FIXED_PROGRAMS:
        return FIXED_PROGRAMS[program]
    if preset is not None and program not in STRING_PROGRAMS:
        return preset_instrument(preset)
    if low_key is None:
        return "violin"
    for ins in ("violin", "viola", "cello"):
        if low_key >= _open_keys(ins)[0]:
            return ins
    return "bass"


def preset_instrument(name: str) -> str:
    if name in INSTRUMENTS:
        return name
    if name in PRESET_INSTRUMENT:
        return PRESET_INSTRUMENT[name]
    raise ParameterError(f"preset = {name!r} is not an instrument preset; valid: "
                         f"{', '.join(list(INSTRUMENTS) + sorted(PRESET_INSTRUMENT))}")


def _open_keys(ins: str) -> list:
    return [int(round(key_of(load_preset(pre).f0_hz * 2 ** (off / 12)))) for _, pre, off in INSTRUMENTS[ins]]


def plan_instruments(score: Score, preset: str | None = None) -> tuple[dict, dict, list]:
    """-> (channel -> instrument, channel -> scan info, notices)."""
    if preset is not None:
        preset_instrument(preset)
    info, notices = {}, []
    for _, _, _, msg in score.events:
        ch = msg.channel
        d = info.setdefault(ch, {"program": None, "keys": [], "bend": False, "bend_range": 2.0,
                                 "position": False, "vibrato": False, "rpn": [127, 127]})
        if msg.type == "program_change":
            if d["program"] is None and not d["keys"]:
                d["program"] = msg.program
            elif d["program"] is not None and msg.program != d["program"]:
                notices.append(f"channel {ch + 1}: program change to {msg.program} ignored "
                               f"(one instrument per channel)")
        elif msg.type == "note_on" and msg.velocity > 0:
            d["keys"].append(msg.note)
            d.setdefault("on", set()).add(msg.note)
        elif msg.type in ("note_on", "note_off"):
            d.setdefault("on", set()).discard(msg.note)
        elif msg.type == "pitchwheel":
            d["bend"] = True
        elif msg.type == "control_change":
            if msg.control in (101, 100):
                d["rpn"][0 if msg.control == 101 else 1] = msg.value
            elif msg.control == 6 and d["rpn"] == [0, 0]:
                d["bend_range"] = max(d["bend_range"], msg.value + 1.0)
            elif msg.control == 4:
                d["position"] = True
            elif msg.control == 1:
                d["vibrato"] = True
    plan = {}
    for d in info.values():
        d["unterminated"] = bool(d.pop("on", None))
    for ch, d in sorted(info.items()):
        if ch == 9 or not d["keys"]:
            continue
        prog = d["program"] if d["program"] is not None else 0
        ins = instrument_for_program(prog, min(d["keys"]), preset)
        plan[ch] = ins
        if prog == 45:
            notices.append(f"channel {ch + 1}: pizzicato (program 45) is played bowed")
        elif prog not in FIXED_PROGRAMS and prog not in STRING_PROGRAMS:
            notices.append(f"channel {ch + 1}: program {prog} is not a string program; played on the "
                           f"{ins}" + (" (--preset)" if preset is not None else " (fits its range)"))
    return plan, info, notices


def performance_oversampling(plan: dict, info: dict, fs: int, bandlimit: bool = True) -> int:
    """One factor for the whole performance: what the shortest delay line of any string needs
    (audio.needed_oversampling), and without ``bandlimit`` (the engine's band-limited bridge
    forces) at least audio.antialias_oversampling's rule from the highest note (2, fs os >= 200 f_hi)."""
    from .audio import ALIAS_RATIO, DEFAULT_OVERSAMPLE, MAX_OVERSAMPLE, needed_oversampling
    from .stream import POSITION_RANGE, VIBRATO_DEPTH_MAX
    os_f = 1 if bandlimit else DEFAULT_OVERSAMPLE
    for ch, ins in plan.items():
        d = info[ch]
        bend = d["bend_range"] if d["bend"] else 0.0
        vib = VIBRATO_DEPTH_MAX if d["vibrato"] else 0.0
        kmax = max(d["keys"])
        while kmax < _open_keys(ins)[0]:
            kmax += 12
        f_hi = 440.0 * 2.0 ** ((kmax + bend + vib / 100.0 - 69) / 12.0)
        if not bandlimit:
            os_f = max(os_f, math.ceil(ALIAS_RATIO * f_hi / fs - 1e-9))
        opens = _open_keys(ins)
        for i, (_, pre_name, off) in enumerate(INSTRUMENTS[ins]):
            pre = load_preset(pre_name)
            reach = TOP_REACH if i == len(opens) - 1 else REACH
            top = min(max(kmax, opens[i]), opens[i] + reach)
            xi = pre.params["xi"]
            pos = (min(xi, POSITION_RANGE[0]), max(xi, POSITION_RANGE[1])) if d["position"] else (xi, xi)
            bounds = {"position": pos, "pitch": (0.0, top + bend - key_of(pre.f0_hz)),
                      "vibrato_depth": (0.0, vib)}
            os_f = max(os_f, needed_oversampling(pre, bounds, fs, "exact"))
    return min(os_f, MAX_OVERSAMPLE)


# ---------------------------------------------------------------------------
# the per-note analysis
# ---------------------------------------------------------------------------
def _runs(good: np.ndarray) -> list:
    runs, start = [], None
    for i, g in enumerate(list(good) + [False]):
        if g and start is None:
            start = i
        elif not g and start is not None:
            runs.append((start, i))          # intervals start .. i-1
            start = None
    return runs


def analyse_note(slips: np.ndarray, onset: float, end: float, f_nominal: float,
                 bow_changes=(), bend_changes=()) -> dict:
    """Regime, frequency, cents, attack of one bowed note (module docstring); times in s.

    ``f_nominal`` is the nominal frequency at the onset; ``bend_changes`` = [(t, semitones
    relative to the onset)] moves it (each interval is compared with the nominal period
    at its start); ``bow_changes`` = [(t, force, speed)].
    """
    s = np.sort(np.asarray(slips, float))
    s = s[(s >= onset) & (s <= end)]
    out = {"releases": int(s.size), "f_measured_hz": None, "cents": None, "regime": "no_stick",
           "attack_s": None, "helmholtz_from_s": None, "helmholtz_to_s": None,
           "helmholtz_force_start": None, "helmholtz_force_end": None}
    if s.size < 4:
        return out
    iv = np.diff(s)
    fn = np.full(iv.size, float(f_nominal))
    if bend_changes:
        tb = np.array([b[0] for b in bend_changes])
        sb = np.array([b[1] for b in bend_changes])
        fn = fn * 2.0 ** (sb[np.maximum(0, np.searchsorted(tb, s[:-1], side="right") - 1)] / 12.0)
    r = iv * fn                                       # intervals in nominal periods
    near = r[np.abs(r - 1.0) < 0.1]
    runs = []
    if near.size:
        Pref = float(np.median(near))
        runs = [q for q in _runs(np.abs(r / Pref - 1.0) < 0.03) if q[1] - q[0] >= 5]
    second = s[1:] > onset + 0.5 * (end - onset)
    n2 = max(1, int(np.count_nonzero(second)))
    if runs:
        a, b = max(runs, key=lambda q: q[1] - q[0])
        period = (s[b] - s[a]) / (b - a)
        in2 = int(np.count_nonzero(second[a:b]))
        out["f_measured_hz"] = 1.0 / period
        out["cents"] = 1200.0 * math.log2(float(np.sum(r[a:b])) / (b - a))
        out["attack_s"] = float(s[runs[0][0]] - onset)
        out["helmholtz_from_s"] = float(s[runs[0][0]])
        out["helmholtz_to_s"] = float(s[runs[-1][1]])
        if bow_changes:
            ts = np.array([c[0] for c in bow_changes])
            fs_ = [c[1] for c in bow_changes]
            for key, t in (("helmholtz_force_start", out["helmholtz_from_s"]),
                           ("helmholtz_force_end", out["helmholtz_to_s"])):
                out[key] = float(fs_[max(0, int(np.searchsorted(ts, t, side="right")) - 1)])
        if in2 >= 0.5 * n2:
            out["regime"] = "helmholtz"
            return out
    iv2 = r[second] if np.count_nonzero(second) >= 4 else r[-4:]
    k = int(round(1.0 / float(np.median(iv2))))
    if k >= 2 and iv2.size >= 2 * k:
        sums = np.convolve(iv2, np.ones(k), mode="valid")
        if np.std(sums) / np.mean(sums) < 0.03:
            out["regime"] = "multi_slip"
            if out["f_measured_hz"] is None:
                out["f_measured_hz"] = float(np.mean(fn)) / float(np.mean(sums))
                out["cents"] = 1200.0 * math.log2(float(np.mean(sums)))
            return out
    out["regime"] = "raucous"
    return out


def note_report(rec, fs_int: int, end_pos: int) -> dict:
    """One record of the report (seconds, physical units) from a performer's NoteRecord."""
    s = rec.string
    on = rec.onset / fs_int
    bow_end = (rec.bow_end if rec.bow_end is not None else end_pos) / fs_int
    rel = rec.release / fs_int if rec.release is not None else None
    f_nom = 440.0 * 2.0 ** ((rec.played_key + rec.bend - 69) / 12.0)
    changes = [(p / fs_int, f, v) for p, f, v in rec.bow_changes]
    bends = [(p / fs_int, b - rec.bend) for p, b in rec.bend_changes]
    a = analyse_note(np.asarray(rec.slips) / fs_int, on, bow_end, f_nom, changes, bends)
    forces = [c[1] for c in changes] or [rec.force]
    speeds = [c[2] for c in changes] or [rec.speed]
    return {"channel": rec.channel + 1, "key": rec.key, "played_key": rec.played_key,
            "velocity": rec.velocity, "onset_s": on, "release_s": rel, "bow_end_s": bow_end,
            "instrument": s.instrument, "string": s.name, "slurred": rec.slurred,
            "direction": "down" if rec.direction > 0 else "up",
            "f_nominal_hz": f_nom, **a,
            "bow_force_N": forces[0], "bow_force_min_N": min(forces), "bow_force_max_N": max(forces),
            "bow_velocity_m_s": speeds[0], "bow_velocity_min_m_s": min(speeds),
            "bow_velocity_max_m_s": max(speeds)}


# ---------------------------------------------------------------------------
# render_midi
# ---------------------------------------------------------------------------
@dataclass
class MidiRendered:
    """``samples`` (n, 2) float64 (or (n,) with mono) at ``fs``, normalised; ``notes`` the
    per-note report; ``info`` what the sidecar records; ``notices`` one line each."""

    samples: np.ndarray | None
    fs: int
    info: dict
    notes: list
    notices: list


def render_midi(path, *, out=None, preset: str | None = None, cmap=None, fs: int = DEFAULT_FS,
                tail: float = DEFAULT_TAIL_S, mono: bool = False, report=None,
                normalize: float = -1.0, subtype: str = "PCM_24", overwrite: bool = False,
                seed: int = 0, block: int = BLOCK,
                progress: Callable[[float], None] | None = None,
                keep_samples: bool = True, fit_table: bool = False, bandlimit: bool = True) -> MidiRendered:
    """Render a MIDI file as a bowed-string performance (see the module docstring).

    Parameters
    ----------
    path : MIDI file (types 0 and 1).
    out : path, optional
        Also write a WAV there (atomic, with the sidecar ``<out>.wav.json``
        holding the info and the per-note report).
    preset : str, optional
        Instrument (or instrument preset name) for the melodic programs that are not strings.
    cmap : controller map name (``default``, ``stk``), mapping or TOML file.
    fs : output sample rate.  tail : longest ring after the last event, s.
    mono : fold the stereo mix to one channel.  report : path of a JSON report.
    normalize : sample peak in dBFS.  subtype, overwrite, seed : WAV options.
    block : stream block length (the output does not depend on it).
    keep_samples : False (with ``out``): the performance streams to a temporary file
        beside ``out`` instead of memory (any length in constant memory); ``samples``
        is then None.
    fit_table : the strings' loss filters from fit tables within a refit budget, as the
        live :class:`~bowsynth.stream.MidiStream` does by default (bounded block times;
        :class:`bowsynth.stream.Performer`); False (the default: an offline render has no
        deadline) refits at once, bit-identical to the one-voice-per-string path.
    bandlimit : the strings' bridge forces band-limited in the engine (no oversampling
        for anti-aliasing; :class:`~bowsynth.stream.MidiStream`); False: their point values,
        oversampled as :func:`performance_oversampling` says and decimated.

    Returns
    -------
    MidiRendered
    """
    from . import __version__
    from .stream import MidiStream, load_map
    t_start = time.perf_counter()
    fs = integer(fs, "fs", 8000, 384000, what="sample rate in Hz")
    tail = number(tail, "tail", 0.0, 60.0, what="seconds")
    normalize = number(normalize, "normalize", -120.0, 0.0, what="sample peak in dBFS")
    block = integer(block, "block", 1, 1 << 20, what="samples")
    choice(subtype, "subtype", SUBTYPES)
    if out is not None:
        integer(seed, "seed", 0, MAX_SEED, what="dither seed")
        check_target(out, overwrite)
    if report is not None:
        check_json_target(report, overwrite)
    cm = load_map(cmap)
    score = read_midi(path, fs)
    plan, info, notices = plan_instruments(score, preset)
    os_f = performance_oversampling(plan, info, fs, bandlimit)
    stream = MidiStream(fs, oversample=os_f, plan=plan, cmap=cm, notices=notices, fit_table=fit_table,
                        bandlimit=bandlimit)
    import mido
    unterminated = held_to_the_end(info)
    if unterminated:
        notices.append("notes without a note-off are released at the end of the file")
    lat = stream.latency
    ev = score.events
    last = score.end_sample
    cap = last + int(round(tail * fs))
    # after the last note event only controllers, programs and the like remain: once every
    # string is at rest they can make no sound, and the render ends there
    notes_end = score.last_note_sample
    must = sounding_end(score, info)
    limit = wav_max_frames(1 if mono else 2, subtype) - lat
    if must >= limit:
        raise InputFileError(f"{score.path}: the performance lasts at least {must / fs:.6g} s "
                             f"({'a note is held to the end of the file' if unterminated else 'its last note'}); "
                             f"a {'mono' if mono else 'stereo'} {subtype} WAV at {fs} Hz holds at most "
                             f"{limit / fs:.6g} s")
    spool = Spool(out, 1 if mono else 2) if (out is not None and not keep_samples) else None
    with spool if spool is not None else contextlib.nullcontext():
        perf = stream.performer
        pieces, i, pos = [], 0, 0
        while True:
            n = block
            if pos <= last < pos + n:   # the file's end releases what is still held (and the pedal)
                for ch in sorted(plan):
                    for c in (64, 123):
                        stream.push(last, mido.Message("control_change", channel=ch, control=c, value=0),
                                    last=True)
            msgs = []
            while i < len(ev) and ev[i][0] < pos + n:
                msgs.append((ev[i][0] - pos, ev[i][3]))
                i += 1
            y = stream.process(n, msgs)
            if not np.all(np.isfinite(y)):
                raise InstabilityError(f"{score.path}: the rendered signal is not finite")
            if mono:
                y = 0.5 * (y[:, 0] + y[:, 1])
            if spool is None:
                pieces.append(y)
            else:
                spool.write(y.T if y.ndim == 2 else y)
            pos += n
            if progress is not None:
                progress(min(1.0, pos / max(1, last + lat)))
            if i >= len(ev) and pos >= last + 1:
                q = perf.quiet_since()
                end = cap if q is None else min(cap, max(last + 1, -(-q // os_f)))
                if pos >= end + lat:
                    break
            elif pos >= notes_end + 1 and not unterminated:
                q = perf.quiet_since()
                if q is not None:
                    end = max(notes_end + 1, -(-q // os_f))
                    if pos >= end + lat and last - end > SILENT_END_S * fs:
                        notices.append(f"{len(ev) - i} events after the last note, up to "
                                       f"{last / fs:.6g} s, make no sound: the render ends at "
                                       f"{end / fs:.6g} s")
                        break
            if pos + block >= limit + lat:
                raise InputFileError(f"{score.path}: the performance (a note still sounding at "
                                     f"{pos / fs:.6g} s) is longer than a {subtype} WAV can hold")
        if spool is None:
            y = np.concatenate(pieces)[lat:lat + end]
            peak_raw = float(np.max(np.abs(y))) if y.size else 0.0
        else:
            y = None
            peak_raw = spool.peak_of(end, lat)
        g_db = output_gain(peak_raw, normalize)
        if spool is None:
            y = apply_gain(y, g_db)
        else:
            spool.gain_db = g_db
        peak_out = float(apply_gain(np.array([peak_raw]), g_db)[0])
        fs_int = fs * os_f
        perf.collect_slips()
        notes = [note_report(r, fs_int, end * os_f) for r in perf.notes]
        elapsed = time.perf_counter() - t_start
        meta = {
            "bowsynth_version": __version__, "midi_file": score.path, "midi_type": score.type,
            "ticks_per_beat": score.ticks_per_beat,
            "tempo_map": [[t, float(us) / 1e6, tp] for t, us, tp in score.tempo_map],
            "instruments": {str(ch + 1): ins for ch, ins in plan.items()},
            "controller_map": cm, "fs": fs, "oversample": os_f, "fs_internal": fs_int,
            "bandlimited": bool(bandlimit),
            "duration_s": end / fs, "samples": int(end), "channels": 1 if mono else 2,
            "last_event_s": last / fs, "tail_cap_s": tail, "latency_removed_samples": lat,
            "gain_db": g_db, "normalize_dbfs": normalize, "peak_raw_N": peak_raw,
            "peak_dbfs": db(peak_out) if end else -math.inf,
            "render_seconds": elapsed, "notices": list(notices), "notes": notes,
        }
        extra = () if report is None else ((report, {"midi_file": score.path, "fs": fs, "notes": notes}),)
        if out is not None:                  # the WAV, its sidecar and the report appear together
            meta = write_wav(out, y if spool is None else spool, fs, subtype=subtype, overwrite=overwrite,
                             seed=seed, info=meta, extra=extra, frames=end, start=0 if spool is None else lat)
        elif extra:
            atomic_outputs([report], [json_writer(extra[0][1])], overwrite=overwrite)
        return MidiRendered(samples=y, fs=fs, info=meta, notes=notes, notices=list(notices))


def default_output(path) -> Path:
    """``song.mid`` -> ``song.wav`` next to it."""
    p = Path(path)
    return p.with_suffix(".wav")


__all__ = ["MidiRendered", "Score", "analyse_note", "default_output", "instrument_for_program",
           "performance_oversampling", "plan_instruments", "read_midi", "render_midi", "tick_to_us"]


# ---------------------------------------------------------------------------
# the command line (registered by bowsynth.cli)
# ---------------------------------------------------------------------------
def add_subparser(sub):
    """Register ``bowsynth midi`` on the CLI's subparsers."""
    m = sub.add_parser("midi", help="render a MIDI file as a bowed-string performance", allow_abbrev=False,
                       description="Render a Standard MIDI File (types 0, 1) as a bowed-string performance: "
                       "a stereo WAV, its sidecar JSON (<out>.wav.json, with the per-note report: "
                       "frequency, cents, regime, attack) and optionally a separate report.")
    m.add_argument("file", metavar="FILE.mid")
    m.add_argument("--out", metavar="FILE.wav", help="output (default: FILE.wav next to the input)")
    m.add_argument("--preset", help="instrument (violin, viola, cello, bass, or an instrument preset) "
                   "for melodic programs that are not strings")
    m.add_argument("--map", dest="cmap", metavar="MAP.toml",
                   help="controller map: default, stk, or a TOML file with a [map] table")
    m.add_argument("--fs", type=int, default=DEFAULT_FS, metavar="HZ", help="sample rate (default: %(default)s)")
    m.add_argument("--tail", type=float, default=DEFAULT_TAIL_S, metavar="S",
                   help="longest ring after the last event (default: %(default)s; ends earlier at -90 dB)")
    m.add_argument("--mono", action="store_true", help="fold the stereo mix to mono")
    m.add_argument("--report", metavar="FILE.json", help="also write the per-note report there")
    m.add_argument("--subtype", choices=SUBTYPES, default=DEFAULT_SUBTYPE,
                   help="WAV sample format (default: %(default)s)")
    m.add_argument("-f", "--force", "--overwrite", dest="overwrite", action="store_true",
                   help="overwrite existing output files")
    m.add_argument("-q", "--quiet", action="store_true", help="no notices or summary line")
    m.set_defaults(func=cmd_midi)
    return m


def cmd_midi(args) -> int:
    from .cli import _Progress
    out = args.out if args.out is not None else str(default_output(args.file))
    if not Path(args.file).is_file():
        raise InputFileError(f"{args.file}: MIDI file not found")
    check_target(out, args.overwrite)
    bar = _Progress()                    # (it also acts on a Ctrl-C swallowed while a kernel compiled)
    try:
        r = render_midi(args.file, out=out, preset=args.preset, cmap=args.cmap, fs=args.fs,
                        tail=args.tail, mono=args.mono, report=args.report, subtype=args.subtype,
                        overwrite=args.overwrite, progress=bar, keep_samples=False)
    finally:
        bar.done()
    i = r.info
    if not args.quiet:
        for line in r.notices:
            print(f"bowsynth: notice: {line}", file=sys.stderr)
    if i.get("clipped_samples"):
        print(f"bowsynth: warning: {i['clipped_samples']} samples clipped at full scale", file=sys.stderr)
    if not args.quiet:
        regimes = {}
        for n in r.notes:
            regimes[n["regime"]] = regimes.get(n["regime"], 0) + 1
        speed = i["duration_s"] / i["render_seconds"] if i["render_seconds"] > 0 else math.inf
        print(f"wrote {out} ({i['duration_s']:.3g} s, {i['fs']} Hz, {i['channels']} ch, {args.subtype}, "
              f"exact x{i['oversample']}, {len(r.notes)} notes "
              f"({', '.join(f'{v} {k}' for k, v in sorted(regimes.items()))}), gain {i['gain_db']:+.2f} dB, "
              f"peak {i['peak_dbfs']:+.2f} dBFS, rendered at {speed:.3g}x real time)")
    return 0
