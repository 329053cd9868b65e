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

Controls are written per sample by a numba kernel (:func:`_fill_rows`): every
change is a linear ramp of a given number of samples that starts at the
event's exact sample and ends exactly on its target (so constant stretches
stay bit-exact and the engine recomputes nothing there); the vibrato phase is
accumulated sample by sample in the same loop, so cutting a performance into
other blocks changes no bit.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import _kernels as K
from .engine import Voice
from .presets import load_preset

#: instrument -> strings, low to high: (name, preset, semitones above the preset's note)
INSTRUMENTS = {
    "violin": (("G3", "violin_g", 0), ("D4", "violin_d", 0), ("A4", "violin_a", 0), ("E5", "violin_e", 0)),
    "viola": (("C3", "viola_c", 0), ("G3", "viola_c", 7), ("D4", "viola_c", 14), ("A4", "viola_c", 21)),
    "cello": (("C2", "cello_c", 0), ("G2", "cello_c", 7), ("D3", "cello_a", -7), ("A3", "cello_a", 0)),
    "bass": (("E1", "bass_e", 0), ("A1", "bass_e", 5), ("D2", "bass_e", 10), ("G2", "bass_e", 15)),
}
REACH = 24          # semitones above the open string a lower string plays
TOP_REACH = 36      # the top string
SLUR_REACH = 7      # a slur stays on its string within one hand position
MIN_SEMIS = -12.0   # lowest transposition of a string the delay lines hold (pitch bend down)

# ramped controls of a string
R_V0, R_MU, R_XI, R_SEMI, R_VDEPTH, R_VRATE, R_GL, R_GR, N_RAMP = range(9)
# ramp state columns: start value, target, step, length, current value
_S0, _TG, _K, _N, _CUR = range(5)
_NO_INT = np.zeros(0, dtype=np.int64)
_NO_FLOAT = np.zeros(0)


@nb.njit(cache=True, _nrt=False)
def _fill_rows(ramp, ev_pos, ev_ctl, ev_tgt, ev_len, n, f0_dt, inv_fs, phase, rows, gains):
    """Engine rows (v0, mu, xi, dt) and the two output gains for n samples.

    Event e sets control ev_ctl[e] to ramp linearly from its current value to
    ev_tgt[e] over ev_len[e] samples, starting at sample ev_pos[e] (events in
    sample order); ev_len = 0 jumps.  dt = f0_dt 2^((100 semi + depth sin(2 pi
    phase)) / 1200); the vibrato phase (cycles) advances by rate / fs per sample.
    """
    e = 0
    ne = ev_pos.size
    for i in range(n):
        while e < ne and ev_pos[e] <= i:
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
        rows[K.C_DT, i] = f0_dt * 2.0 ** (cents / 1200.0)
        phase[0] += ramp[R_VRATE, _CUR] * inv_fs
        if phase[0] >= 1.0:
            phase[0] -= 1.0
        gains[0, i] = ramp[R_GL, _CUR]
        gains[1, i] = ramp[R_GR, _CUR]


def key_of(f_hz: float) -> float:
    """MIDI key (A4 = 69 = 440 Hz, fractional) of a frequency."""
    return 69.0 + 12.0 * math.log2(f_hz / 440.0)


class StringVoice:
    """One string of an instrument: an exact voice, its control ramps, its note.

    ``open_key`` is the open string's MIDI key; ``f0_hz`` its frequency.  The
    voice is created once; :meth:`silence` puts it back to rest (the state of
    a new voice) when it has decayed, so that skipping idle strings is exact.
    """

    def __init__(self, instrument: str, index: int, name: str, preset: str, offset: int,
                 fs_internal: float, *, smooth: int):
        self.pre = load_preset(preset)
        self.instrument, self.index, self.name = instrument, index, name
        self.f0_hz = self.pre.f0_hz * 2.0 ** (offset / 12.0)
        self.open_key = int(round(key_of(self.f0_hz)))
        self.fs = float(fs_internal)
        p = self.pre.engine_params("exact")
        self.params = p
        om = math.sqrt(1.0 - p["beta"] ** 2)
        f_lo = self.f0_hz * 2.0 ** (MIN_SEMIS / 12.0)
        self.voice = Voice("exact", p, dt=2.0 * self.f0_hz / self.fs,
                           max_delay=2.0 / (om * 2.0 * f_lo / self.fs) + 8.0)
        self.rest = self.voice.get_state()
        self.base = self.voice.constant_controls(1)[:, 0].copy()
        self.ramp = np.zeros((N_RAMP, 5))
        self.phase = np.zeros(1)
        self.smooth = smooth
        self.events: list = []     # (pos, ctl, target, length) for the current block
        self.active = False        # processed (bowed or still ringing)
        self.peak = 0.0            # largest swing of the output over a cell since the string woke
        self.cell_hi, self.cell_lo, self.cell_gain = -np.inf, np.inf, 0.0   # the current cell
        self.note = None           # the NoteRecord the string carries (held or ringing)
        self.held = False          # the note's key is held (or sustained)
        self.wake_at = -1          # sample in the current block where an idle string starts

    # -- control events ---------------------------------------------------------
    def set(self, pos: int, ctl: int, target: float, length: int | None = None):
        """Ramp ``ctl`` to ``target`` from sample ``pos`` of the block (default ramp: ``smooth``)."""
        self.events.append((pos, ctl, float(target), self.smooth if length is None else int(length)))

    def init_ramps(self, values: dict):
        """Set the ramps' values outright (a string waking from rest)."""
        self.ramp[:] = 0.0
        for c, v in values.items():
            self.ramp[c, _CUR] = v
            self.ramp[c, _TG] = v

    @property
    def bow_down(self) -> bool:
        return bool(self.ramp[R_MU, _TG] > 0.0)

    def rows(self, n: int):
        """Engine rows (N_CTRL, n) and gains (2, n) for this block (consumes the events)."""
        rows = np.empty((K.N_CTRL, n))
        rows[:] = self.base[:, None]
        gains = np.empty((2, n))
        if self.events:
            ev = np.array(sorted(self.events, key=lambda e: e[0]), dtype=float)   # stable sort
            pos, ctl, tgt, ln = ev[:, 0].astype(np.int64), ev[:, 1].astype(np.int64), ev[:, 2], ev[:, 3]
            self.events = []
        else:
            pos = ctl = _NO_INT
            tgt = ln = _NO_FLOAT
        _fill_rows(self.ramp, pos, ctl, tgt, ln, n, 2.0 * self.f0_hz / self.fs, 1.0 / self.fs,
                   self.phase, rows, gains)
        return rows, gains

    def silence(self):
        """Back to rest: the state of a new voice, no note, not processed."""
        self.voice.set_state(self.rest)
        self.active = False
        self.peak = 0.0
        self.cell_hi, self.cell_lo, self.cell_gain = -np.inf, np.inf, 0.0
        self.note = None
        self.held = False
        self.phase[0] = 0.0


class InstrumentPool:
    """The strings of one instrument (one MIDI channel): allocation, stealing, bow lift."""

    def __init__(self, instrument: str, fs_internal: float, *, smooth: int, channel: int):
        if instrument not in INSTRUMENTS:
            raise KeyError(instrument)
        self.instrument = instrument
        self.channel = channel
        self.strings = [StringVoice(instrument, i, nm, pre, off, fs_internal, smooth=smooth)
                        for i, (nm, pre, off) in enumerate(INSTRUMENTS[instrument])]
        self.body = self.strings[0].pre.body

    @property
    def lowest_key(self) -> int:
        return self.strings[0].open_key

    def holds(self, s: StringVoice, key: int, reach: int | None = None) -> bool:
        top = s.index == len(self.strings) - 1
        r = reach if reach is not None else (TOP_REACH if top else REACH)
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
