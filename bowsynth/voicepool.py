"""The voice pool of a MIDI performance: instruments, their strings, one exact voice per string.

An instrument is four strings (:data:`INSTRUMENTS`), each a
:class:`StringVoice`: one :class:`bowsynth.engine.Voice` that lives for the
whole performance, so a string that still rings is re-bowed from its current
state (that is where attack transients and hysteresis live).  The pool
allocates notes to strings (:meth:`InstrumentPool.choose`), steals a string
when none is free, and lifts the bow.

Open strings.  The bundled instrument presets give some strings directly
(violin G D A E, viola C, cello C and A, bass E); every other open string is
the instrument's nearest preset string stopped by the interval, i.e. the
preset played with the ``pitch`` control at that many semitones (a shorter
vibrating length, same tension, wave speed, bow and friction): viola G3, D4, A4
= viola C + 7, 14, 21; cello G2 = cello C + 7, D3 = cello A - 7; bass A1, D2,
G2 = bass E + 5, 10, 15.  A stopped note shortens its string further (the
``dt`` row, 2 f0 2^(cents/1200) / fs_internal); the bow position is kept as the
fraction xi of the vibrating length.

String choice (:meth:`InstrumentPool.choose`): a string holds a note when
open <= key <= open + :data:`REACH` semitones (the top string up to
:data:`TOP_REACH`).  The note goes to the highest string that holds it and is
free (carries no held note); if it is taken, to the next lower free string
that holds it (double stops go to neighbouring strings); if every string that
holds it is taken, the highest one is stolen (its note ends there and then).
A slurred note stays on the string of the note it continues when that string
holds it within :data:`SLUR_REACH` semitones (one hand position).

All strings of a performance live in one :class:`bowsynth.engine.VoiceBank`
(one kernel call per block for every sounding string, a common ring length)
and their per-string block state in one :class:`StringArrays`; the block
loop (:class:`bowsynth.stream.Performer`) touches no string in Python.
Controls are written per sample by a numba kernel (:func:`_fill_rows_bank`):
every change is a linear ramp of a given number of samples that starts at the
event's exact sample and ends exactly on its target (so constant stretches
stay bit-exact and the engine recomputes nothing there); the vibrato phase is
accumulated sample by sample in the same loop, so cutting a performance into
other blocks changes no bit.  The mix into the buses (:func:`_mix_bank`) and
the slip times of the report (:func:`_slips_bank`) are numba loops too.

Loss filters: each string's fit table (VoiceBank) is pre-fitted at every
semitone it plays at its preset's bow position; other pitches (bends,
vibrato, slides) and positions are fitted within the bank's refit budget
(:data:`REFITS` per :data:`WINDOW_S`), ``fit_table=False`` refits at once
as a lone voice does.
"""
from __future__ import annotations

import functools
import math

import numba as nb
import numpy as np

from . import _kernels as K
from .engine import line_sizes
from .instruments import INSTRUMENTS, MIN_SEMIS, REACH, SLUR_REACH, TOP_REACH, key_of
from .presets import load_preset


# ramped controls of a string
R_V0, R_MU, R_XI, R_SEMI, R_VDEPTH, R_VRATE, R_GL, R_GR, N_RAMP = range(9)
# ramp state columns: start value, target, step, length, current value
_S0, _TG, _K, _N, _CUR = range(5)
# cell statistics of a string's output (the idle check): max, min, largest gain
CELL_HI, CELL_LO, CELL_GAIN = range(3)
#: refit budget of a performance's bank: REFITS fresh loss fits per WINDOW_S of sound
WINDOW_S = 256 / 96000
REFITS = 1


@nb.njit(cache=True, _nrt=False)
def _fill_rows(ramp, ev_pos, ev_ctl, ev_tgt, ev_len, e0, e1, i0, n, f0_dt, inv_fs, phase, rows, gains):
    """Engine rows (v0, mu, xi, dt) and the two output gains for samples i0 .. n - 1.

    Event e (e0 <= e < e1) sets control ev_ctl[e] to ramp linearly from its current
    value to ev_tgt[e] over ev_len[e] samples, starting at sample ev_pos[e] (events
    in sample order); ev_len = 0 jumps.  dt = f0_dt 2^((100 semi + depth sin(2 pi
    phase)) / 1200); the vibrato phase (cycles) advances by rate / fs per sample.
    """
    e = e0
    last_cents = math.nan           # the power is evaluated only when the pitch moved
    dt = 0.0
    for i in range(i0, n):
        while e < e1 and ev_pos[e] <= i:
            c = ev_ctl[e]
            ramp[c, _S0] = ramp[c, _CUR]
            ramp[c, _TG] = ev_tgt[e]
            ramp[c, _K] = 0.0
            ramp[c, _N] = ev_len[e]
            if ev_len[e] <= 0:
                ramp[c, _CUR] = ev_tgt[e]
            e += 1
        for c in range(ramp.shape[0]):
            if ramp[c, _K] < ramp[c, _N]:
                ramp[c, _K] += 1.0
                if ramp[c, _K] >= ramp[c, _N]:
                    ramp[c, _CUR] = ramp[c, _TG]
                else:
                    ramp[c, _CUR] = ramp[c, _S0] + (ramp[c, _TG] - ramp[c, _S0]) * (ramp[c, _K] / ramp[c, _N])
        rows[K.C_V0, i] = ramp[R_V0, _CUR]
        rows[K.C_MU, i] = ramp[R_MU, _CUR]
        rows[K.C_XI, i] = ramp[R_XI, _CUR]
        cents = 100.0 * ramp[R_SEMI, _CUR]
        depth = ramp[R_VDEPTH, _CUR]
        if depth != 0.0:
            cents += depth * math.sin(2.0 * math.pi * phase[0])
        if cents != last_cents:
            last_cents = cents
            dt = f0_dt * 2.0 ** (cents / 1200.0)
        rows[K.C_DT, i] = dt
        phase[0] += ramp[R_VRATE, _CUR] * inv_fs
        if phase[0] >= 1.0:
            phase[0] -= 1.0
        gains[0, i] = ramp[R_GL, _CUR]
        gains[1, i] = ramp[R_GR, _CUR]


@nb.njit(cache=True, _nrt=False)
def _fill_rows_bank(ramp, ev_first, ev_pos, ev_ctl, ev_tgt, ev_len, n, f0_dt, inv_fs, phase, base,
                    active, begin, rows, gains):
    """_fill_rows for every active string of a bank: string v from sample begin[v], its
    events ev_first[v] .. ev_first[v + 1] - 1; the rows beta, ratio, vc hold base[v]."""
    for v in range(rows.shape[0]):
        if not active[v]:
            continue
        for k in (K.C_BETA, K.C_RATIO, K.C_VC):     # _fill_rows writes v0, mu, xi and dt
            for i in range(begin[v], n):
                rows[v, k, i] = base[v, k]
        _fill_rows(ramp[v], ev_pos, ev_ctl, ev_tgt, ev_len, ev_first[v], ev_first[v + 1], begin[v], n,
                   f0_dt[v], inv_fs, phase[v:v + 1], rows[v], gains[v])


@nb.njit(cache=True, _nrt=False)
def _mix_bank(sig, scale, gains, bus, order, active, begin, cell, out, a):
    """Add every active string's bridge force (sig[v, 2] * scale[v], from begin[v]) times
    its two gains to the buses bus[v], bus[v] + 1 of out (columns from a), strings in
    ``order``; cell[v] keeps the output's max, min and the largest gain (the idle check)."""
    for k in range(order.size):
        v = order[k]
        if not active[v]:
            continue
        b = bus[v]
        for i in range(begin[v], sig.shape[2]):
            x = sig[v, 2, i] * scale[v]
            cell[v, CELL_HI] = max(cell[v, CELL_HI], x)
            cell[v, CELL_LO] = min(cell[v, CELL_LO], x)
            cell[v, CELL_GAIN] = max(cell[v, CELL_GAIN], max(gains[v, 0, i], gains[v, 1, i]))
            out[b, a + i] += x * gains[v, 0, i]
            out[b + 1, a + i] += x * gains[v, 1, i]


@nb.njit(cache=True, _nrt=False)
def _slips_bank(ev_t, ev_k, ne, rows, t_a, begin, note, active, p0, out_note, out_pos):
    """The slip events of the block as (note, internal sample position) pairs: string v's
    events of kind EV_SLIP (its note note[v] >= 0), each placed on the sample grid of
    its time t (the sample j whose step starts at or before t, the steps starting at
    t_a[v] + the running sum of its dt row from begin[v]).  Returns the pair count."""
    k = 0
    n = rows.shape[2]
    for v in range(ev_t.shape[0]):
        if not active[v] or note[v] < 0:
            continue
        j = 0
        acc = 0.0                   # running sum of the dt row up to step j
        acc_prev = 0.0              # ... up to step j - 1
        m = n - begin[v]
        for e in range(max(ne[v], 0)):
            if ev_k[v, e] != K.EV_SLIP:
                continue
            t = ev_t[v, e]
            while j < m and t_a[v] + (acc + rows[v, K.C_DT, begin[v] + j]) <= t:
                acc_prev = acc
                acc += rows[v, K.C_DT, begin[v] + j]
                j += 1
            jj = j
            st = t_a[v] + acc
            if jj > m - 1:                 # past the last step's start: the last sample
                jj = m - 1
                st = t_a[v] + acc_prev
            out_note[k] = note[v]
            out_pos[k] = p0 + begin[v] + jj + (t - st) / rows[v, K.C_DT, begin[v] + jj]
            k += 1
    return k


class StringArrays:
    """The block state of every string of a performance, one row per bank voice."""

    def __init__(self):
        self.n = 0
        self.ramp = np.zeros((0, N_RAMP, 5))
        self.phase = np.zeros(0)
        self.cell = np.zeros((0, 3))
        self.peak = np.zeros(0)
        self.active = np.zeros(0, dtype=np.bool_)
        self.begin = np.zeros(0, dtype=np.int64)
        self.note = np.zeros(0, dtype=np.int64)
        self.f0_dt = np.zeros(0)
        self.scale = np.zeros(0)
        self.bus = np.zeros(0, dtype=np.int64)
        self.base = np.zeros((0, K.N_CTRL))
        self.strings: list = []
        self.dirty: list = []       # strings with control events for the next block
        self.records: list = []     # note records by serial (StringArrays.note)

    def add(self, s, bus: int) -> int:
        """Register string s (its bus pair's first row); returns its row."""
        i = self.n
        self.n += 1
        for k, fill in (("ramp", 0.0), ("phase", 0.0), ("cell", 0.0), ("peak", 0.0), ("active", False),
                        ("begin", 0), ("note", -1), ("f0_dt", 0.0), ("scale", 0.0), ("bus", 0), ("base", 0.0)):
            a = getattr(self, k)
            setattr(self, k, np.concatenate([a, np.full((1,) + a.shape[1:], fill, dtype=a.dtype)]))
        self.cell[i] = (-np.inf, np.inf, 0.0)
        self.f0_dt[i] = 2.0 * s.f0_hz / s.fs
        self.scale[i] = s.pre.T0
        self.bus[i] = bus
        self.strings.append(s)
        return i


@functools.lru_cache(maxsize=None)
def performance_ring(fs_internal: float) -> int:
    """Ring length of a performance's bank: enough for every string of every instrument
    (so that a bank grown by an instrument keeps its voices' states as they are)."""
    ring = 0
    for strings in INSTRUMENTS.values():
        for _, preset, offset in strings:
            pre = load_preset(preset)
            f_lo = pre.f0_hz * 2.0 ** ((offset + MIN_SEMIS) / 12.0)
            longest = fs_internal / f_lo + 8.0
            ring = max(ring, line_sizes(longest)[1])
    return ring


class StringVoice:
    """One string of an instrument: a voice of the performance's bank, its control ramps,
    its note.

    ``open_key`` is the open string's MIDI key; ``f0_hz`` its frequency.  The
    voice is created once (:meth:`attach`); :meth:`silence` puts it back to rest
    (the state of a new voice, its fit table kept) when it has decayed, so that
    skipping idle strings is exact.  Its block state (ramps, vibrato phase, the
    idle check's cell statistics, whether it sounds, where in the block it
    starts) is row ``row`` of the performance's :class:`StringArrays`.
    """

    def __init__(self, instrument: str, index: int, name: str, preset: str, offset: int,
                 fs_internal: float, *, smooth: int, arrays: StringArrays, bus: int):
        self.pre = load_preset(preset)
        self.instrument, self.index, self.name = instrument, index, name
        self.f0_hz = self.pre.f0_hz * 2.0 ** (offset / 12.0)
        self.open_key = int(round(key_of(self.f0_hz)))
        self.fs = float(fs_internal)
        p = self.pre.engine_params("exact")
        self.params = p
        f_lo = self.f0_hz * 2.0 ** (MIN_SEMIS / 12.0)
        self.dt = 2.0 * self.f0_hz / self.fs
        self.max_delay = self.fs / f_lo + 8.0
        self.arr = arrays
        self.row = arrays.add(self, bus)
        self.voice = None
        self.smooth = smooth
        self.events: list = []     # (pos, ctl, target, length) for the current block
        self._note = None          # the NoteRecord the string carries (held or ringing)
        self.held = False          # the note's key is held (or sustained)

    def fit_keys(self, reach: int) -> np.ndarray:
        """The fit table's pre-fitted (beta, xi, dt): every semitone 0 .. reach at the preset's xi."""
        p = self.params
        return np.array([(p["beta"], p["xi"], self.dt * 2.0 ** (k / 12.0)) for k in range(reach + 1)])

    def attach(self, bank, v: int):
        """Take voice v of ``bank`` (at rest) as this string's voice."""
        self.bank, self.v = bank, v
        self.voice = bank.voices[v]
        self.arr.base[self.row] = self.voice.constant_controls(1)[:, 0]

    # -- block state (rows of the performance's arrays) ---------------------------
    @property
    def ramp(self) -> np.ndarray:
        return self.arr.ramp[self.row]

    @property
    def active(self) -> bool:
        """Processed (bowed or still ringing)."""
        return bool(self.arr.active[self.row])

    @property
    def note(self):
        return self._note

    @note.setter
    def note(self, rec):
        self._note = rec
        if rec is None:
            self.arr.note[self.row] = -1
        else:
            self.arr.note[self.row] = len(self.arr.records)
            self.arr.records.append(rec)

    def wake(self, pos: int):
        """Start sounding at sample ``pos`` of the next block."""
        self.arr.active[self.row] = True
        self.arr.begin[self.row] = pos

    # -- control events ---------------------------------------------------------
    def set(self, pos: int, ctl: int, target: float, length: int | None = None):
        """Ramp ``ctl`` to ``target`` from sample ``pos`` of the block (default ramp: ``smooth``)."""
        if not self.events:
            self.arr.dirty.append(self)
        self.events.append((pos, ctl, float(target), self.smooth if length is None else int(length)))

    def init_ramps(self, values: dict):
        """Set the ramps' values outright (a string waking from rest)."""
        ramp = self.ramp
        ramp[:] = 0.0
        for c, v in values.items():
            ramp[c, _CUR] = v
            ramp[c, _TG] = v

    @property
    def bow_down(self) -> bool:
        return bool(self.ramp[R_MU, _TG] > 0.0)

    def silence(self):
        """Back to rest: the state of a new voice (the fit table kept), no note, not processed."""
        self.bank.reset(self.v)
        a, i = self.arr, self.row
        a.active[i] = False
        a.peak[i] = 0.0
        a.cell[i] = (-np.inf, np.inf, 0.0)
        self.note = None
        self.held = False
        a.phase[i] = 0.0


class InstrumentPool:
    """The strings of one instrument (one MIDI channel): allocation, stealing, bow lift."""

    def __init__(self, instrument: str, fs_internal: float, *, smooth: int, channel: int,
                 arrays: StringArrays, bus_of):
        if instrument not in INSTRUMENTS:
            raise KeyError(instrument)
        self.instrument = instrument
        self.channel = channel
        body = load_preset(INSTRUMENTS[instrument][0][1]).body
        self.strings = [StringVoice(instrument, i, nm, pre, off, fs_internal, smooth=smooth,
                                    arrays=arrays, bus=bus_of(body))
                        for i, (nm, pre, off) in enumerate(INSTRUMENTS[instrument])]

    def reach(self, s: StringVoice) -> int:
        """Semitones above its open string that string s plays."""
        return TOP_REACH if s.index == len(self.strings) - 1 else REACH

    @property
    def lowest_key(self) -> int:
        return self.strings[0].open_key

    def holds(self, s: StringVoice, key: int, reach: int | None = None) -> bool:
        r = reach if reach is not None else self.reach(s)
        return s.open_key <= key <= s.open_key + r

    def choose(self, key: int, *, prefer: StringVoice | None = None) -> tuple[StringVoice, bool]:
        """The string for ``key`` and whether it is stolen from a held note (module docstring)."""
        if prefer is not None and self.holds(prefer, key, SLUR_REACH):
            return prefer, False
        cands = [s for s in reversed(self.strings) if self.holds(s, key)]
        if not cands:                       # below the lowest string: the caller transposes
            cands = [self.strings[0]]
        for s in cands:
            if not s.held:
                return s, False
        return cands[0], True

    @staticmethod
    def lift(s: StringVoice, pos: int):
        """Lift the bow (force 0, bow at rest): the string rings freely."""
        s.set(pos, R_MU, 0.0)
        s.set(pos, R_V0, 0.0)
        s.held = False
