"""TOML presets: find, load, validate, and convert physical units to the
engine's dimensionless parameters.

A preset is a TOML file (``presets/*.toml`` in the source tree, installed as
the package data ``bowsynth.presets_data``), or any ``.toml`` path.  Two kinds:

``kind = "instrument"``
    A string in physical (SI) units::

        schema_version = 1
        description = "Cello A string (A3, 220 Hz), steel, mezzo-forte"
        kind = "instrument"
        model = "exact"                 # exact | rom
        body = "cello"                  # none | violin | cello
        [string]
        length_m = 0.69                 # vibrating length L
        tension_N = 160.0               # T0
        linear_density_kg_m = 1.735867e-3   # rho
        EA_N = 12000.0                  # axial stiffness (only the rom uses it)
        Q = 100.0                       # one quality factor for every mode (or: beta = ...)
        [bow]
        force_N = 1.19                  # normal force F_N
        speed_m_s = 0.15                # bow velocity (signed)
        bridge_distance_m = 0.0862      # bow-bridge distance
        [friction]
        law = "hyperbolic"              # coulomb | hyperbolic | exponential
        static = 0.8                    # mu_s
        dynamic = 0.4                   # mu_d (coulomb: omit or = static)
        vc_m_s = 0.045                  # characteristic slip velocity v_c
        [gesture]                       # optional: the default stroke
        attack_s = 0.091                # bow speed ramps 0 -> speed_m_s over attack_s
        release_s = 0.5                 # the bow lifts release_s before the end

``kind = "dimensionless"``
    The engine's parameters directly (DESIGN.md section 1), plus the note that
    sets the time scale: ``f0_hz`` at top level, ``[string] beta, Gamma (, eps)``,
    ``[bow] mu, v0, xi``, ``[friction] law (, ratio, vc)``.  ``paper = true``
    marks the parameter sets of the paper.

Conversion (the one place; DESIGN.md section 1), for a string with the bridge
at x = 0 and the bow at x = xi L::

    c     = sqrt(T0 / rho)          wave speed (m/s)
    f0    = c / (2 L)               nominal (small-amplitude, lossless) frequency
    mu    = mu_s F_N / T0           friction limit: T0 [u'(xi-) - u'(xi+)] = friction force
    v0    = v_bow / c
    beta  = 1 / (2 Q)               damping ratio of every mode
    Gamma = EA / T0                 Kirchhoff-Carrier stiffness (used by rom; the exact
                                    model plays instrument presets as the linear string:
                                    at their amplitudes the tension's pitch rise is small,
                                    0.13 cent for the default preset, and costs 6x the time)
    xi    = bow-bridge distance / L
    ratio = mu_d / mu_s
    vc    = v_c / c                 (dimensionless characteristic slip velocity)

Signals come back in physical units through the same scales: the bridge
force T0 u_x(0) in newtons is T0 x the engine's ``bridge_force``, the string
velocity at the bow is c x ``contact_velocity`` (m/s).  For a dimensionless
preset T0 = c = 1.

A linear string with these friction laws is homogeneous: scaling v0, mu and
vc by one factor scales the motion by that factor.  Only v0/mu, vc/v0, the
ratio, xi and beta select the regime, so the tiny physical mu (~0.005) and
v0 (~5e-4) behave exactly like their scaled-up dimensionless twins.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .errors import InputFileError, ParameterError
from .params import RANGES, check_range
from .validate import choice, clip, integer, load_file, number, quote

#: longest description or note accepted
MAX_TEXT = 200

SCHEMA_VERSION = 1
KINDS = ("instrument", "dimensionless")
MODELS = ("exact", "rom")
BODIES = ("none", "violin", "cello")
LAWS = ("coulomb", "hyperbolic", "exponential")
DEFAULT_PRESET = "default"

# A key spec: (type, low, high, low_open, high_open, unit/meaning); type "num", "str", "bool".
_NUM = "num"


def _num(lo, hi, lo_open=False, hi_open=False, what=""):
    return (_NUM, lo, hi, lo_open, hi_open, what)


_TOP = {
    "schema_version": ("int", 1, 1, False, False, "preset format version"),
    "description": ("str", None, None, False, False, "one-line description"),
    "kind": ("choice", KINDS, None, False, False, "preset kind"),
    "paper": ("bool", None, None, False, False, "a parameter set of the paper"),
    "model": ("choice", MODELS, None, False, False, "default model"),
    "body": ("choice", BODIES, None, False, False, "body resonance filter"),
    "note": ("str", None, None, False, False, "note name (informational)"),
    "f0_hz": _num(1.0, 20000.0, what="nominal frequency in Hz"),
}
_STRING_PHYS = {
    "length_m": _num(0.01, 5.0, True, False, "vibrating length in m"),
    "tension_N": _num(0.1, 5000.0, True, False, "tension in N"),
    "linear_density_kg_m": _num(1e-6, 1.0, True, False, "linear density in kg/m"),
    "EA_N": _num(0.0, 1e8, what="axial stiffness E*A in N"),
    "Q": _num(0.5, 1e6, True, False, "quality factor of every mode"),
    "beta": _num(0.0, 1.0, False, True, "modal damping ratio"),
}
_BOW_PHYS = {
    "force_N": _num(0.0, 50.0, True, False, "bow normal force in N"),
    "speed_m_s": _num(-10.0, 10.0, what="bow velocity in m/s"),
    "bridge_distance_m": _num(0.0, 5.0, True, False, "bow-bridge distance in m"),
}
_FRICTION_PHYS = {
    "law": ("choice", LAWS, None, False, False, "friction law"),
    "static": _num(0.0, 5.0, True, False, "static friction coefficient mu_s"),
    "dynamic": _num(0.0, 5.0, what="dynamic friction coefficient mu_d"),
    "vc_m_s": _num(0.0, 100.0, True, False, "characteristic slip velocity in m/s"),
}
_STRING_DIM = {
    "beta": _num(*RANGES["beta"], what="modal damping ratio"),
    "Gamma": _num(*RANGES["Gamma"], what="stretching stiffness EA/T0"),
    "eps": _num(*RANGES["eps"], what="time-scale parameter"),
}
_BOW_DIM = {
    "mu": _num(*RANGES["mu"], what="friction limit mu_s F_N / T0"),
    "v0": _num(*RANGES["v0"], what="bow velocity / wave speed"),
    "xi": _num(*RANGES["xi"], what="bow-bridge distance / length"),
}
_FRICTION_DIM = {
    "law": ("choice", LAWS, None, False, False, "friction law"),
    "ratio": _num(0.0, 1.0, what="mu_d / mu_s"),
    "vc": _num(0.0, 10.0, True, False, "characteristic slip velocity / wave speed"),
}
_GESTURE = {
    "attack_s": _num(0.0, 10.0, what="bow-speed ramp at the start in s"),
    "release_s": _num(0.0, 60.0, what="free decay after the bow lifts in s"),
}
_TABLES = {
    "instrument": {"string": _STRING_PHYS, "bow": _BOW_PHYS, "friction": _FRICTION_PHYS,
                   "gesture": _GESTURE},
    "dimensionless": {"string": _STRING_DIM, "bow": _BOW_DIM, "friction": _FRICTION_DIM,
                      "gesture": _GESTURE},
}
_REQUIRED = {
    "instrument": {"": ["schema_version", "description", "kind"],
                   "string": ["length_m", "tension_N", "linear_density_kg_m"],
                   "bow": ["force_N", "speed_m_s", "bridge_distance_m"],
                   "friction": ["law", "static"]},
    "dimensionless": {"": ["schema_version", "description", "kind", "f0_hz"],
                      "string": ["beta"],
                      "bow": ["mu", "v0", "xi"],
                      "friction": ["law"]},
}


@dataclass(frozen=True)
class Preset:
    """A validated preset.

    Attributes
    ----------
    name : str
        File stem.
    path : str
        Where it was read from.
    description, kind, paper, model, body : as in the file (defaults filled in).
    f0_hz : float
        Nominal frequency of the open string (c / 2L for an instrument).
    params : dict
        Dimensionless engine parameters ``mu, v0, xi, beta, Gamma, eps, friction``.
    T0, c, L : float
        Force scale (N), velocity scale (m/s) and length (m); 1 for a
        dimensionless preset.
    attack_s, release_s : float
        The default stroke.
    physical : dict
        The file's tables as read (for the listing and the sidecar).
    """

    name: str
    path: str
    description: str
    kind: str
    paper: bool
    model: str
    body: str
    f0_hz: float
    params: dict
    T0: float = 1.0
    c: float = 1.0
    L: float = 1.0
    attack_s: float = 0.08
    release_s: float = 0.5
    physical: dict = field(default_factory=dict)

    # -- the control conversions (units of the preset -> dimensionless) -----
    @property
    def velocity_unit(self) -> str:
        return "m/s" if self.kind == "instrument" else "(v0, dimensionless)"

    @property
    def force_unit(self) -> str:
        return "N" if self.kind == "instrument" else "(mu, dimensionless)"

    @property
    def mu_per_force(self) -> float:
        """mu per unit of the force control: mu_s / T0 (instrument) or 1."""
        if self.kind == "instrument":
            return self.physical["friction"]["static"] / self.T0
        return 1.0

    @property
    def bow_speed(self) -> float:
        """The default bow velocity in the preset's units."""
        return self.params["v0"] * (self.c if self.kind == "instrument" else 1.0)

    @property
    def bow_force(self) -> float:
        """The default bow force in the preset's units."""
        return self.params["mu"] / self.mu_per_force

    def v0_of(self, v):
        """Dimensionless v0 of a bow velocity in the preset's units."""
        return v / self.c

    def mu_of(self, force):
        """Dimensionless mu of a bow force in the preset's units."""
        return force * self.mu_per_force

    def engine_params(self, model: str | None = None) -> dict:
        """Parameters for :class:`bowsynth.engine.Voice` (the exact model plays an
        instrument preset as the linear string, Gamma = 0; a dimensionless preset's
        Gamma is used as given)."""
        m = model or self.model
        p = dict(self.params)
        if m == "exact" and self.kind == "instrument":
            p["Gamma"] = 0.0
        return p

    def summary(self) -> str:
        """Key parameters on one line."""
        p = self.params
        fr = p["friction"]
        law = "coulomb" if fr == "coulomb" else f"{fr['law']} r={fr['ratio']:.3g} vc={fr['vc']:.3g}"
        s = (f"f0={self.f0_hz:.2f} Hz model={self.model} mu={p['mu']:.4g} v0={p['v0']:.4g} "
             f"xi={p['xi']:.4g} beta={p['beta']:.3g} Gamma={p['Gamma']:.4g} {law}")
        if self.kind == "instrument":
            ph = self.physical
            s += (f" | F={ph['bow']['force_N']:g} N v={ph['bow']['speed_m_s']:g} m/s "
                  f"d={ph['bow']['bridge_distance_m']:g} m T0={self.T0:g} N")
        return s


# ---------------------------------------------------------------------------
# finding presets
# ---------------------------------------------------------------------------
def preset_dirs() -> list[Path]:
    """Folders searched for named presets: the installed package data
    ``bowsynth/presets_data`` (pyproject maps the top-level ``presets/`` there),
    then the source tree's ``presets/``."""
    here = Path(__file__).resolve().parent
    dirs = [d for d in (here / "presets_data", here.parent / "presets") if d.is_dir()]
    return dirs


def preset_names() -> list[str]:
    """Names of the bundled presets, sorted (``default`` first)."""
    names = set()
    for d in preset_dirs():
        names.update(p.stem for p in d.glob("*.toml"))
    return sorted(names, key=lambda n: (n != DEFAULT_PRESET, n))


def find_preset(name: str) -> Path:
    """Path of a preset given by name (bundled) or by a path to a ``.toml`` file."""
    if not isinstance(name, (str, os.PathLike)):
        raise ParameterError(f"preset must be a name or a path, got {type(name).__name__}")
    s = os.fspath(name)
    if isinstance(s, bytes):
        raise ParameterError(f"preset must be a name or a path, got {quote(s)}")
    try:
        if s.endswith(".toml") or os.sep in s or "/" in s:
            p = Path(s)
            if not p.is_file():
                raise InputFileError(f"{clip(s, 200)}: preset file not found")
            return p
        for d in preset_dirs():
            p = d / f"{s}.toml"
            if p.is_file():
                return p
    except (OSError, ValueError) as e:          # a name too long, a NUL byte
        raise InputFileError(f"preset {quote(s)}: {getattr(e, 'strerror', None) or e}") from None
    raise InputFileError(f"preset {quote(s)} not found; known: {', '.join(preset_names())}")


def load_preset(name: "str | os.PathLike | Preset" = DEFAULT_PRESET) -> Preset:
    """Load and validate a preset by name or path (a Preset passes through)."""
    if isinstance(name, Preset):
        return name
    path = find_preset(name)
    data = load_file(path, "preset", "toml")
    return preset_from_dict(data, name=path.stem, path=str(path))


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------
def _fmt_range(spec) -> str:
    typ, lo, hi, lo_open, hi_open, what = spec
    if typ == _NUM:
        return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'} ({what})"
    if typ == "choice":
        return "one of " + ", ".join(repr(x) for x in lo)
    if typ == "int":
        return f"{lo}" if lo == hi else f"[{lo}, {hi}]"
    return f"a {typ} ({what})"


def _check(where: str, key: str, value: Any, spec):
    typ, lo, hi, lo_open, hi_open, what = spec
    name = f"{where}: {key}"
    if typ == _NUM:
        return number(value, name, lo, hi, lo_open, hi_open, what=what, error=InputFileError)
    if typ == "int":
        return integer(value, name, lo, hi, error=InputFileError)
    if typ == "bool":
        if not isinstance(value, bool):
            raise InputFileError(f"{name} must be true or false, got {quote(value)}")
        return value
    if typ == "choice":
        return choice(value, name, lo, error=InputFileError)
    if not isinstance(value, str) or not value.strip():
        raise InputFileError(f"{name} must be a non-empty string, got {quote(value)}")
    if len(value) > MAX_TEXT:
        raise InputFileError(f"{name} is {len(value)} characters long; at most {MAX_TEXT}")
    if typ == "str" and key == "description" and "\n" in value:
        raise InputFileError(f"{where}: description must be one line")
    return value


def _table(where: str, data: Mapping, specs: Mapping, required: list, tname: str) -> dict:
    pre = f"{tname}." if tname else ""
    unknown = sorted(map(str, set(data) - set(specs)))
    if unknown:
        raise InputFileError(f"{where}: unknown key {pre}{clip(unknown[0])}; known in "
                             f"{'[' + tname + ']' if tname else 'the top level'}: {', '.join(specs)}")
    for k in required:
        if k not in data:
            spec = specs[k]
            raise InputFileError(f"{where}: missing key {pre}{k} ({_fmt_range(spec)})")
    return {k: _check(where, pre + k, v, specs[k]) for k, v in data.items()}


def preset_from_dict(data: Mapping, *, name: str = "preset", path: str = "<dict>") -> Preset:
    """Validate a preset's TOML content and convert it (see the module docstring)."""
    where = path
    if not isinstance(data, Mapping):
        raise InputFileError(f"{where}: a preset must be a TOML table")
    kind = data.get("kind")
    if kind not in KINDS:
        if "kind" not in data:
            raise InputFileError(f"{where}: missing key kind (one of {', '.join(map(repr, KINDS))})")
        raise InputFileError(f"{where}: kind = {quote(kind)} must be one of {', '.join(map(repr, KINDS))}")
    tables = _TABLES[kind]
    req = _REQUIRED[kind]
    top = {k: v for k, v in data.items() if k not in tables}
    for k, v in top.items():
        if isinstance(v, dict):
            raise InputFileError(f"{where}: unknown table [{clip(k)}]; known: {', '.join('[' + t + ']' for t in tables)}")
    top = _table(where, top, _TOP, req[""], "")
    if kind == "instrument" and "f0_hz" in top:
        raise InputFileError(f"{where}: f0_hz is derived from the string for an instrument preset "
                             "(c/2L); remove it")
    tabs = {}
    for tname, specs in tables.items():
        sub = data.get(tname, {})
        if not isinstance(sub, Mapping):
            raise InputFileError(f"{where}: {tname} must be a table [{tname}]")
        if tname not in data and req.get(tname):
            raise InputFileError(f"{where}: missing table [{tname}] (keys {', '.join(req[tname])})")
        tabs[tname] = _table(where, sub, specs, req.get(tname, []), tname)
    gest = tabs["gesture"]
    model = top.get("model", "exact")
    body = top.get("body", "none")
    paper = bool(top.get("paper", False))
    fr = tabs["friction"]
    try:
        if kind == "instrument":
            params, scales = physical_to_dimensionless(tabs["string"], tabs["bow"], fr, where=where)
        else:
            params, scales = _dimensionless(top, tabs["string"], tabs["bow"], fr, where=where)
    except ParameterError as e:
        raise InputFileError(f"{where}: {e}") from None
    return Preset(name=name, path=path, description=top["description"], kind=kind, paper=paper,
                  model=model, body=body, f0_hz=scales["f0"], params=params, T0=scales["T0"],
                  c=scales["c"], L=scales["L"], attack_s=gest.get("attack_s", 0.08),
                  release_s=gest.get("release_s", 0.5),
                  physical={k: dict(v) for k, v in tabs.items()})


def _friction_dimless(fr: Mapping, vc_scale: float, where: str, phys: bool) -> Any:
    law = fr["law"]
    if phys:
        extra = {"dynamic", "vc_m_s"}
        if law == "coulomb":
            if "vc_m_s" in fr:
                raise ParameterError("friction.vc_m_s has no meaning for law 'coulomb'")
            if "dynamic" in fr and fr["dynamic"] != fr["static"]:
                raise ParameterError("friction.dynamic must equal static for law 'coulomb' "
                                     "(static = kinetic); use 'hyperbolic' or 'exponential'")
            return "coulomb"
        for k in sorted(extra):
            if k not in fr:
                raise ParameterError(f"missing key friction.{k} for law {law!r}")
        if not fr["dynamic"] <= fr["static"]:
            raise ParameterError(f"friction.dynamic = {fr['dynamic']!r} is outside the valid range "
                                 f"[0, static = {fr['static']!r}]")
        return {"law": law, "ratio": fr["dynamic"] / fr["static"], "vc": fr["vc_m_s"] / vc_scale}
    if law == "coulomb":
        if "ratio" in fr or "vc" in fr:
            raise ParameterError("friction.ratio / friction.vc have no meaning for law 'coulomb'")
        return "coulomb"
    for k in ("ratio", "vc"):
        if k not in fr:
            raise ParameterError(f"missing key friction.{k} for law {law!r}")
    return {"law": law, "ratio": fr["ratio"], "vc": fr["vc"]}


def _damping(string: Mapping) -> float:
    if ("Q" in string) == ("beta" in string):
        raise ParameterError("string needs exactly one of Q (quality factor, (0.5, 1e6]) "
                             "or beta (damping ratio, [0, 1))")
    return 1.0 / (2.0 * string["Q"]) if "Q" in string else string["beta"]


def physical_to_dimensionless(string: Mapping, bow: Mapping, friction: Mapping, *,
                              where: str = "") -> tuple[dict, dict]:
    """Physical string, bow and friction tables -> (engine params, scales).

    The conversion of DESIGN.md section 1 (see the module docstring).  Scales:
    ``c`` (m/s), ``f0`` (Hz), ``T0`` (N), ``L`` (m).
    """
    L = string["length_m"]
    T0 = string["tension_N"]
    rho = string["linear_density_kg_m"]
    c = math.sqrt(T0 / rho)
    f0 = c / (2.0 * L)
    d = bow["bridge_distance_m"]
    if not d < L:
        raise ParameterError(f"bow.bridge_distance_m = {d!r} is outside the valid range "
                             f"(0, length_m = {L!r})")
    mu = friction["static"] * bow["force_N"] / T0
    params = {
        "mu": check_range("mu", mu, "mu = static*force_N/tension_N"),
        "v0": check_range("v0", bow["speed_m_s"] / c, "v0 = speed_m_s/c"),
        "xi": check_range("xi", d / L, "xi = bridge_distance_m/length_m"),
        "beta": check_range("beta", _damping(string), "beta = 1/(2Q)"),
        "Gamma": check_range("Gamma", string.get("EA_N", 0.0) / T0, "Gamma = EA_N/tension_N"),
        "eps": 1.0,
        "friction": _friction_dimless(friction, c, where, True),
    }
    if not 1.0 <= f0 <= 20000.0:
        raise ParameterError(f"the string's frequency c/2L = {f0:.4g} Hz is outside [1, 20000] Hz")
    return params, {"c": c, "f0": f0, "T0": T0, "L": L}


def _dimensionless(top, string, bow, friction, *, where: str) -> tuple[dict, dict]:
    params = {
        "mu": bow["mu"], "v0": bow["v0"], "xi": bow["xi"], "beta": string["beta"],
        "Gamma": string.get("Gamma", 0.0), "eps": string.get("eps", 1.0),
        "friction": _friction_dimless(friction, 1.0, where, False),
    }
    return params, {"c": 1.0, "f0": top["f0_hz"], "T0": 1.0, "L": 1.0}


def list_presets() -> list[Preset]:
    """Every bundled preset, loaded (raises InputFileError on the first bad one)."""
    return [load_preset(n) for n in preset_names()]
