"""The MIDI performer and its streaming interface (what ``bowsynth midi`` renders through).

:class:`MidiStream` accepts timestamped MIDI messages (``mido.Message``, with
a sample offset inside the next block) and fills audio blocks of any size:
``stream.process(frames, [(offset, msg), ...]) -> (frames, 2)``, or queue
messages with :meth:`MidiStream.send` and pass :meth:`MidiStream.callback` to
``sounddevice.OutputStream`` as is.  :func:`bowsynth.midi.render_midi` uses
the same object, so an offline render and a live performance cannot differ.
The output does not depend on the block sizes (bit for bit).

The chain (one :class:`bowsynth.driver.Driver`): MIDI messages ->
:class:`Performer` (channel state, the bowing model, an instrument per
channel from :mod:`bowsynth.voicepool`, one exact voice per string, control
rows per sample at ``fs * os``) -> two stereo buses (violin and cello bodies)
-> :class:`~bowsynth.dsp.FirDecimator` -> body filters -> sum -> DC high-pass.
The FIR makes the stream ``latency`` samples late (the decimation filter's
half length, plus the band-limited bridge forces' lag); ``render_midi`` removes it.

The bowing model (notes without bow controllers).  Key velocity k sets the
stroke's dynamic factor d = 2^((k - 64) / 63) (k = 1: 0.5, pp; 64: 1, the
preset's mezzo-forte; 127: 2, ff); the bow speed and the bow force are d
times the string preset's (their ratio, which selects the regime, is kept;
every bundled preset plays Helmholtz motion over d = 0.4 .. 2.5, flattening
1 .. 3 cents, measured with ``render_full``).  The bow starts at the note-on
sample: the force is applied in ``smooth`` (5 ms), the bow speed ramps from
its current value over min(20 periods of the note, 0.3 s) (to the bowing
model's speed or to the bow-velocity controller's, once it was sent); strokes
alternate down (+) / up (-) note by note.  A note that starts while another
note of the channel is held (legato), or while CC68 is on and within 50 ms of
the previous note-off, is slurred: the bow keeps its direction, force and
speed and only the finger moves (a pitch ramp of ``smooth``); a slur that
crosses to another string lifts the bow from the old one and ramps its speed
in on the new one like a stroke, without changing direction (with a 5 ms
ramp 15 of 16 such crossings in a quartet landed in multiple slip or raucous
motion, with the stroke's ramp 4 of 16); notes that start
within 30 ms of each other are a chord (double stop: one stroke on
neighbouring strings).  A repeated note re-bows.  Note-off lifts the bow
(force 0 within ``smooth``) and the string rings freely.

Controllers (:data:`MAPS`; a TOML map overrides them, see
:func:`load_map`): once a channel sends its bow-velocity controller, that
controller sets the bow speed (0 .. 2x the preset's, linear) for the
channel from then on, the direction still alternating stroke by stroke; the
bow-force controller likewise (0 .. 2x the preset's force); position: xi =
0.06 .. 0.2 (linear, of the vibrating length); vibrato depth 0 .. 50 cents;
vibrato rate 3 .. 9 Hz (default 5.5 Hz).  Pitch bend: +-range semitones,
the range set by RPN 0 (coarse semitones + fine cents; default 2).  CC7
volume and CC11 expression (unless mapped to the bow) scale the level by
(v/127)^2 each (40 log10 dB, General MIDI); CC10 pans with the constant-power
law; CC64 defers note-offs while down; CC121 resets the controllers of
RP-015 (and the bow controllers back to the bowing model); CC123 releases
every note; CC120 lifts every bow and fades the channel out in ``smooth``.
Every control change is a linear ramp of ``smooth`` samples (5 ms) starting
at its exact sample.  Polyphonic pressure, the effect sends (CC91/93) and the
other controllers are read and ignored (no reverb or chorus here).
"""
from __future__ import annotations

import heapq
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .driver import Driver
from ._kernels import BLEP_W
from .dsp import BodyFilterStream, FirDecimator, SosChain, butter2_highpass
from .errors import InputFileError, ParameterError
from . import _kernels as K
from .validate import integer
from .engine import VoiceBank
from .voicepool import (CELL_GAIN, CELL_HI, CELL_LO, INSTRUMENTS, MIN_SEMIS, R_GL, R_GR, R_MU, R_SEMI,
                        R_V0, R_VDEPTH, R_VRATE, R_XI, REFITS, WINDOW_S, InstrumentPool, StringArrays,
                        _fill_rows_bank, _mix_bank, _slips_bank, performance_ring)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SMOOTH_S = 0.005          # every controller ramp
CHORD_S = 0.030           # note-ons closer than this are one stroke (double stop)
LEGATO_GAP_S = 0.050      # CC68: a note-off waits this long for the next note before the bow lifts
ATTACK_PERIODS = 20.0     # bow-speed ramp of a new stroke, in periods of the note ...
ATTACK_MAX_S = 0.3        # ... at most this long
IDLE_DB = -90.0           # a lifted string below this (re its peak) over one cell is put to rest
CELL = 2048               # internal samples per idle-check cell (fixed absolute grid)
SLIP_CHUNKS = 64          # sub-blocks of slip times gathered before they go to their notes
PERCUSSION = 9            # channel 10
BUSES = ("violin", "cello")

ROLES = ("bow_velocity", "bow_force", "position", "vibrato_depth", "vibrato_rate")
#: controller maps: role -> source ("ccN", "pressure" = channel aftertouch)
MAPS = {
    "default": {"bow_velocity": "cc2", "bow_force": "cc16", "position": "cc4",
                "vibrato_depth": "cc1", "vibrato_rate": "cc76"},
    "stk": {"bow_velocity": "pressure", "bow_force": "cc2", "position": "cc4",
            "vibrato_depth": "cc1", "vibrato_rate": "cc76"},
}
POSITION_RANGE = (0.06, 0.2)
VIBRATO_DEPTH_MAX = 50.0
VIBRATO_RATE_RANGE = (3.0, 9.0)
BOW_MAX = 2.0             # controller 127 = this x the preset's bow speed / force


def dynamic_factor(velocity: int) -> float:
    """Bowing model: key velocity -> factor on the preset's bow speed and force."""
    return 2.0 ** ((velocity - 64) / 63.0)


def _source_ok(s) -> bool:
    if s == "pressure":
        return True
    return isinstance(s, str) and s.startswith("cc") and s[2:].isdigit() and 0 <= int(s[2:]) <= 119


def load_map(spec) -> dict:
    """A controller map: a name in :data:`MAPS`, a mapping, or a TOML file with a table
    ``[map]`` of role = source (``"cc2"``, ``"pressure"``); missing roles keep the default map's."""
    if spec is None:
        return dict(MAPS["default"])
    if isinstance(spec, str) and spec in MAPS:
        return dict(MAPS[spec])
    where = "map"
    if isinstance(spec, (str, Path)):
        p = Path(spec)
        where = str(p)
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except OSError as e:
            raise InputFileError(f"{p}: cannot read the controller map: {e.strerror}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise InputFileError(f"{p}: not a valid TOML controller map: {e}") from None
        if set(data) - {"map"} or not isinstance(data.get("map", {}), dict):
            raise InputFileError(f"{p}: a controller map holds one table [map] (role = source)")
        spec = data.get("map", {})
    if not isinstance(spec, dict):
        raise ParameterError(f"map = {spec!r}: a name ({', '.join(MAPS)}), a mapping or a .toml file")
    m = dict(MAPS["default"])
    for k, v in spec.items():
        if k not in ROLES:
            raise InputFileError(f"{where}: unknown role {k!r}; known: {', '.join(ROLES)}")
        if not _source_ok(v):
            raise InputFileError(f"{where}: {k} = {v!r} must be 'ccN' (N in 0..119) or 'pressure'")
        m[k] = v
    srcs = list(m.values())
    dup = sorted({s for s in srcs if srcs.count(s) > 1})
    if dup:
        raise InputFileError(f"{where}: source {dup[0]} drives two roles")
    return m


@dataclass
class NoteRecord:
    """One performed note (what the report is made of); positions in internal samples."""

    channel: int
    key: int
    velocity: int
    onset: int
    string: object
    played_key: int
    direction: int
    force: float                  # preset units (N)
    speed: float                  # preset units (m/s)
    slurred: bool = False
    release: int | None = None    # note-off (after the sustain pedal)
    bow_end: int | None = None    # the bow left this note (lifted, slurred on, or stolen)
    bend: float = 0.0             # pitch bend at the onset, semitones
    slips: list = field(default_factory=list)
    bow_changes: list = field(default_factory=list)   # (pos, force, speed) from the onset on
    bend_changes: list = field(default_factory=list)  # (pos, bend semitones) after the onset


class _Channel:
    def __init__(self, n: int):
        self.n = n
        self.pool: InstrumentPool | None = None
        self.volume = 100
        self.expression = 127
        self.pan = 64
        self.sustain = False
        self.legato = False
        self.bend = 0.0              # semitones
        self.bend_value = 0
        self.bend_range = 2.0
        self.rpn = [127, 127]
        self.direction = -1          # the first stroke flips it to +1 (down-bow)
        self.cc = {}                 # role -> value 0..1 once received
        self.held = {}               # key -> NoteRecord (held or sustained)
        self.sustained = set()       # keys released while the pedal is down
        self.last: NoteRecord | None = None
        self.last_off = None

    def level(self) -> tuple[float, float]:
        g = (self.volume / 127.0) ** 2 * (self.expression / 127.0) ** 2
        p = min(1.0, max(0.0, (self.pan - 1) / 126.0))
        return g * math.cos(0.5 * math.pi * p), g * math.sin(0.5 * math.pi * p)


class Performer:
    """MIDI messages at absolute internal samples -> two stereo buses at ``fs * os``.

    Parameters
    ----------
    fs_internal : int
    plan : mapping channel (0-15) -> instrument name (``INSTRUMENTS``); channels
        without an entry get ``default_instrument``.
    cmap : controller map (:func:`load_map`).
    fit_table : bool
        Loss filters from each string's fit table within a refit budget (voicepool);
        False: every refit at once, as a lone voice.
    latency : int
        Internal samples by which the band-limited bridge forces lag (0: their point values,
        not band-limited; see :class:`~bowsynth.engine.Voice`'s ``bandlimit``).

    Every string of the performance is a voice of one :class:`~bowsynth.engine.VoiceBank`
    (created with its instrument, all with one ring length), advanced by one kernel
    call per sub-block; the rows, the mix and the report's slip times are numba loops
    over all strings (voicepool), so the block loop runs no Python per string.
    """

    channels = 2 * len(BUSES)

    def __init__(self, fs_internal: int, *, plan=None, cmap=None, default_instrument: str = "violin",
                 notices=None, fit_table: bool = True, latency: int = 0):
        self.fs = int(fs_internal)
        self.latency = int(latency)
        self.smooth = max(1, int(round(SMOOTH_S * self.fs)))
        self.plan = dict(plan or {})
        for ch, ins in self.plan.items():
            if ins not in INSTRUMENTS:
                raise ParameterError(f"instrument {ins!r} for channel {ch + 1}; valid: {', '.join(INSTRUMENTS)}")
        if default_instrument not in INSTRUMENTS:
            raise ParameterError(f"instrument {default_instrument!r}; valid: {', '.join(INSTRUMENTS)}")
        self.default_instrument = default_instrument
        self.cmap = load_map(cmap) if not isinstance(cmap, dict) else cmap
        self.src_role = {v: k for k, v in self.cmap.items()}
        self.ch = [_Channel(i) for i in range(16)]
        self.queue = []            # heap of (abs pos, seq, kind, payload)
        self.seq = 0
        self.pos = 0               # absolute internal sample of the next block
        self.notes: list[NoteRecord] = []
        self.notices = notices if notices is not None else []
        self._noticed = set()
        self.thr = 10.0 ** (IDLE_DB / 20.0)
        self._now = 0
        self._quiet = 0
        self.fit_table = bool(fit_table)
        self.arr = StringArrays()
        self.bank: VoiceBank | None = None
        self._order = np.zeros(0, dtype=np.int64)    # mixing order: channel, then string
        self._slips = []                             # (note serials, positions) per sub-block
        self._rows = self._gains = None              # control rows and gains, reused
        for ch in sorted(self.plan):                 # the planned instruments' strings up front
            if 0 <= ch < 16 and ch != PERCUSSION:
                self._pool(self.ch[ch])

    # -- input -------------------------------------------------------------------
    def push(self, pos: int, msg, kind: str = "midi", *, last: bool = False):
        """Queue a message for absolute internal sample ``pos`` (not in the past); messages of
        one sample run in the order they were pushed, those pushed with ``last`` after all others."""
        if pos < self.pos:
            raise ParameterError(f"a MIDI message for sample {pos} arrived after it was rendered")
        heapq.heappush(self.queue, (int(pos), self.seq + (1 << 62 if last else 0), kind, msg))
        self.seq += 1

    def notice(self, key, text: str):
        if key not in self._noticed:
            self._noticed.add(key)
            self.notices.append(text)

    def pools(self):
        return [c.pool for c in self.ch if c.pool is not None]

    def _pool(self, c: _Channel) -> InstrumentPool:
        if c.pool is None:
            c.pool = InstrumentPool(self.plan.get(c.n, self.default_instrument), self.fs,
                                    smooth=self.smooth, channel=c.n, arrays=self.arr,
                                    bus_of=lambda body: 2 * BUSES.index("cello" if body == "cello" else "violin"))
            self._add_strings(c.pool)
        return c.pool

    def _add_strings(self, pool: InstrumentPool):
        """The pool's strings as new voices of the bank (created with the first pool)."""
        ss = pool.strings
        params = [s.params for s in ss]
        dts = [s.dt for s in ss]
        keys = [s.fit_keys(pool.reach(s)) if self.fit_table else None for s in ss]
        if self.bank is None:
            cfg = (dict(fit_slots=8, prefit=(), refits=REFITS,
                        window=max(1, int(round(WINDOW_S * self.fs)))) if self.fit_table
                   else dict(fit_slots=0, prefit=(), refits=None))
            self.bank = VoiceBank(params, dt=dts, max_delay=[s.max_delay for s in ss],
                                  prefit_keys=keys, ring=performance_ring(self.fs),
                                  bandlimit=self.latency > 0, latency=self.latency or None, **cfg)
            rows = range(len(ss))
        else:
            rows = self.bank.extend(params, dt=dts, max_delay=[s.max_delay for s in ss], prefit_keys=keys)
        for s, r in zip(ss, rows):
            s.attach(self.bank, r)
        self._order = np.array([s.row for p in self.pools() for s in p.strings], dtype=np.int64)
        self._rows = None

    def collect_slips(self):
        """Hand the slip times gathered since the last call to their notes (``NoteRecord.slips``);
        block() calls it every SLIP_CHUNKS sub-blocks with slips, a caller that reads the
        notes calls it once more at the end."""
        if not self._slips:
            return
        serial = np.concatenate([c[0] for c in self._slips])
        pos = np.concatenate([c[1] for c in self._slips])
        self._slips = []
        order = np.argsort(serial, kind="stable")
        serial, pos = serial[order], pos[order]
        cut = np.flatnonzero(np.diff(serial)) + 1
        for ser, chunk in zip(serial[np.r_[0, cut]], np.split(pos, cut)):
            self.arr.records[int(ser)].slips.extend(chunk.tolist())

    def quiet_since(self) -> int | None:
        """The internal sample (a cell boundary) since which no string sounds, if nothing is queued."""
        return self._quiet if not self.queue else None

    # -- rendering -----------------------------------------------------------------
    def block(self, n: int) -> np.ndarray:
        out = np.zeros((self.channels, n))
        a = 0
        while a < n:
            b = min(n, a + CELL - (self.pos + a) % CELL)
            self._sub(a, b, out)
            a = b
            if (self.pos + a) % CELL == 0:
                self._idle_check(self.pos + a)
        self.pos += n
        if len(self._slips) >= SLIP_CHUNKS:
            self.collect_slips()
        return out

    def _sub(self, a: int, b: int, out: np.ndarray):
        p0 = self.pos + a
        while self.queue and self.queue[0][0] < self.pos + b:
            pos, _, kind, msg = heapq.heappop(self.queue)
            self._apply(pos - p0, pos, kind, msg)
        m = b - a
        arr = self.arr
        if self.bank is None:               # no strings yet (so nothing dirty either)
            return
        ev = []
        first = np.zeros(arr.n + 1, dtype=np.int64)
        for s in arr.dirty:                 # strings with control events (per event, not per string)
            if arr.active[s.row]:
                ev.extend((s.row, *e) for e in s.events)
            s.events = []
        arr.dirty = []
        if ev:
            # by string, then by position (stable: events of one sample in the order they came)
            e = np.array(sorted(ev, key=lambda e: (e[0], e[1])), dtype=float)
            first[1:] = np.cumsum(np.bincount(e[:, 0].astype(np.int64), minlength=arr.n))
            pos, ctl, tgt, ln = e[:, 1].astype(np.int64), e[:, 2].astype(np.int64), e[:, 3], e[:, 4]
        else:
            pos = ctl = np.zeros(0, dtype=np.int64)
            tgt = ln = np.zeros(0)
        if self._rows is None or self._rows.shape[2] != m:
            self._rows = np.zeros((arr.n, K.N_CTRL, m))
            self._gains = np.zeros((arr.n, 2, m))
        rows, gains = self._rows, self._gains
        act = arr.active
        _fill_rows_bank(arr.ramp, first, pos, ctl, tgt, ln, m, arr.f0_dt, 1.0 / self.fs, arr.phase,
                        arr.base, act, arr.begin, rows, gains)
        t_a = self.bank.times()
        sig = self.bank.process(m, rows, act, arr.begin)
        _mix_bank(sig, arr.scale, gains, arr.bus, self._order, act, arr.begin, arr.cell, out, a)
        cap = int(self.bank.ne[act].sum()) if act.any() else 0
        if cap > 0:
            ser = np.empty(cap, dtype=np.int64)
            sp = np.empty(cap)
            k = _slips_bank(self.bank.ev_t, self.bank.ev_k, self.bank.ne, rows, t_a, arr.begin, arr.note,
                            act, p0, ser, sp)
            if k:
                self._slips.append((ser[:k], sp[:k]))
        arr.begin[:] = 0

    def _idle_check(self, at: int):
        """At a cell boundary: a string whose bow is off and whose swing over the cell
        (max - min, times its gain: the bridge force keeps a static offset that the
        model's losses never remove) is below IDLE_DB of its largest swing goes to rest."""
        arr = self.arr
        if arr.n == 0:
            if self._quiet is None:
                self._quiet = at
            return
        c = arr.cell
        seen = c[:, CELL_HI] >= c[:, CELL_LO]
        amp = np.zeros(arr.n)
        amp[seen] = (c[seen, CELL_HI] - c[seen, CELL_LO]) * c[seen, CELL_GAIN]
        act = arr.active
        arr.peak[act] = np.maximum(arr.peak[act], amp[act])
        ramp = arr.ramp
        rest = act & ~(ramp[:, R_MU, 1] > 0.0) & (ramp[:, R_MU, 4] == 0.0) & (amp <= self.thr * arr.peak)
        c[act] = (-np.inf, np.inf, 0.0)
        for i in np.flatnonzero(rest):      # strings going to rest (rare: an event)
            s = arr.strings[i]
            if s.note is not None and s.note.bow_end is None:
                s.note.bow_end = at
            s.silence()
        if arr.active.any():
            self._quiet = None
        elif self._quiet is None:
            self._quiet = at

    # -- MIDI semantics ------------------------------------------------------------
    def _apply(self, rel: int, pos: int, kind: str, msg):
        self._now = pos
        if kind == "lift":                       # a CC68 note-off whose grace time ran out
            rec = msg
            s = rec.string
            if s.note is rec and rec.key not in self.ch[rec.channel].held:
                InstrumentPool.lift(s, rel)
                rec.bow_end = pos
            return
        t = msg.type
        if not hasattr(msg, "channel"):
            return                               # sysex, meta, clock: nothing to play
        c = self.ch[msg.channel]
        if msg.channel == PERCUSSION:
            if t == "note_on":
                self.notice("drums", "channel 10 is percussion: its notes are skipped")
            return
        if t == "note_on" and msg.velocity > 0:
            self._note_on(c, msg.note, msg.velocity, rel, pos)
        elif t in ("note_off", "note_on"):
            self._note_off(c, msg.note, rel, pos)
        elif t == "control_change":
            self._cc(c, msg.control, msg.value, rel, pos)
        elif t == "pitchwheel":
            c.bend_value = msg.pitch
            self._set_bend(c, rel)
        elif t == "aftertouch":
            self._role_source(c, "pressure", msg.value, rel)
        elif t == "program_change":
            if c.pool is None and c.n not in self.plan:
                from .midi import instrument_for_program
                ins = instrument_for_program(msg.program, None)
                if ins is not None:
                    self.plan[c.n] = ins

    def _set_bend(self, c, rel):
        c.bend = c.bend_value / 8192.0 * c.bend_range
        if c.pool:
            for s in c.pool.strings:
                if s.active and s.note is not None:
                    s.set(rel, R_SEMI, self._semis(s, s.note.played_key, c))
                    s.note.bend_changes.append((self._now, c.bend))

    @staticmethod
    def _semis(s, played_key, c) -> float:
        return max(MIN_SEMIS, played_key - s.open_key + c.bend)

    def _wake(self, s, c, rel):
        gl, gr = c.level()
        s.init_ramps({R_XI: self._xi(s, c), R_VDEPTH: self._vib_depth(c), R_VRATE: self._vib_rate(c),
                      R_GL: gl, R_GR: gr})
        s.wake(rel)
        self._quiet = None

    def _xi(self, s, c):
        v = c.cc.get("position")
        return s.params["xi"] if v is None else POSITION_RANGE[0] + (POSITION_RANGE[1] - POSITION_RANGE[0]) * v

    def _vib_depth(self, c):
        return VIBRATO_DEPTH_MAX * c.cc.get("vibrato_depth", 0.0)

    def _vib_rate(self, c):
        v = c.cc.get("vibrato_rate")
        return 5.5 if v is None else VIBRATO_RATE_RANGE[0] + (VIBRATO_RATE_RANGE[1] - VIBRATO_RATE_RANGE[0]) * v

    def _bow(self, s, c, vel):
        """Force and speed (preset units) of a stroke on string s."""
        d = dynamic_factor(vel)
        f = c.cc.get("bow_force")
        v = c.cc.get("bow_velocity")
        force = s.pre.bow_force * (d if f is None else BOW_MAX * f)
        speed = abs(s.pre.bow_speed) * (d if v is None else BOW_MAX * v)
        return force, speed

    def _end(self, rec, pos):
        if rec is not None and rec.bow_end is None:
            rec.bow_end = pos
        if rec is not None and rec.release is None:
            rec.release = pos

    def _note_on(self, c, key, vel, rel, pos):
        pool = self._pool(c)
        played = key
        while played < pool.lowest_key:
            played += 12
        if played != key:
            self.notice(("low", c.n), f"channel {c.n + 1}: notes below the {pool.instrument}'s lowest "
                        f"string are played octaves higher")
        if key in c.held:                                  # repeated note while held: re-bow
            old = c.held.pop(key)
            c.sustained.discard(key)
            self._end(old, pos)
            if old.string.note is old:
                old.string.held = False                    # its string is free for the new stroke
        held = sorted(c.held.values(), key=lambda r: r.onset)
        recent = held[-1] if held else None
        chord = recent is not None and pos - recent.onset <= CHORD_S * self.fs
        prev = recent if recent is not None else c.last
        legato_gap = c.last_off is not None and pos - c.last_off <= LEGATO_GAP_S * self.fs
        slur = (not chord and prev is not None and prev.string.note is prev and prev.string.bow_down
                and (recent is not None or (c.legato and legato_gap)))
        if slur:
            s, stolen = pool.choose(played, prefer=prev.string)
        else:
            s, stolen = pool.choose(played)
        if s.note is not None and not (slur and prev.string is s):
            old = s.note                                    # stolen, or still ringing: it ends here
            self._end(old, pos)
            if stolen and c.held.get(old.key) is old:
                del c.held[old.key]
                c.sustained.discard(old.key)
        if slur:
            direction = prev.direction
            force, speed = prev.force, prev.speed
            self._end_bow(prev, pos)
        else:
            if not chord:
                c.direction = -c.direction
            direction = c.direction if not chord else recent.direction
            force, speed = self._bow(s, c, vel)
        rec = NoteRecord(channel=c.n, key=key, velocity=vel, onset=pos, string=s, played_key=played,
                         direction=direction, force=force, speed=speed, slurred=slur, bend=c.bend)
        if not s.active:
            self._wake(s, c, rel)
            s.set(rel, R_SEMI, self._semis(s, played, c), 0)
        else:
            gl, gr = c.level()
            s.set(rel, R_GL, gl)
            s.set(rel, R_GR, gr)
            s.set(rel, R_SEMI, self._semis(s, played, c))
        same_bow = slur and prev.string is s
        if not same_bow:
            f_note = s.f0_hz * 2.0 ** ((played - s.open_key) / 12.0)
            att = int(round(min(ATTACK_PERIODS / f_note, ATTACK_MAX_S) * self.fs))
            s.set(rel, R_MU, s.pre.mu_of(force))
            s.set(rel, R_V0, direction * s.pre.v0_of(speed), att)
        if slur and prev.string is not s and prev.string.note is prev:
            InstrumentPool.lift(prev.string, rel)
        s.note = rec
        s.held = True
        c.held[key] = rec
        c.last = rec
        rec.bow_changes.append((pos, force, speed))
        self.notes.append(rec)

    def _end_bow(self, rec, pos):
        if rec.bow_end is None:
            rec.bow_end = pos

    def _note_off(self, c, key, rel, pos):
        if key not in c.held:
            return
        if c.sustain:
            c.sustained.add(key)
            return
        rec = c.held.pop(key)
        c.sustained.discard(key)
        if rec.release is None:
            rec.release = pos
        c.last_off = pos
        s = rec.string
        if s.note is rec:
            if c.legato:
                s.held = False
                self.push(pos + int(round(LEGATO_GAP_S * self.fs)), rec, kind="lift")
            else:
                InstrumentPool.lift(s, rel)
                rec.bow_end = pos

    def _cc(self, c, cc, val, rel, pos):
        src = f"cc{cc}"
        if src in self.src_role:
            self._role_source(c, src, val, rel)
            return
        if cc == 7:
            c.volume = val
            self._levels(c, rel)
        elif cc == 11:
            c.expression = val
            self._levels(c, rel)
        elif cc == 10:
            c.pan = val
            self._levels(c, rel)
        elif cc == 64:
            down = val >= 64
            if c.sustain and not down:
                c.sustain = False
                for k in sorted(c.sustained):
                    self._note_off(c, k, rel, pos)
                c.sustained.clear()
            c.sustain = down
        elif cc == 68:
            c.legato = val >= 64
        elif cc in (101, 100):
            c.rpn[0 if cc == 101 else 1] = val
        elif cc in (6, 38) and c.rpn == [0, 0]:
            whole = math.floor(c.bend_range + 1e-9)
            cents = round((c.bend_range - whole) * 100)
            if cc == 6:
                whole = val
            else:
                cents = val
            c.bend_range = whole + cents / 100.0
            self._set_bend(c, rel)
        elif cc == 121:
            c.expression = 127
            c.bend_value = 0
            c.rpn = [127, 127]
            c.cc = {}
            c.legato = False
            if c.sustain:
                self._cc(c, 64, 0, rel, pos)
            self._set_bend(c, rel)
            self._levels(c, rel)
            self._bow_update(c, rel, reset=True)
        elif cc == 123:
            for k in sorted(c.held):
                self._note_off(c, k, rel, pos)
        elif cc == 120:
            for k in list(c.held):
                rec = c.held.pop(k)
                self._end(rec, pos)
            c.sustained.clear()
            if c.pool:
                for s in c.pool.strings:
                    if s.active:
                        InstrumentPool.lift(s, rel)
                        s.set(rel, R_GL, 0.0)
                        s.set(rel, R_GR, 0.0)
                        if s.note is not None:
                            self._end(s.note, pos)

    def _levels(self, c, rel):
        gl, gr = c.level()
        if c.pool:
            for s in c.pool.strings:
                if s.active:
                    s.set(rel, R_GL, gl)
                    s.set(rel, R_GR, gr)

    def _role_source(self, c, src, val, rel):
        role = self.src_role.get(src)
        if role is None:
            return
        c.cc[role] = val / 127.0
        if c.pool is None:
            return
        if role in ("bow_velocity", "bow_force"):
            self._bow_update(c, rel)
        else:
            for s in c.pool.strings:
                if s.active:
                    if role == "position":
                        s.set(rel, R_XI, self._xi(s, c))
                    elif role == "vibrato_depth":
                        s.set(rel, R_VDEPTH, self._vib_depth(c))
                    else:
                        s.set(rel, R_VRATE, self._vib_rate(c))

    def _bow_update(self, c, rel, *, reset: bool = False):
        """Bow controllers changed (or were reset): new force / speed on every bowed string."""
        if c.pool is None:
            return
        for s in c.pool.strings:
            rec = s.note
            if s.active and rec is not None and s.bow_down and rec.bow_end is None:
                force, speed = self._bow(s, c, rec.velocity)
                if reset or "bow_force" in c.cc:
                    s.set(rel, R_MU, s.pre.mu_of(force))
                    rec.force = force
                if reset or "bow_velocity" in c.cc:
                    s.set(rel, R_V0, rec.direction * s.pre.v0_of(speed))
                    rec.speed = speed
                rec.bow_changes.append((self._now, rec.force, rec.speed))


class MidiStream:
    """Timestamped MIDI in, stereo audio blocks out (any block size; bit-identical).

    Parameters
    ----------
    fs : int
        Output sample rate.
    oversample : int
        The engine runs at ``fs * oversample`` (``render_midi`` chooses it from
        the highest note and the bow positions: usually 1; live: 2 keeps every delay line
        long enough up to ~A5, see :func:`bowsynth.midi.performance_oversampling`).
    bandlimit : bool
        Band-limit each string's bridge force in the engine (BLEP/BLAMP, ``Voice``'s
        ``bandlimit``): anti-aliased without oversampling, ``ceil(8 / oversample)`` output
        samples later (in :attr:`latency`).  False: the point values (aliased unless
        oversampled).
    plan, cmap, default_instrument, fit_table : see :class:`Performer`.
    gain : float
        Linear gain on the mix (newtons of bridge force -> full scale).
    highpass : float
        DC-blocking 2nd-order high-pass in Hz (0: off).
    body : bool
        Body filters on the buses (violin for violin/viola, cello for cello/bass).
    """

    def __init__(self, fs: int = 48000, *, oversample: int = 2, plan=None, cmap=None,
                 default_instrument: str = "violin", gain: float = 1.0, highpass: float = 10.0,
                 body: bool = True, notices=None, fit_table: bool = True, bandlimit: bool = True):
        self.fs = integer(fs, "fs", 8000, 384000, what="sample rate in Hz")
        self.os = integer(oversample, "oversample", 1, 64)
        # the band-limited outputs lag by a whole number of output samples
        lag = self.os * -(-BLEP_W // self.os) if bandlimit else 0
        self.performer = Performer(self.fs * self.os, plan=plan, cmap=cmap, fit_table=fit_table,
                                   default_instrument=default_instrument, notices=notices, latency=lag)
        self.decimator = FirDecimator(self.os, Performer.channels)
        #: output samples by which the stream is late (decimation filter, band-limiting)
        self.latency = self.decimator.latency + lag // self.os
        self.bodies = [BodyFilterStream(b, self.fs, 2) for b in BUSES] if body else None
        self.hp = SosChain(butter2_highpass(highpass, self.fs), 2) if highpass > 0 else None
        self.gain = float(gain)
        self.driver = Driver(self.performer, self.decimator, self._post)
        self.frames = 0            # output samples rendered so far
        self.pending = []          # messages queued by send()

    def _post(self, y: np.ndarray) -> np.ndarray:
        if self.bodies is not None:
            z = self.bodies[0].process(y[0:2]) + self.bodies[1].process(y[2:4])
        else:
            z = y[0:2] + y[2:4]
        if self.hp is not None:
            z = self.hp.process(z)
        return z * self.gain

    def push(self, frame: int, msg, *, last: bool = False):
        """Queue a message for absolute output sample ``frame`` (see :meth:`Performer.push`)."""
        self.performer.push(int(frame) * self.os, msg, last=last)

    def process(self, frames: int, messages=()) -> np.ndarray:
        """Render the next ``frames`` samples; ``messages`` = [(offset in this block, mido.Message)].

        Returns float64 ``(frames, 2)``.
        """
        for off, msg in messages:
            if not 0 <= off < max(frames, 1):
                raise ParameterError(f"message offset {off} is outside the block of {frames} samples")
            self.push(self.frames + int(off), msg)
        y = self.driver.step(frames * self.os) if frames else np.zeros((2, 0))
        self.frames += frames
        return y.T

    def send(self, msg, offset: int = 0):
        """Queue a message for the next :meth:`callback` block, ``offset`` samples into it."""
        self.pending.append((offset, msg))

    def callback(self, outdata, frames, time_info=None, status=None):
        """sounddevice ``OutputStream`` callback: fill ``outdata`` (frames, channels)."""
        msgs, self.pending = self.pending, []
        y = self.process(frames, msgs)
        if outdata.shape[1] == 1:
            outdata[:, 0] = 0.5 * (y[:, 0] + y[:, 1])
        else:
            outdata[:, :2] = y
