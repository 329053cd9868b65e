"""Parameter records, validation, and the physical -> dimensionless conversion.

All engine and reference code works in the dimensionless units of DESIGN.md
section 1: string length 1, rest tension 1, rest wave speed 1, so the
small-amplitude fundamental period is 2.  The bridge is at x = 0 and the bow
at x = ``xi`` (``xi`` = bow-bridge distance / string length).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from .errors import ParameterError
from .validate import number, quote

#: valid ranges of the dimensionless parameters: (low, high, low_open, high_open)
RANGES = {
    "mu": (0.0, 10.0, True, False),
    "v0": (-1.0, 1.0, False, False),
    "xi": (0.0, 1.0, True, True),
    "beta": (0.0, 1.0, False, True),
    "Gamma": (0.0, 1.0e6, False, False),
    "eps": (0.0, 1.0, True, False),
}

UNITS = {
    "mu": "static friction limit mu_s*F_N/T0",
    "v0": "bow velocity / wave speed",
    "xi": "bow-bridge distance / string length",
    "beta": "modal damping ratio",
    "Gamma": "stretching stiffness EA/T0",
    "eps": "time-scale parameter of section 4.3",
}


def check_range(name: str, value: Any, where: str = "") -> float:
    """Return ``value`` as a float if it lies in ``RANGES[name]``; raise ParameterError otherwise."""
    lo, hi, lo_open, hi_open = RANGES[name]
    prefix = f"{where}: " if where else ""
    return number(value, f"{prefix}{name}", lo, hi, lo_open, hi_open, what=UNITS[name])


@dataclass(frozen=True)
class StringParams:
    """Dimensionless parameters of the bowed string (DESIGN.md section 1).

    Parameters
    ----------
    mu : float
        Friction limit (static friction coefficient x bow force / tension), > 0.
    v0 : float
        Bow velocity / wave speed, signed.
    xi : float
        Contact point, 0 < xi < 1, measured from the bridge (x = 0).
    beta : float
        Damping ratio of every mode, 0 <= beta < 1.
    Gamma : float
        Kirchhoff-Carrier stretching stiffness EA/T0, >= 0.
    eps : float
        Time-scale parameter of section 4.3 (1 = the physical model).
    friction : str or mapping
        ``"coulomb"`` or ``{"law": "hyperbolic" | "exponential", "ratio": r, "vc": vc}``.
    """

    mu: float
    v0: float
    xi: float
    beta: float = 0.0
    Gamma: float = 0.0
    eps: float = 1.0
    friction: Any = field(default="coulomb")

    def __post_init__(self):
        for f in fields(self):
            if f.name in RANGES:
                object.__setattr__(self, f.name, check_range(f.name, getattr(self, f.name)))

    @classmethod
    def from_mapping(cls, params: "Mapping[str, Any] | StringParams") -> "StringParams":
        """Build from a mapping with keys ``mu, v0, xi, beta, Gamma`` (``eps``, ``friction`` optional)."""
        if isinstance(params, StringParams):
            return params
        if not isinstance(params, Mapping):
            raise ParameterError(f"params must be a mapping, got {type(params).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ParameterError(f"unknown parameter(s) {quote(', '.join(map(str, unknown)))}; "
                                 f"known: {', '.join(sorted(known))}")
        missing = [k for k in ("mu", "v0", "xi") if k not in params]
        if missing:
            raise ParameterError(f"missing parameter(s) {', '.join(missing)}")
        return cls(**dict(params))

    def replace(self, **changes) -> "StringParams":
        """A copy with some fields changed (validated again)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(changes)
        return StringParams(**d)
