"""The engine: voices with exact state, block processing, ``simulate``.

A :class:`Voice` holds the whole state of one bowed string in plain numpy
arrays (copy them to save, assign them to restore) and advances it with one
verb, :meth:`Voice.process`.  Controls arrive as a ``(N_CTRL, n)`` array, one
column per sample, so every change lands at an exact sample offset; the
kernels detect which coefficients must be recomputed.  The output does not
depend on how a run is cut into blocks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from . import _kernels as K
from .errors import BowsynthError, InstabilityError, ParameterError
from .friction import friction_law
from .params import RANGES, StringParams
from .validate import array_in_range, finite_array, integer, interval, number, quote

MODELS = ("exact", "rom")
SIGNALS = ("contact_velocity", "friction", "bridge_force")
EVENT_KINDS = ("stick", "slip", "jump")
EVENT_DTYPE = np.dtype([("time", "f8"), ("kind", "U5"), ("lam_before", "f8"), ("lam_after", "f8")])

#: control names accepted by ``simulate`` and their row in the control array
CONTROL_ROWS = {"v0": K.C_V0, "mu": K.C_MU, "xi": K.C_XI, "dt": K.C_DT, "beta": K.C_BETA,
                "ratio": K.C_RATIO, "vc": K.C_VC}

LAWS = {"coulomb": K.LAW_COULOMB, "hyperbolic": K.LAW_HYPERBOLIC, "exponential": K.LAW_EXPONENTIAL}

#: valid ranges of the control rows (low, high, low_open, high_open); mu = 0 lifts the bow
CONTROL_RANGES = {"v0": RANGES["v0"], "mu": (0.0, RANGES["mu"][1], False, False),
                  "xi": RANGES["xi"], "dt": (0.0, 0.5, True, False), "beta": RANGES["beta"],
                  "ratio": (0.0, 1.0, False, False), "vc": (0.0, math.inf, True, True)}
#: longest delay line of the exact model (samples; 8 rows of float64: 256 MB)
MAX_LINE = 1 << 22
#: longest block of Voice.process and longest simulate run (samples)
MAX_BLOCK = 1 << 24
MAX_SAMPLES = 1 << 25
#: CONTROL_RANGES as the kernels' table (row: a, b, a_open, b_open)
_RANGE_TABLE = np.zeros((K.N_CTRL, 4))
for _name, _row in CONTROL_ROWS.items():
    _a, _b, _ao, _bo = CONTROL_RANGES[_name]
    _RANGE_TABLE[_row] = (_a, _b, float(_ao), float(_bo))
_KINDS = np.asarray(EVENT_KINDS)


def line_sizes(longest: float) -> tuple[int, int]:
    """(mmax, ring length) of an exact voice whose lines hold delays up to ``longest``
    samples: loss-kernel cores span T_CORE in time (the smallest step has the longest
    delay, the round trip 2 / dt), the ring a power of 2 holding the delay and the kernels'
    reach."""
    mmax = max(64, int(math.ceil(K.T_CORE * longest / 2.0)) + 3)
    return mmax, 1 << max(6, int(math.ceil(math.log2(longest + 2 * mmax + 16))))


def friction_spec(spec: Any) -> tuple[int, float, float]:
    """Parse a friction spec into the kernels' (law id, ratio, vc).

    ``"coulomb"`` (the paper: static = kinetic) or a mapping
    ``{"law": "hyperbolic" | "exponential", "ratio": mu_d/mu_s, "vc": v_c}``;
    validated by :func:`bowsynth.friction.friction_law` (one place for the
    spec's rules and error messages).
    """
    law = friction_law(spec)
    if law.law == "coulomb":
        return K.LAW_COULOMB, 1.0, 1.0
    return LAWS[law.law], float(law.ratio), float(law.vc)


NO_CELL = -(1 << 60)      # cidx: no cached cell reconstruction


def _exact_rest(xi, lag: int):
    """The integer state of an exact voice at rest (xi zeroed before): no contact, no
    filtered cells, loss fits at once (no budget: a VoiceBank sets its own), no
    discontinuity of the bridge line recorded, the band-limited output ``lag`` samples late."""
    xi[K.XI_BRANCH] = K.BRANCH_FREE
    xi[K.XI_KB:K.XI_KO + 1] = -1
    xi[K.XI_HWB:K.XI_HWN + 1] = -1
    xi[K.XI_GRANT] = -1
    xi[K.XI_LAG] = lag
    xi[K.XI_FRONT] = NO_CELL


def _bridge_mode(bridge_output: bool, bandlimit: bool) -> int:
    if not bridge_output:
        return K.BRIDGE_OFF
    return K.BRIDGE_BLEP if bandlimit else K.BRIDGE_POINT


def _latency(bandlimit, latency) -> int:
    """The lag of a band-limited bridge output in samples (0 without)."""
    if not bandlimit:
        if latency not in (None, 0):
            raise ParameterError("latency is the lag of the exact model's band-limited bridge "
                                 "force: it needs bandlimit=True (and model exact)")
        return 0
    if latency is None:
        return K.BLEP_W
    return integer(latency, "latency", K.BLEP_W, K.BLEP_MAX_LAG, what="samples")


@dataclass
class Result:
    """What ``simulate`` returns.

    Attributes
    ----------
    t : ndarray [shape=(n,)]
        Sample times (dimensionless; the string's period at rest is 2).
    signals : dict of ndarray [shape=(n,)]
        ``contact_velocity`` (string velocity at the bow), ``friction``
        (lambda; the force is mu * lambda), ``bridge_force`` (T u_x at the
        bridge, dimensionless).
    events : ndarray, structured
        One record per switch with fields ``time``, ``kind`` (``"stick"``:
        slip -> stick, ``"slip"``: stick -> slip, ``"jump"``: slip -> slip of
        the other sign), ``lam_before``, ``lam_after`` (a jump of lambda shows as
        ``lam_before != lam_after``).
    model, params : the model name and the parameter record used.
    """

    t: np.ndarray
    signals: dict
    events: np.ndarray
    model: str = ""
    params: Any = None


class Voice:
    """One bowed string with exact state, advanced block by block.

    Parameters
    ----------
    model : {"exact", "rom"}
    params : mapping or StringParams
        Dimensionless parameters (DESIGN.md section 1).
    dt : float
        Dimensionless time step (one audio sample: 2 f0 / fs).
    max_delay : float, optional
        ``exact``: longest delay (samples) the delay lines must hold; sized from dt when omitted.
    substeps : int
        ``rom``: Runge-Kutta substeps per sample (internal oversampling).
    harmonics : int or None
        ``rom``: number of string modes above the first driven by the ROM's
        friction force for the bridge-force output (None: every mode below
        0.9 x Nyquist, at most 1024; 0: the manifold's bridge force only, nearly a sinusoid).
    bridge_output : bool
        ``exact``: compute the bridge force (False leaves it 0 and saves a read per sample).
    bandlimit : bool
        ``exact``: band-limit the bridge force (every jump and kink of the arriving wave
        corrected at its sub-sample position, BLEP/BLAMP with a Kaiser-windowed sinc of cutoff
        0.42 x the sample rate): anti-aliased at the engine's own rate, ``latency`` samples
        late (the other rows are not delayed).  False: the point value (aliased).
    latency : int, optional
        The lag of the band-limited bridge force, ``BLEP_W`` (8) .. ``BLEP_MAX_LAG`` (64)
        samples (default 8).  :attr:`latency` holds it (0 without ``bandlimit``).
    """

    def __init__(self, model: str, params, *, dt: float, max_delay: float | None = None,
                 substeps: int = 2, harmonics: int | None = None, bridge_output: bool = True,
                 bandlimit: bool = False, latency: int | None = None):
        if not isinstance(model, str) or model not in MODELS:
            raise ParameterError(f"model = {quote(model)}; valid: {', '.join(MODELS)}")
        self.model = model
        self.params = StringParams.from_mapping(params)
        self.law, self.ratio, self.vc = friction_spec(self.params.friction)
        self.dt = number(dt, "dt", 0.0, 0.5, True, False, what="dimensionless step 2 f0/fs")
        self.bridge_output = bool(bridge_output)
        self.bandlimit = bool(bandlimit) and model == "exact" and self.bridge_output
        #: samples by which the bridge-force row lags the others (band-limited output only)
        self.latency = _latency(self.bandlimit, latency)
        self.bridge_mode = _bridge_mode(self.bridge_output, self.bandlimit)
        if model == "exact":
            if max_delay is None:
                longest = 2.0 / self.dt            # the round trip (exact_delays)
                if longest > MAX_LINE:
                    raise ParameterError(
                        f"dt = {self.dt:g} needs delay lines of {longest:.4g} "
                        f"samples, more than {MAX_LINE}: raise dt")
            else:
                longest = number(max_delay, "max_delay", 4.0, MAX_LINE, what="samples")
            #: the longest delay (samples) the lines hold: a control dt needing more is refused
            self.longest = float(longest)
            self.mmax, size = line_sizes(longest)
            self.buf = np.zeros((K.L_ROWS, size))
            self.taps = np.zeros((K.T_ROWS, 2 * self.mmax + 1))
            self.xf = np.zeros(K.XF_LEN)
            self.xi = np.zeros(K.XI_LEN, dtype=np.int64)
            _exact_rest(self.xi, self.latency)
            # the fit table (VoiceBank): none for a lone voice
            self.ftab = np.zeros((0, K.T_ROWS, self.taps.shape[1]))
            self.fkey = np.zeros((0, 3))
            self.fint = np.zeros((0, K.N_FIT_INT), dtype=np.int64)
            self.cells = np.zeros((K.CELL_ROWS, 10))       # cached cell reconstructions, BLEP ring
            self.work = np.zeros(K.W_SHAPE)                # scratch (loss fit, breakpoints)
            self.cidx = np.full(K.N_CIDX, NO_CELL, dtype=np.int64)
        else:
            self.substeps = integer(substeps, "substeps", 1, 64)
            self.y = np.zeros(3)
            self.xf = np.zeros(K.RF_LEN)
            self.xi = np.zeros(K.RI_LEN, dtype=np.int64)
            self.xi[K.RI_BRANCH] = K.BRANCH_FREE          # the rest state (VoiceBank.reset too)
            self.cf = np.zeros(K.CF_LEN)
            if harmonics is None:
                harmonics = max(0, int(min(1025.0, 0.9 / self.dt)) - 1)
            harmonics = integer(harmonics, "harmonics", 0, 4096)
            self.zm = np.zeros((2, harmonics))
            self.phi = np.zeros((5, harmonics))
            self.lin = np.zeros((3, 5, 5))            # cached propagators of the linear phases
            self.lin_h = np.full(3, -1.0)
            self.work = np.zeros(K.rom_work_shape(harmonics))   # scratch
        self._nbuf = -1               # length of the reused output and event buffers (_advance)
        self._state_names = [k for k in ("buf", "taps", "cells", "cidx", "y", "cf", "zm", "phi", "lin", "lin_h",
                                           "xf", "xi", "ftab", "fkey", "fint")
                             if hasattr(self, k)]

    # -- state ---------------------------------------------------------------
    def get_state(self) -> dict:
        """A deep copy of the whole state (restore it with :meth:`set_state`)."""
        return {k: getattr(self, k).copy() for k in self._state_names}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (of a voice built with the same arguments)."""
        if not isinstance(state, dict):
            raise ParameterError(f"state must be a dict from get_state, got {quote(state)}")
        unknown = sorted(map(str, set(state) - set(self._state_names)))
        if unknown:
            raise ParameterError(f"unknown state key {quote(unknown[0])}; "
                                 f"known: {', '.join(self._state_names)}")
        for k, v in state.items():
            dst = getattr(self, k)
            try:
                a = np.asarray(v, dtype=dst.dtype)
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(f"state[{k!r}] must be numbers, got {quote(v)}") from None
            if a.shape != dst.shape:
                raise ParameterError(f"state[{k!r}] has shape {a.shape}, the voice's has {dst.shape}")
            dst[...] = a

    @property
    def time(self) -> float:
        return float(self.xf[K.XF_T if self.model == "exact" else K.RF_T])

    def constant_controls(self, n: int) -> np.ndarray:
        """A control block holding the voice's parameters for n samples."""
        p = self.params
        c = np.empty((K.N_CTRL, n))
        c[K.C_V0] = p.v0
        c[K.C_MU] = p.mu
        c[K.C_XI] = p.xi
        c[K.C_DT] = self.dt
        c[K.C_BETA] = p.beta
        c[K.C_RATIO] = self.ratio
        c[K.C_VC] = self.vc
        return c

    # -- the one verb --------------------------------------------------------
    def process(self, n: int, controls: np.ndarray | None = None):
        """Advance n samples; return (signals (3, n), events structured array).

        ``controls`` is a float array of shape (N_CTRL, n) (rows in
        ``CONTROL_ROWS``), one column per sample; None keeps the parameters.
        """
        n = integer(n, "n (samples)", 0, MAX_BLOCK)
        if controls is None:
            ctrl = self.constant_controls(n)
        else:
            try:
                ctrl = np.ascontiguousarray(controls, dtype=float)
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(f"controls must be a float array of shape ({K.N_CTRL}, {n}), "
                                     f"got {quote(controls)}") from None
            if ctrl.shape != (K.N_CTRL, n):
                raise ParameterError(f"controls must have shape ({K.N_CTRL}, {n}), got {ctrl.shape}")
            self._check_controls(ctrl, n)
        return self._advance(n, ctrl)

    def _advance(self, n: int, ctrl: np.ndarray):
        """process() after the checks: ``ctrl`` is a valid C-contiguous (N_CTRL, n) block.

        The kernel writes into buffers kept between calls (no allocation per block but
        the returned copies)."""
        if self._nbuf != n:
            cap = 8 * n + 16
            self._nbuf = n
            self._out = np.zeros((3, n))
            self._ev = (np.zeros(cap), np.zeros(cap, dtype=np.int64), np.zeros(cap), np.zeros(cap))
        out = self._out
        ev_t, ev_k, ev_lb, ev_la = self._ev
        if self.model == "exact":
            ne = K.exact_process(ctrl, 0, n, self.law, self.buf, self.taps, self.xf, self.xi,
                                 self.cells, self.cidx, self.work, out, ev_t, ev_k, ev_lb, ev_la, 0,
                                 self.mmax, self.bridge_mode, self.params.Gamma, self.ftab, self.fkey,
                                 self.fint)
        else:
            ne = K.rom_process(ctrl, n, self.law, self.params.Gamma, self.params.eps, self.substeps,
                               self.y, self.xf, self.xi, self.cf, self.zm, self.phi, self.lin,
                               self.lin_h, self.work, out, ev_t, ev_k, ev_lb, ev_la)
        if ne < 0:
            self._raise(ne, ctrl)
        if not K.outputs_finite(out, 0, n):              # the bank's check, per voice
            self._raise(K.ERR_NONFINITE, ctrl)
        ev = np.empty(ne, dtype=EVENT_DTYPE)
        ev["time"] = ev_t[:ne]
        ev["kind"] = _KINDS[ev_k[:ne]]
        ev["lam_before"] = ev_lb[:ne]
        ev["lam_after"] = ev_la[:ne]
        return out.copy(), ev

    def _check_controls(self, ctrl: np.ndarray, n: int) -> None:
        """Every row of a control block inside CONTROL_RANGES, and (exact) no delay longer
        than the lines hold (one kernel pass, _kernels.controls_check)."""
        if n == 0:
            return
        lo = np.empty((1, K.N_CTRL))
        hi = np.empty((1, K.N_CTRL))
        bad = K.controls_check(ctrl[None], n, _ONE, np.array([self.law]), _RANGE_TABLE,
                               np.array([getattr(self, "longest", math.inf)]), lo, hi, _ZERO)
        if bad >= 0:
            _control_error(bad % (K.N_CTRL + 1), lo[0], hi[0], getattr(self, "longest", math.inf), self.dt)

    def _raise(self, code: int, ctrl: np.ndarray):
        names = ", ".join(f"{k}={ctrl[row, 0]:.6g}" for k, row in CONTROL_ROWS.items())
        where = f"block starting at t = {self.time:.6g}"
        if code == K.ERR_SHORT_DELAY:
            raise ParameterError(f"a delay line is shorter than 4 samples ({names}): "
                                 "move the bow further from the bridge/nut or oversample")
        if code == K.ERR_EVENTS:
            raise InstabilityError(f"more than 8 switches per sample in the {where} ({names})")
        if code == K.ERR_WORK:
            raise InstabilityError(
                f"in the {where} the Kirchhoff-Carrier tension reached T = {float(self.xf[K.XF_C]) ** 2:.4g} "
                f"and shortens the delay lines so fast that refitting the loss filters exceeds the "
                f"work bound (minutes per second of sound; Gamma={self.params.Gamma:g}, {names}): "
                "lower Gamma or beta, or raise dt")
        if code == K.ERR_SUBSTEP:
            raise InstabilityError(f"more than {K.ROM_MAX_EVENTS} switches inside one substep in the "
                                   f"{where} ({names}): a chattering contact; raise substeps or "
                                   "change the friction law")
        if code == K.ERR_KNOTS:
            raise InstabilityError(f"more than {(K.ROM_MAX_KNOTS - 2) // 2} switches in one sample in "
                                   f"the {where} ({names}): a chattering contact; use harmonics=0 "
                                   "or change the friction law")
        if code == K.ERR_FOLD:
            raise InstabilityError(f"more than {K.ROM_MAX_FOLD_STEPS} steps of the slip velocity near a "
                                   f"friction fold inside one substep in the {where} ({names}): "
                                   "raise substeps or change the friction law")
        if code == K.ERR_TENSION:
            T = float(self.xf[K.XF_C]) ** 2
            raise InstabilityError(f"in the {where} the Kirchhoff-Carrier tension reached T = {T:.4g} "
                                   f"and shortened a delay line below 4 samples (Gamma={self.params.Gamma:g}, "
                                   f"{names}): lower Gamma or the bow force, or oversample")
        raise InstabilityError(f"the state became non-finite in the {where} ({names})")


#: a VoiceBank's default pre-fitted loss filters: each voice's step at these offsets
#: (cents) from its nominal pitch, 1.8 refit tolerances apart, so that every pitch
#: within +-79 cents (a 20-cent vibrato, a small bend) is served by the table
PREFIT_CENTS = tuple(k * 1.8 * 1200.0 * math.log2(1.0 + K.LOSS_REFIT) for k in (-2, -1, 0, 1, 2))


def _per_voice(x, n: int, name: str, scalar) -> list:
    """A per-voice setting: one value for every voice, or a sequence of n values."""
    if x is None or isinstance(x, scalar):
        return [x] * n
    try:
        xs = list(x)
    except TypeError:
        raise ParameterError(f"{name} must be a value or a sequence of {n}, got {quote(x)}") from None
    if len(xs) != n:
        raise ParameterError(f"{name} has {len(xs)} entries for {n} voices")
    return xs


#: a rom Voice's arrays and the VoiceBank arrays holding them (row = the voice's rom row)
_ROM_VIEWS = {"y": "rom_y", "xf": "rom_xf", "xi": "rom_xi", "cf": "rom_cf", "lin": "rom_lin",
              "lin_h": "rom_lin_h", "work": "rom_work"}


class VoiceBank:
    """Many voices, ``exact`` and ``rom`` mixed, advanced by one kernel call per block.

    The state lives in structure-of-arrays form: the exact voices' arrays
    (``buf``, ``taps``, ``xf``, ``xi``, ``cells``, ``work``, ``cidx``, ``ftab``,
    ``fkey``, ``fint``) have one row per exact voice, the rom voices' arrays
    (``rom_y``, ``rom_xf``, ``rom_xi``, ``rom_cf``, ``rom_lin``, ``rom_lin_h``,
    ``rom_work``, and the harmonic modes ``rom_zm``, ``rom_phi`` stored flat, voice
    r's K modes at ``rom_moff[r]`` .. ``rom_moff[r + 1]``) one row per rom voice;
    ``row[v]`` is voice v's row in its model's arrays, ``models[v]`` its model (in a
    bank of exact voices only, row v is voice v).  Each ``bank.voices[v]`` is an
    ordinary :class:`Voice` whose arrays are views into the bank, so ``get_state`` /
    ``set_state`` work per voice.  Voices may differ in model, every parameter and
    step.  The output of :meth:`process` is (voices, 3, n) for both models, the rows
    of :meth:`Voice.process`: contact velocity, friction (lambda), bridge force; a rom
    voice is bit-identical to a lone ``Voice("rom", ...)`` fed the same controls,
    whatever the block sizes.

    Loss filters off the audio path (exact voices; docs/engine.md, "Many voices"): each
    exact voice has a *fit table* of loss filters, each fitted by the engine's own fit for
    its (beta, xi, dt) (passive, DC gain 1).  When a voice's controls move more
    than the refit tolerance (1 %) from its current filters it loads the nearest
    entry within tolerance (a copy of ~50 numbers, not a 0.1-0.3 ms fit); only
    when none serves does it need a fresh fit, and those are budgeted: at most
    ``refits`` per ``window`` samples of the bank's clock over all exact voices, in
    round-robin order, while a waiting voice keeps its filters (they lag the
    controls; a delay too short for them, or a voice's first fit, is fitted at
    once).  Fresh fits are kept in ``fit_slots`` replaceable slots per voice.
    The table is pre-fitted at construction for ``prefit`` (cents from each
    voice's step at its own beta and xi; ``prefit_keys`` adds rows (beta, xi, dt)
    per voice).  ``refits=None, fit_slots=0, prefit=()``: no table and no budget,
    every exact voice bit-identical to a lone :class:`Voice`.  The rom has no loss
    filters: its voices are always bit-identical to lone voices and take no part in the
    budget.

    Parameters
    ----------
    params : sequence of mappings or StringParams
        One entry per voice.
    dt : float or sequence of float
        Dimensionless step of each voice (2 f0 / fs).
    model : {"exact", "rom"} or sequence of them
        The model of each voice (default: every voice exact).
    max_delay : float or sequence of float, optional
        ``exact``: longest delay (samples) each voice must hold (as in :class:`Voice`).
    bridge_output : bool
        ``exact``: compute the bridge force (the rom always does).
    bandlimit, latency : as in :class:`Voice` (every exact voice; a rom voice's output is
        smooth and has no lag: ``latency`` holds each voice's).
    substeps, harmonics : int or sequence
        ``rom``: per voice, as in :class:`Voice`.
    fit_slots, prefit, prefit_keys, refits, window : the fit table and the refit budget.
    ring : int
        Smallest ring-buffer length of the exact voices (the bank pads every voice's lines
        to the longest; :meth:`extend` needs voices that fit it).
    """

    def __init__(self, params, *, dt, model="exact", max_delay: float | None = None,
                 bridge_output: bool = True, bandlimit: bool = False, latency: int | None = None,
                 substeps=2, harmonics=None, fit_slots: int = 8,
                 prefit=PREFIT_CENTS, prefit_keys=None, refits: int | None = 2, window: int = 256,
                 ring: int = 0):
        try:
            params = list(params)
        except TypeError:
            raise ParameterError(f"params must be a sequence of parameter mappings, got {quote(params)}") \
                from None
        if not params:
            raise ParameterError("a VoiceBank needs at least one voice")
        nv = len(params)
        dts = _per_voice(dt, nv, "dt", (int, float))
        mds = _per_voice(max_delay, nv, "max_delay", (int, float))
        models = _per_voice(model, nv, "model", str)
        subs = _per_voice(substeps, nv, "substeps", (int, np.integer))
        harms = _per_voice(harmonics, nv, "harmonics", (int, np.integer))
        pks = [None] * nv if prefit_keys is None else _per_voice(prefit_keys, nv, "prefit_keys", ())
        fit_slots = integer(fit_slots, "fit_slots", 0, 4096)
        self.window = integer(window, "window", 1, MAX_BLOCK)
        self.refits = -1 if refits is None else integer(refits, "refits", 0, 1 << 20)
        voices = [Voice(m, p, dt=d, max_delay=md, substeps=sb, harmonics=h, bridge_output=bridge_output,
                        bandlimit=bandlimit and m == "exact", latency=latency if m == "exact" else None)
                  for m, p, d, md, sb, h in zip(models, params, dts, mds, subs, harms)]
        xs = [i for i, v in enumerate(voices) if v.model == "exact"]
        rs = [i for i, v in enumerate(voices) if v.model == "rom"]
        for i in rs:
            if pks[i] is not None:
                raise ParameterError(f"voice {i} (rom) has no loss filters: its prefit_keys must be None")
        self.models = tuple(v.model for v in voices)
        self.row = np.zeros(nv, dtype=np.int64)
        self.row[xs] = np.arange(len(xs))
        self.row[rs] = np.arange(len(rs))
        self.xv = np.array(xs, dtype=np.int64)
        self.rv = np.array(rs, dtype=np.int64)
        self._init_exact([voices[i] for i in xs], [pks[i] for i in xs], prefit, fit_slots, ring)
        self._init_rom([voices[i] for i in rs])
        #: samples by which each voice's bridge-force row lags its other rows
        self.latency = np.array([v.latency for v in voices], dtype=np.int64)
        self._config = dict(bridge_output=bridge_output, bandlimit=bandlimit, latency=latency,
                            fit_slots=fit_slots, prefit=prefit,
                            refits=refits, window=window)
        self.voices = voices
        self.law = np.array([v.law for v in voices], dtype=np.int64)
        self.ne = np.zeros(nv, dtype=np.int64)
        self.longest = np.array([getattr(v, "longest", math.inf) for v in voices], dtype=float)
        #: the refit budget's clock (samples since the bank started) and round-robin start
        self.sched = np.zeros(2, dtype=np.int64)
        self._lo = np.empty((nv, K.N_CTRL))
        self._hi = np.empty((nv, K.N_CTRL))
        self._begin0 = np.zeros(nv, dtype=np.int64)
        self._bind()
        self._n = 0
        self._alloc(256)

    def _init_exact(self, voices, pks, prefit, fit_slots, ring):
        """The exact voices' arrays (one row each), their fit tables pre-fitted."""
        nx = len(voices)
        keys = []
        for v, pk in zip(voices, pks):
            k = [(v.params.beta, v.params.xi, v.dt * 2.0 ** (c / 1200.0)) for c in prefit]
            if pk is not None:
                k += [tuple(map(float, r)) for r in np.asarray(pk, dtype=float).reshape(-1, 3)]
            keys.append(np.array(k, dtype=float).reshape(-1, 3))
        nfix = max((len(k) for k in keys), default=0)
        slots = nfix + fit_slots
        size = max([v.buf.shape[1] for v in voices] + [int(ring)])
        cols = max([v.taps.shape[1] for v in voices], default=1)
        self.buf = np.zeros((nx, K.L_ROWS, size))
        self.taps = np.zeros((nx, K.T_ROWS, cols))
        self.xf = np.zeros((nx, K.XF_LEN))
        self.xi = np.zeros((nx, K.XI_LEN), dtype=np.int64)
        self.cells = np.zeros((nx, K.CELL_ROWS, 10))
        self.work = np.zeros((nx,) + K.W_SHAPE)
        self.cidx = np.zeros((nx, K.N_CIDX), dtype=np.int64)
        self.ftab = np.zeros((nx, slots, K.T_ROWS, cols))
        self.fkey = np.zeros((nx, slots, 3))
        self.fint = np.zeros((nx, slots, K.N_FIT_INT), dtype=np.int64)
        for i, v in enumerate(voices):
            if len(keys[i]):                   # pre-fit on scratch copies of the voice's arrays
                K.fit_table_fill(keys[i], v.mmax, v.taps.copy(), v.xi.copy(), v.work.copy(),
                                 self.ftab[i], self.fkey[i], self.fint[i])
            v.xi[K.XI_GRANT] = -1 if self.refits < 0 else 0
            v.xi[K.XI_FFIX] = nfix
            v.xi[K.XI_FNEXT] = nfix
            for k in ("buf", "taps"):
                a = getattr(v, k)
                getattr(self, k)[i][:, :a.shape[1]] = a
            for k in ("xf", "xi", "cells", "work", "cidx"):
                getattr(self, k)[i] = getattr(v, k)
        self.mmax = np.array([v.mmax for v in voices], dtype=np.int64)
        self.bridge = np.array([v.bridge_mode for v in voices], dtype=np.int64)
        self.gamma = np.array([v.params.Gamma for v in voices], dtype=float)

    def _init_rom(self, voices):
        """The rom voices' arrays (one row each; the harmonic modes flat, rom_moff)."""
        nr = len(voices)
        nm = [v.zm.shape[1] for v in voices]
        self.rom_moff = np.concatenate([[0], np.cumsum(nm, dtype=np.int64)]).astype(np.int64)
        self.rom_zm = np.zeros(2 * int(self.rom_moff[-1]))
        self.rom_phi = np.zeros(5 * int(self.rom_moff[-1]))
        self.rom_y = np.zeros((nr, 3))
        self.rom_xf = np.zeros((nr, K.RF_LEN))
        self.rom_xi = np.zeros((nr, K.RI_LEN), dtype=np.int64)
        self.rom_cf = np.zeros((nr, K.CF_LEN))
        self.rom_lin = np.zeros((nr, 3, 5, 5))
        self.rom_lin_h = np.zeros((nr, 3))
        self.rom_work = np.zeros((nr,) + K.rom_work_shape(max(nm, default=0)))
        for r, v in enumerate(voices):
            for k, name in _ROM_VIEWS.items():
                a = getattr(v, k)
                getattr(self, name)[r][(slice(None),) * (a.ndim - 1) + (slice(0, a.shape[-1]),)] = a
            o0, o1 = self.rom_moff[r], self.rom_moff[r + 1]
            self.rom_zm[2 * o0:2 * o1] = v.zm.ravel()
            self.rom_phi[5 * o0:5 * o1] = v.phi.ravel()
        self.rom_gamma = np.array([v.params.Gamma for v in voices], dtype=float)
        self.rom_eps = np.array([v.params.eps for v in voices], dtype=float)
        self.rom_nsub = np.array([v.substeps for v in voices], dtype=np.int64)

    def _bind(self) -> None:
        """Point every voice's arrays at its rows of the bank's arrays."""
        for i, v in enumerate(self.voices):
            r = int(self.row[i])
            if v.model == "exact":
                for k in self._ARRAYS:
                    setattr(v, k, getattr(self, k)[r])
            else:
                for k, name in _ROM_VIEWS.items():
                    setattr(v, k, getattr(self, name)[r])
                o0, o1 = int(self.rom_moff[r]), int(self.rom_moff[r + 1])
                v.zm = self.rom_zm[2 * o0:2 * o1].reshape(2, o1 - o0)
                v.phi = self.rom_phi[5 * o0:5 * o1].reshape(5, o1 - o0)

    def reset(self, v: int) -> None:
        """Put voice v back to rest (the state of a new voice), an exact voice's fit table kept."""
        r = int(self.row[v])
        if self.models[v] == "rom":
            for name in ("rom_y", "rom_xf", "rom_cf", "rom_lin", "rom_work"):
                getattr(self, name)[r] = 0.0
            self.rom_xi[r] = 0
            self.rom_xi[r, K.RI_BRANCH] = K.BRANCH_FREE
            self.rom_lin_h[r] = -1.0
            self.voices[v].zm[...] = 0.0
            self.voices[v].phi[...] = 0.0
            return
        for k in ("buf", "taps", "xf", "cells", "work"):
            getattr(self, k)[r] = 0.0
        self.cidx[r] = NO_CELL
        xi = self.xi[r]
        keep = xi[K.XI_FNEXT], xi[K.XI_FFIX]
        lag = xi[K.XI_LAG]
        xi[:] = 0
        _exact_rest(xi, lag)
        xi[K.XI_GRANT] = -1 if self.refits < 0 else 0
        xi[K.XI_FNEXT], xi[K.XI_FFIX] = keep

    #: the exact rows' arrays (and a Voice's attribute of the same name), per exact row, per voice
    _ARRAYS = ("buf", "taps", "xf", "xi", "cells", "work", "cidx", "ftab", "fkey", "fint")
    _ROM_ARRAYS = tuple(_ROM_VIEWS.values())
    _ROWS = ("mmax", "bridge", "gamma")
    _ROM_ROWS = ("rom_gamma", "rom_eps", "rom_nsub")
    _PER_VOICE = ("law", "ne", "longest", "latency", "_lo", "_hi", "_begin0")

    def extend(self, params, *, dt, model="exact", max_delay=None, prefit_keys=None, substeps=2,
               harmonics=None) -> range:
        """Add voices (built with this bank's settings; exact voices' lines must fit its ring
        length); returns their indices.  The existing voices' states are kept bit for bit."""
        new = VoiceBank(params, dt=dt, model=model, max_delay=max_delay, prefit_keys=prefit_keys,
                        substeps=substeps, harmonics=harmonics, ring=self.buf.shape[2], **self._config)
        if self.buf.shape[0] and new.buf.shape[0] and new.buf.shape[2] != self.buf.shape[2]:
            raise ParameterError(f"new voices need lines of {new.buf.shape[2]} samples; this bank's "
                                 f"ring holds {self.buf.shape[2]}")
        first, nx, nr = len(self.voices), self.buf.shape[0], self.rom_y.shape[0]
        for k in self._ARRAYS + self._ROM_ARRAYS:
            a, b = getattr(self, k), getattr(new, k)
            shape = tuple(max(x, y) for x, y in zip(a.shape[1:], b.shape[1:]))
            c = np.zeros((a.shape[0] + b.shape[0],) + shape, dtype=a.dtype)
            c[(slice(0, a.shape[0]),) + tuple(slice(0, x) for x in a.shape[1:])] = a
            c[(slice(a.shape[0], None),) + tuple(slice(0, x) for x in b.shape[1:])] = b
            setattr(self, k, c)
        for k in self._ROWS + self._ROM_ROWS + self._PER_VOICE + ("rom_zm", "rom_phi"):
            setattr(self, k, np.concatenate([getattr(self, k), getattr(new, k)]))
        self.rom_moff = np.concatenate([self.rom_moff, new.rom_moff[1:] + self.rom_moff[-1]])
        self.xv = np.concatenate([self.xv, new.xv + first])
        self.rv = np.concatenate([self.rv, new.rv + first])
        self.row = np.concatenate([self.row, new.row + np.where(np.array(new.models) == "exact", nx, nr)])
        self.models = self.models + new.models
        self.voices = self.voices + new.voices
        self._bind()
        self._n = 0
        self._alloc(256)
        return range(first, len(self.voices))

    def __len__(self) -> int:
        return len(self.voices)

    def _alloc(self, n: int):
        nv, cap = len(self.voices), 8 * n + 16
        self._n = n
        self.out = np.zeros((nv, 3, n))
        self.ev_t = np.zeros((nv, cap))
        self.ev_k = np.zeros((nv, cap), dtype=np.int64)
        self.ev_lb = np.zeros((nv, cap))
        self.ev_la = np.zeros((nv, cap))

    def constant_controls(self, n: int) -> np.ndarray:
        """Control rows (voices, N_CTRL, n) holding each voice's parameters."""
        return np.stack([v.constant_controls(n) for v in self.voices])

    def times(self) -> np.ndarray:
        """Each voice's time (dimensionless, as :attr:`Voice.time`)."""
        t = np.empty(len(self.voices))
        t[self.xv] = self.xf[:, K.XF_T]
        t[self.rv] = self.rom_xf[:, K.RF_T]
        return t

    def process(self, n: int, controls: np.ndarray, active: np.ndarray | None = None,
                begin: np.ndarray | None = None) -> np.ndarray:
        """Advance the active voices n samples; return the outputs (voices, 3, n).

        ``controls``: float array (voices, N_CTRL, n).  ``active``: boolean
        mask (None: all); inactive voices keep their state and output 0.
        ``begin``: per voice, the first sample of the block it plays (a voice
        starting inside the block: its earlier columns are neither read nor
        written, its output there is 0); None: 0.  The returned array is reused
        by the next call; the events of voice v are :meth:`events` (v).  A voice that
        fails (an instability, a non-finite state) raises an error naming it after the
        block: the other voices have run the whole block.
        """
        nv = len(self.voices)
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ParameterError(f"n = {n!r} must be a positive integer")
        if not isinstance(controls, np.ndarray) or controls.shape != (nv, K.N_CTRL, n) \
                or controls.dtype != np.float64 or not controls.flags.c_contiguous:
            raise ParameterError(f"controls must be a C-contiguous float64 array of shape "
                                 f"({nv}, {K.N_CTRL}, {n}), got {getattr(controls, 'shape', None)} "
                                 f"{getattr(controls, 'dtype', type(controls).__name__)}")
        act = np.ones(nv, dtype=np.bool_) if active is None else np.ascontiguousarray(active, dtype=np.bool_)
        beg = self._begin0 if begin is None else np.ascontiguousarray(begin, dtype=np.int64)
        if n != self._n:
            self._alloc(n)
        bad = K.controls_check(controls, n, act, self.law, _RANGE_TABLE, self.longest, self._lo, self._hi,
                               beg)
        if bad >= 0:
            v, row = divmod(bad, K.N_CTRL + 1)
            try:
                _control_error(row, self._lo[v], self._hi[v], float(self.longest[v]), self.voices[v].dt)
            except ParameterError as err:
                raise ParameterError(f"voice {v} ({self.models[v]}): {err}") from None
        out = self.out
        out[~act] = 0.0
        failed = K.bank_process(controls, n, act, beg, self.law, self.ne, out, self.ev_t, self.ev_k,
                                self.ev_lb, self.ev_la,
                                self.xv, self.buf, self.taps, self.xf, self.xi, self.cells, self.cidx,
                                self.work, self.mmax, self.bridge, self.gamma, self.ftab, self.fkey,
                                self.fint, self.sched, self.window, self.refits,
                                self.rv, self.rom_gamma, self.rom_eps, self.rom_nsub, self.rom_y,
                                self.rom_xf, self.rom_xi, self.rom_cf, self.rom_zm, self.rom_phi,
                                self.rom_moff, self.rom_lin, self.rom_lin_h, self.rom_work)
        if failed:
            v = int(np.flatnonzero(act & (self.ne < 0))[0])
            try:
                self.voices[v]._raise(int(self.ne[v]), controls[v])
            except BowsynthError as e:
                raise type(e)(f"voice {v} ({self.models[v]}): {e}") from None
        return out

    def events(self, v: int) -> np.ndarray:
        """The switch records of voice v in the last block (as :meth:`Voice.process`)."""
        k = max(int(self.ne[v]), 0)
        ev = np.empty(k, dtype=EVENT_DTYPE)
        ev["time"] = self.ev_t[v, :k]
        ev["kind"] = _KINDS[self.ev_k[v, :k]]
        ev["lam_before"] = self.ev_lb[v, :k]
        ev["lam_after"] = self.ev_la[v, :k]
        return ev


_ONE = np.ones(1, dtype=np.bool_)
_ZERO = np.zeros(1, dtype=np.int64)


def _control_error(row: int, lo: np.ndarray, hi: np.ndarray, longest: float, dt: float):
    """The ParameterError for a violation found by _kernels.controls_check."""
    if row == K.N_CTRL:
        need = 2.0 / lo[K.C_DT]
        raise ParameterError(
            f"control dt = {lo[K.C_DT]:.6g} needs delay "
            f"lines of {need:.6g} samples; this voice holds {longest:.6g} (sized for "
            f"dt = {dt:g}): build the Voice with max_delay >= {math.ceil(need)}")
    name = next(k for k, r in CONTROL_ROWS.items() if r == row)
    a, b, ao, bo = CONTROL_RANGES[name]
    for v in (lo[row], hi[row]):
        if not (math.isfinite(v) and (a < v if ao else a <= v) and (v < b if bo else v <= b)):
            raise ParameterError(f"control {name} reaches {v:.6g} in this block; valid: "
                                 f"{interval(a, b, ao, bo)}")
    raise ParameterError(f"control {name} is out of its range {interval(a, b, ao, bo)}")


def _control_block(voice: Voice, controls: Mapping[str, Any] | None, t: np.ndarray) -> np.ndarray:
    c = voice.constant_controls(t.size)
    if not controls:
        return c
    if not isinstance(controls, Mapping):
        raise ParameterError(f"controls must be a mapping name -> value, got {quote(controls)}")
    for name, value in controls.items():
        if name not in CONTROL_ROWS:
            raise ParameterError(f"unknown control {quote(name)}; known: {', '.join(CONTROL_ROWS)}")
        row = CONTROL_ROWS[name]
        if callable(value):
            try:
                got = value(t)
            except Exception as e:              # a user's function: report it as a parameter problem
                raise ParameterError(f"control {name!r}: the function failed: "
                                     f"{quote(str(e), 80)}") from None
            vals = finite_array(got, f"control {name!r}")
            if vals.shape not in ((), t.shape):
                raise ParameterError(f"control {name!r}: the function returned shape {vals.shape} "
                                     f"for {t.size} sample times; valid: a number or shape ({t.size},)")
            vals = vals * np.ones(t.size)
        else:
            vals = finite_array(value, f"control {name!r}")
            if vals.ndim == 0:
                vals = np.full(t.size, float(vals))
            elif vals.shape != t.shape:
                raise ParameterError(f"control {name!r} has {vals.size} values for {t.size} samples")
        if name == "mu":
            array_in_range(vals, f"control {name}", *CONTROL_RANGES["mu"],
                           what="0 lifts the bow; " + interval(*RANGES["mu"]) + " bows")
        else:
            array_in_range(vals, f"control {name}", *CONTROL_RANGES[name])
        c[row] = vals
    return c


def simulate(model: str, params, duration: float, *, dt: float,
             controls: Mapping[str, Any] | None = None, outputs=None,
             block_size: int = 256, bandlimit: bool = False) -> Result:
    """Simulate a bowed string in dimensionless time, from rest.

    Parameters
    ----------
    model : {"exact", "rom"}
        ``exact``: the section-2 ROM with the appendix-A delay terms (the
        travelling-wave form of the linear string, extended with modal
        damping, and for Gamma > 0 with the Kirchhoff-Carrier tension of
        section 5); ``rom``: the section-5 reduced order model.
    params : mapping or StringParams
        Keys ``mu, v0, xi, beta, Gamma`` (``eps``, ``friction`` optional).
    duration : float
        Dimensionless duration (the period at rest is 2); at least half a step.
    dt : float
        Dimensionless time step.
    controls : mapping, optional
        Control name (``v0, mu, xi, beta, ratio, vc``, and ``dt``: a
        per-sample step for a pitch glide) -> constant, array of one value per
        sample, or callable of the nominal sample times ``n dt``.  Ranges:
        :data:`CONTROL_RANGES` (``mu = 0`` lifts the bow).  The exact model's
        delay lines are sized for the smallest ``dt`` and largest ``beta``.
    outputs : sequence of str, optional
        Signal names to return (default: all of ``SIGNALS``).
    block_size : int
        Engine block length; the output does not depend on it.
    bandlimit : bool
        ``exact``: the bridge force band-limited (as :class:`Voice`), its lag removed so that
        it lines up with the other signals; for audio analysis of the exact model's sharp
        corners (their point values alias: ``analyze``'s audio period of the point values
        of the default Helmholtz note is 0.26 cent off).  False (default): point values.
    """
    duration = number(duration, "duration", 0.0, math.inf, True, True, what="dimensionless time")
    block_size = integer(block_size, "block_size", 1, MAX_BLOCK)
    names = list(SIGNALS) if outputs is None else (list(outputs) if isinstance(outputs, (list, tuple))
                                                   else [outputs])
    for nm in names:
        if not isinstance(nm, str) or nm not in SIGNALS:
            raise ParameterError(f"unknown output {quote(nm)}; known: {', '.join(SIGNALS)}")
    want_bridge = "bridge_force" in names
    voice = Voice(model, params, dt=dt, bridge_output=want_bridge,
                  harmonics=None if want_bridge else 0, bandlimit=bool(bandlimit))
    steps = duration / voice.dt
    if steps > MAX_SAMPLES:
        raise ParameterError(f"duration = {duration:g} is {steps:.3g} steps of dt = {voice.dt:g}; "
                             f"simulate holds at most {MAX_SAMPLES} (run a Voice block by block)")
    n = int(round(steps))
    if n < 1:
        raise ParameterError(f"duration = {duration:g} is shorter than half a step (dt = {voice.dt:g})")
    t = np.arange(n) * voice.dt
    ctrl = _control_block(voice, controls, t)
    if controls and "dt" in controls and model == "exact":
        # size the delay lines for the smallest step
        need = 2.0 / ctrl[K.C_DT].min()
        if need > voice.longest:
            voice = Voice(model, params, dt=dt, bridge_output=want_bridge, max_delay=need,
                          bandlimit=voice.bandlimit)
    if controls and "dt" in controls:
        # a time-varying step (a pitch glide): the sample times are its running sum
        t = np.concatenate(([0.0], np.cumsum(ctrl[K.C_DT][:-1])))
    sig = np.empty((3, n))
    evs = []
    # every row is in range (_control_block) and the lines hold every delay: no per-block checks
    for start in range(0, n, block_size):
        stop = min(n, start + block_size)
        out, ev = voice._advance(stop - start, np.ascontiguousarray(ctrl[:, start:stop]))
        sig[:, start:stop] = out
        evs.append(ev)
    lag = voice.latency
    if lag:
        # the band-limited bridge force's last ``lag`` samples: the controls held after the end
        out, _ = voice._advance(lag, np.ascontiguousarray(np.repeat(ctrl[:, -1:], lag, axis=1)))
        bf = SIGNALS.index("bridge_force")
        sig[bf] = np.concatenate((sig[bf, lag:], out[bf]))
    events = np.concatenate(evs) if evs else np.empty(0, dtype=EVENT_DTYPE)
    return Result(t=t, signals={nm: sig[SIGNALS.index(nm)] for nm in names}, events=events,
                  model=model, params=voice.params)
