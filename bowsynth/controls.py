"""Control curves: the player's gestures as functions of time in seconds.

Six controls, in the units of the preset (``Preset.kind``):

============== ============================================= =======================
name           meaning                                       unit
============== ============================================= =======================
v0             bow velocity, signed (sign = bow direction)   m/s (instrument) or v0
force          bow normal force; 0 = bow lifted              N (instrument) or mu
position       bow-bridge distance / vibrating length (xi)   fraction, 0 < xi < 1
pitch          finger position as a transposition            semitones (0 = preset)
vibrato_rate   vibrato frequency                             Hz
vibrato_depth  vibrato amplitude (peak deviation)            cents
============== ============================================= =======================

``position`` is the fraction of the *vibrating* length, kept when the pitch
changes (stopping the string shortens it; the bow follows so that the
regime, which depends on xi, is kept).

A curve is given as

* a number: a constant;
* a breakpoint string ``"t:v, t:v [shape], ..."`` (times in seconds,
  non-decreasing; two points at one time make a jump; before the first point
  the first value holds, after the last the last).  ``shape`` names the segment that *ends* at that point:
  ``lin`` (default), ``exp`` (geometric: both ends non-zero, same sign),
  ``step`` (hold the previous value, jump at the point).  Example: a stroke
  ``"0:0, 0.2:0.15, 2.5:0.15, 2.8:0"``, a crescendo
  ``"0:0.02, 3:0.3 exp"``;
* a list of ``[t, v]`` or ``[t, v, shape]`` pairs (TOML/JSON control files);
* a numpy array: one value per output sample (``fs`` of the render),
  linearly interpolated to the internal rate;
* a callable ``f(t_seconds) -> values`` (vectorised).

Every control is smoothed with a Hann window of ``smooth_s`` (5 ms) so steps
and corners do not zipper; the window is symmetric (no delay).

A control file (TOML or JSON) holds a table ``controls`` with these names
and optionally ``duration`` (seconds)::

    duration = 4.0
    [controls]
    v0 = "0:0, 0.1:0.2, 1.9:0.2, 2.1:-0.2, 3.9:-0.2"
    force = [[0, 0.8], [3.9, 0.8], [3.91, 0.0]]
    vibrato_rate = 5.5
    vibrato_depth = "0:0, 1:0, 2:15"
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .dsp import convolve_valid
from .errors import InputFileError, ParameterError
from .validate import clip, load_file, number, parse_number, quote

CONTROL_NAMES = ("v0", "force", "position", "pitch", "vibrato_rate", "vibrato_depth")
SHAPES = ("lin", "exp", "step")

#: valid ranges of the controls in preset units: (low, high, low_open, high_open)
CONTROL_RANGES = {
    "force": (0.0, math.inf, False, True),
    "position": (0.0, 1.0, True, True),
    "pitch": (-48.0, 48.0, False, False),
    "vibrato_rate": (0.0, 50.0, False, False),
    "vibrato_depth": (0.0, 1200.0, False, False),
}


# ---------------------------------------------------------------------------
# curves
# ---------------------------------------------------------------------------
class Curve:
    """A control as a function of time (seconds)."""

    def __call__(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def bounds(self, duration: float) -> tuple[float, float]:
        """(min, max) over [0, duration]."""
        v = self(np.linspace(0.0, duration, 4097))
        return float(np.min(v)), float(np.max(v))

    @property
    def is_constant(self) -> bool:
        return False

    def describe(self) -> Any:
        """A JSON-able description (for the sidecar)."""
        return type(self).__name__


@dataclass
class Constant(Curve):
    value: float

    def __call__(self, t):
        return np.full(np.shape(t), self.value)

    def bounds(self, duration):
        return self.value, self.value

    @property
    def is_constant(self):
        return True

    def describe(self):
        return self.value


class Breakpoints(Curve):
    """Piecewise curve through (t, v) points; ``shapes[i]`` names the segment ending at point i."""

    def __init__(self, times, values, shapes=None, *, name: str = "curve"):
        t = np.asarray(times, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size == 0 or t.shape != v.shape:
            raise ParameterError(f"{name}: breakpoints need matching time and value lists")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ParameterError(f"{name}: breakpoint times and values must be finite")
        dtt = np.diff(t)
        if np.any(dtt < 0):
            raise ParameterError(f"{name}: breakpoint times must not decrease")
        if np.any((dtt[1:] == 0) & (dtt[:-1] == 0)):
            raise ParameterError(f"{name}: at most two breakpoints may share a time (a jump)")
        sh = list(shapes) if shapes is not None else ["lin"] * t.size
        for i, s in enumerate(sh):
            if s not in SHAPES:
                raise ParameterError(f"{name}: segment shape {quote(s)} must be one of {', '.join(SHAPES)}")
            if i > 0 and t[i] == t[i - 1] and s != "lin":
                raise ParameterError(f"{name}: a jump (two points at t = {t[i]:g}) has no shape")
            if s == "exp" and i > 0 and not (v[i - 1] * v[i] > 0):
                raise ParameterError(f"{name}: an exp segment needs non-zero values of one sign at "
                                     f"both ends (t = {t[i - 1]:g} .. {t[i]:g})")
        self.t, self.v, self.shapes = t, v, sh

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        T, V = self.t, self.v
        i = np.searchsorted(T, t, side="right")       # segment (i-1, i) holds t; jumps never do
        x = np.empty(t.shape)
        x[i == 0] = V[0]
        x[i == T.size] = V[-1]
        mid = (i > 0) & (i < T.size)
        if np.any(mid):
            j = i[mid]
            a, b = V[j - 1], V[j]
            u = (t[mid] - T[j - 1]) / (T[j] - T[j - 1])
            y = a + (b - a) * u
            for k, shape in enumerate(self.shapes):
                if shape == "lin" or k == 0:
                    continue
                m = j == k
                if not np.any(m):
                    continue
                if shape == "step":
                    y[m] = a[m]
                else:
                    y[m] = a[m] * (b[m] / a[m]) ** u[m]
            x[mid] = y
        return x

    def bounds(self, duration):
        return float(self.v.min()), float(self.v.max())

    @property
    def is_constant(self):
        return bool(np.all(self.v == self.v[0]))

    def describe(self):
        return [[float(a), float(b), s] if s != "lin" else [float(a), float(b)]
                for a, b, s in zip(self.t, self.v, self.shapes)]


class Sampled(Curve):
    """One value per sample at ``fs``, linearly interpolated; the ends hold."""

    def __init__(self, values, fs: float, *, name: str = "curve"):
        v = np.asarray(values, dtype=float)
        if v.ndim != 1 or v.size == 0:
            raise ParameterError(f"{name}: an array control must be one-dimensional and non-empty")
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{name}: the array has non-finite values")
        self.v, self.fs = v, float(fs)

    def __call__(self, t):
        return np.interp(np.asarray(t, dtype=float) * self.fs, np.arange(self.v.size), self.v)

    def bounds(self, duration):
        n = min(self.v.size, int(math.ceil(duration * self.fs)) + 1)
        return float(self.v[:n].min()), float(self.v[:n].max())

    def describe(self):
        return {"array": int(self.v.size), "fs": self.fs, "min": float(self.v.min()),
                "max": float(self.v.max())}


class Function(Curve):
    """A vectorised callable of time in seconds."""

    def __init__(self, f: Callable, *, name: str = "curve"):
        self.f, self.name = f, name

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        try:
            v = np.asarray(self.f(t), dtype=float) * np.ones(t.shape)
        except Exception as e:  # a user's function: report it as a parameter problem
            raise ParameterError(f"{self.name}: the control function failed: {e}") from None
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{self.name}: the control function returned non-finite values")
        return v

    def describe(self):
        return {"function": getattr(self.f, "__name__", "callable")}


_POINT = re.compile(r"^\s*([^:\s]+)\s*:\s*([^:\s]+)\s*(?:\s(\w+))?\s*$")


def _float(s: str, name: str, what: str) -> float:
    return parse_number(s, name, what=what)


def parse_breakpoints(text: str, *, name: str = "curve") -> Curve:
    """Parse ``"v"`` or ``"t:v, t:v [shape], ..."`` (see the module docstring)."""
    s = text.strip()
    if not s:
        raise ParameterError(f"{name}: empty curve")
    if ":" not in s:
        return Constant(_float(s, name, "value"))
    ts, vs, shapes = [], [], []
    for part in s.split(","):
        m = _POINT.match(part)
        if not m:
            raise ParameterError(f"{name}: cannot read breakpoint {quote(part.strip())}; "
                                 "expected 'time:value' or 'time:value shape' (lin, exp, step)")
        ts.append(_float(m.group(1), name, "time"))
        vs.append(_float(m.group(2), name, "value"))
        shapes.append(m.group(3) or "lin")
    return Breakpoints(ts, vs, shapes, name=name)


def as_curve(spec: Any, *, name: str = "curve", fs: float | None = None) -> Curve:
    """Any accepted curve spec -> Curve (see the module docstring)."""
    if isinstance(spec, Curve):
        return spec
    if isinstance(spec, bool):
        raise ParameterError(f"{name}: expected a number, curve string, list or array, got {quote(spec)}")
    if isinstance(spec, (int, float, np.floating, np.integer)):
        return Constant(number(spec, f"{name}: value"))
    if isinstance(spec, str):
        return parse_breakpoints(spec, name=name)
    if callable(spec):
        return Function(spec, name=name)
    if isinstance(spec, np.ndarray):
        if spec.ndim == 0:
            return as_curve(float(spec), name=name)
        if fs is None:
            raise ParameterError(f"{name}: an array control needs the sample rate")
        return Sampled(spec, fs, name=name)
    if isinstance(spec, (list, tuple)):
        ts, vs, shapes = [], [], []
        for item in spec:
            if not isinstance(item, (list, tuple)) or len(item) not in (2, 3):
                raise ParameterError(f"{name}: breakpoint {quote(item)} must be [time, value] or "
                                     "[time, value, shape]")
            ts.append(number(item[0], f"{name}: breakpoint time"))
            vs.append(number(item[1], f"{name}: breakpoint value"))
            shapes.append(item[2] if len(item) == 3 else "lin")
        return Breakpoints(ts, vs, shapes, name=name)
    raise ParameterError(f"{name}: expected a number, curve string, list or array, got "
                         f"{type(spec).__name__}")


# ---------------------------------------------------------------------------
# control files
# ---------------------------------------------------------------------------
def load_control_file(path: "str | Path") -> tuple[dict, float | None]:
    """Read a TOML or JSON control file -> ({name: spec}, duration or None)."""
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"control_file must be a path, got {quote(path)}")
    p = Path(path)
    data = load_file(p, "control file", "json" if p.suffix.lower() == ".json" else "toml")
    if not isinstance(data, dict):
        raise InputFileError(f"{p}: a control file must hold a table")
    unknown = sorted(map(str, set(data) - {"controls", "duration"}))
    if unknown:
        raise InputFileError(f"{p}: unknown key {clip(unknown[0])}; known: controls, duration")
    ctl = data.get("controls", {})
    if not isinstance(ctl, dict):
        raise InputFileError(f"{p}: controls must be a table")
    bad = sorted(map(str, set(ctl) - set(CONTROL_NAMES)))
    if bad:
        raise InputFileError(f"{p}: unknown control {clip(bad[0])}; known: {', '.join(CONTROL_NAMES)}")
    dur = data.get("duration")
    if dur is not None:
        dur = number(dur, f"{p}: duration", 0.0, 3600.0, True, False, what="seconds",
                     error=InputFileError)
    specs = {}
    for k, v in ctl.items():
        try:
            specs[k] = as_curve(v, name=k)
        except ParameterError as e:
            raise InputFileError(f"{p}: controls.{e}") from None
    return specs, (float(dur) if dur is not None else None)


# ---------------------------------------------------------------------------
# evaluation to engine control rows
# ---------------------------------------------------------------------------
def _check_bounds(name: str, lo: float, hi: float, unit: str = ""):
    if name not in CONTROL_RANGES:
        return
    a, b, ao, bo = CONTROL_RANGES[name]
    for v in (lo, hi):
        if v < a or v > b or (ao and v == a) or (bo and v == b):
            rng = f"{'(' if ao else '['}{a:g}, {b:g}{')' if bo else ']'}"
            raise ParameterError(f"control {name} reaches {v:g}{unit}, outside its valid range {rng}")


def hann_kernel(width_samples: int) -> np.ndarray:
    """Normalised Hann window with ``width_samples`` non-zero taps (odd)."""
    m = max(1, int(width_samples)) | 1
    if m == 1:
        return np.ones(1)
    w = np.hanning(m + 2)[1:-1]
    return w / w.sum()


class ControlSet:
    """The six curves of a render, evaluated block by block to engine control rows.

    Parameters
    ----------
    curves : mapping name -> Curve (missing ones take the preset's defaults)
    preset : bowsynth.presets.Preset
    fs_internal : float
        The engine's sample rate (output rate x oversampling).
    smooth_s : float
        Width of the Hann smoothing window in seconds (0: none).
    """

    def __init__(self, curves: Mapping[str, Curve], preset, fs_internal: float, *,
                 smooth_s: float = 0.005):
        self.curves = dict(curves)
        self.preset = preset
        self.fs = float(fs_internal)
        self.kernel = hann_kernel(int(round(smooth_s * self.fs))) if smooth_s > 0 else np.ones(1)
        self.half = self.kernel.size // 2
        self.phase = 0.0           # vibrato phase (cycles) at the next block's first sample
        self.next_start = 0

    def _eval(self, name: str, t: np.ndarray) -> np.ndarray:
        c = self.curves[name]
        if c.is_constant:
            return c(t[self.half:t.size - self.half] if self.half else t)
        v = c(t)
        if self.half:
            centre = v[self.half:v.size - self.half]
            scale = np.max(np.abs(v)) + 1e-300
            if np.max(np.abs(np.diff(v, 2))) <= 1e-12 * scale:
                return centre                    # linear here: the symmetric window keeps it
            s = convolve_valid(v, self.kernel)
            # keep constant stretches bit-exact (rounding noise would make the engine
            # recompute its coefficients every sample)
            tol = 1e-12 * scale
            keep = np.abs(s - centre) <= tol
            s[keep] = centre[keep]
            v = s
        return v

    def block(self, start: int, n: int, base_rows: np.ndarray) -> np.ndarray:
        """Rows (N_CTRL, n) for internal samples start .. start+n-1 (blocks in order)."""
        from .engine import CONTROL_ROWS
        if start != self.next_start:
            raise ParameterError("control blocks must be evaluated in order")
        h = self.half
        t = (np.arange(start - h, start + n + h)) / self.fs
        p = self.preset
        rows = base_rows
        rows[CONTROL_ROWS["v0"]] = p.v0_of(self._eval("v0", t))
        rows[CONTROL_ROWS["mu"]] = np.maximum(p.mu_of(self._eval("force", t)), 0.0)
        rows[CONTROL_ROWS["xi"]] = self._eval("position", t)
        semis = self._eval("pitch", t)
        rate = self._eval("vibrato_rate", t)
        depth = self._eval("vibrato_depth", t)
        # vibrato phase: cumulative sum of rate/fs, phase 0 at t = 0 (starts at the centre pitch)
        ph = self.phase + np.concatenate(([0.0], np.cumsum(rate[:-1]))) / self.fs
        self.phase = float(ph[-1] + rate[-1] / self.fs) % 1.0
        cents = 100.0 * semis + depth * np.sin(2.0 * math.pi * ph)
        rows[CONTROL_ROWS["dt"]] = 2.0 * p.f0_hz * np.exp2(cents / 1200.0) / self.fs
        self.next_start = start + n
        return rows

    # -- bounds for validation and the choice of oversampling -----------------
    def check(self, duration: float) -> dict:
        """Validate the curves over [0, duration]; return their bounds."""
        b = {}
        for name in CONTROL_NAMES:
            lo, hi = self.curves[name].bounds(duration)
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ParameterError(f"control {name} has non-finite values")
            _check_bounds(name, lo, hi)
            b[name] = (lo, hi)
        p = self.preset
        from .params import check_range
        for v in b["v0"]:
            check_range("v0", p.v0_of(v), where="control v0 (bow velocity / wave speed)")
        mu_hi = p.mu_of(b["force"][1])
        if mu_hi > 0:
            check_range("mu", mu_hi, where="control force (mu = mu_s F / T0)")
        return b


def default_curves(preset, duration: float, *, attack_s: float | None = None,
                   release_s: float | None = None) -> dict:
    """The preset's default stroke: bow speed ramps 0 -> v over attack_s, constant force
    from t = 0, the bow lifts (force -> 0) release_s before the end, no pitch change,
    no vibrato."""
    a = preset.attack_s if attack_s is None else attack_s
    r = preset.release_s if release_s is None else release_s
    v = preset.bow_speed
    f = preset.bow_force
    cur = {}
    cur["v0"] = Breakpoints([0.0, a], [0.0, v]) if a > 0 else Constant(v)
    t_lift = duration - r
    if r > 0 and t_lift > 0:
        cur["force"] = Breakpoints([0.0, t_lift], [f, 0.0], ["lin", "step"])
    else:
        cur["force"] = Constant(f)
    cur["position"] = Constant(preset.params["xi"])
    cur["pitch"] = Constant(0.0)
    cur["vibrato_rate"] = Constant(5.5)
    cur["vibrato_depth"] = Constant(0.0)
    return cur
