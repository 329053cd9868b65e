"""The validators of bowsynth: one place for checking numbers, choices, arrays and
input files, used by the command line, the presets, the control files, the
engine (``simulate``, ``Voice``) and ``render``.

Rules kept everywhere:

* a number is a real number (``bool`` is not), finite, inside its interval;
  Python integers of any size are compared exactly, never converted first
  (``10**400`` is out of range, not an ``OverflowError``);
* a text that should be a number is read with a length limit
  (:data:`MAX_NUMBER_CHARS`): thousands of digits are refused, not parsed;
* a value quoted in a message is quoted by its first characters
  (:func:`quote`), so every message stays one short line;
* an input file is read with a size limit (:data:`MAX_INPUT_BYTES`; a device
  like ``/dev/zero`` is refused after that many bytes), decoded as UTF-8 and
  parsed with nesting depth, integer length and decoding failures reported as
  :class:`~bowsynth.errors.InputFileError` naming the file.
"""
from __future__ import annotations

import json
import math
import numbers
import os
import sys
from pathlib import Path
from typing import Any, Iterable

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .errors import InputFileError, ParameterError

#: characters of a value quoted in an error message
QUOTE_CHARS = 40
#: longest text accepted as a number ("-1.2345678901234567e-300" has 24)
MAX_NUMBER_CHARS = 64
#: largest preset or control file read (a real one is a few kB)
MAX_INPUT_BYTES = 1 << 20


def quote(value: Any, limit: int = QUOTE_CHARS) -> str:
    """``repr(value)``, cut to its first ``limit`` characters (with the full length)."""
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    try:
        r = repr(value)
    except Exception:                      # a user's object with a broken repr
        r = f"<{type(value).__name__}>"
    if len(r) <= limit:
        return r
    return f"{r[:limit]}... ({len(r)} characters)"


def clip(text: str, limit: int = QUOTE_CHARS) -> str:
    """A text (a key, a name) cut to its first ``limit`` characters, unquoted."""
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def interval(lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> str:
    """``[lo, hi)`` and friends, numbers with ``:g``."""
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _outside(x, lo, hi, lo_open, hi_open) -> bool:
    return (x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi))


def number(value: Any, name: str, lo: float = -math.inf, hi: float = math.inf,
           lo_open: bool = False, hi_open: bool = False, *, what: str = "",
           error: type = ParameterError) -> float:
    """``value`` as a finite float inside the interval, or ``error`` naming ``name``,
    the value (quoted) and the valid range (with ``what``, the meaning, if given)."""
    rng = interval(lo, hi, lo_open, hi_open) + (f" ({what})" if what else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise error(f"{name} must be a number in {rng}, got {quote(value)}")
    if isinstance(value, numbers.Integral):
        v = int(value)                     # exact comparison, no conversion overflow
        if abs(v) > sys.float_info.max:
            bounded = math.isfinite(lo) or math.isfinite(hi)
            raise error(f"{name} = {quote(v)} is too large for a number"
                        + (f"; valid: {rng}" if bounded else ""))
        if _outside(v, lo, hi, lo_open, hi_open):
            raise error(f"{name} = {quote(v)} is outside the valid range {rng}")
        return float(v)
    try:
        x = float(value)
    except (OverflowError, ValueError):
        raise error(f"{name} = {quote(value)} is not a finite number; valid: {rng}") from None
    if not math.isfinite(x) or _outside(x, lo, hi, lo_open, hi_open):
        raise error(f"{name} = {quote(value)} is outside the valid range {rng}")
    return x


def integer(value: Any, name: str, lo: int, hi: int, *, what: str = "",
            error: type = ParameterError) -> int:
    """``value`` as an int in [lo, hi] (bool refused; a float is not an integer)."""
    rng = f"[{lo}, {hi}]" + (f" ({what})" if what else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise error(f"{name} must be an integer in {rng}, got {quote(value)}")
    v = int(value)
    if not lo <= v <= hi:
        raise error(f"{name} = {quote(v)} is outside the valid range {rng}")
    return v


def parse_number(text: str, name: str, *, what: str = "value",
                 error: type = ParameterError) -> float:
    """A finite float from a text of at most MAX_NUMBER_CHARS characters."""
    s = text.strip()
    if len(s) > MAX_NUMBER_CHARS:
        raise error(f"{name}: {what} {quote(s)} is too long for a number "
                    f"(at most {MAX_NUMBER_CHARS} characters)")
    try:
        x = float(s)
    except ValueError:
        raise error(f"{name}: {what} {quote(s)} is not a number") from None
    if not math.isfinite(x):
        raise error(f"{name}: {what} {quote(s)} is not finite")
    return x


def choice(value: Any, name: str, options: Iterable, *, error: type = ParameterError):
    """``value`` if it is one of ``options`` (compared only when hashable and of a simple type)."""
    opts = tuple(options)
    if isinstance(value, (str, int, float, type(None))) and not isinstance(value, bool) \
            and value in opts:
        return value
    raise error(f"{name} = {quote(value)} must be one of {', '.join(map(repr, opts))}")


def finite_array(values: Any, name: str, *, error: type = ParameterError) -> np.ndarray:
    """A float64 array of finite values (any shape), or ``error``."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be numbers, got {quote(values)}") from None
    if not np.all(np.isfinite(a)):
        raise error(f"{name} has non-finite values")
    return a


def array_in_range(a: np.ndarray, name: str, lo: float, hi: float, lo_open: bool = False,
                   hi_open: bool = False, *, what: str = "",
                   error: type = ParameterError) -> None:
    """Raise unless every element of the (finite) array ``a`` lies in the interval."""
    if a.size == 0:
        return
    amin, amax = float(np.min(a)), float(np.max(a))
    for v in (amin, amax):
        if not math.isfinite(v) or _outside(v, lo, hi, lo_open, hi_open):
            rng = interval(lo, hi, lo_open, hi_open) + (f" ({what})" if what else "")
            raise error(f"{name} reaches {v:.6g}, outside the valid range {rng}")


# ---------------------------------------------------------------------------
# input files
# ---------------------------------------------------------------------------
def read_limited(path: "str | Path", what: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a file, at most ``limit`` of them (InputFileError beyond, or when
    it cannot be read)."""
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"{what} must be a path, got {quote(path)}")
    p = Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(limit + 1)
    except (OSError, ValueError) as e:           # ValueError: a NUL in the name
        raise InputFileError(f"{clip(repr(str(p))[1:-1], 200)}: cannot read {what}: "
                             f"{getattr(e, 'strerror', None) or e}") from None
    if len(raw) > limit:
        raise InputFileError(f"{clip(p, 200)}: {what} is larger than {limit} bytes; "
                             "is it the right file?")
    return raw


def parse_text(raw: bytes, path: "str | Path", what: str, fmt: str) -> Any:
    """Decode UTF-8 and parse ``fmt`` ("toml" or "json"); every failure is an
    InputFileError naming the file."""
    name = clip(path, 200)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputFileError(f"{name}: {what} is not UTF-8 text (byte {e.start}: "
                             f"{raw[e.start:e.start + 1]!r})") from None
    try:
        if fmt == "json":
            return json.loads(text)
        return tomllib.loads(text)
    except RecursionError:
        raise InputFileError(f"{name}: {what} is nested too deeply") from None
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise InputFileError(f"{name}: {what} is not valid {fmt.upper()}: "
                             f"{clip(_one_line(e), 200)}") from None
    except ValueError as e:                # e.g. an integer with more than 4300 digits
        raise InputFileError(f"{name}: {what} is not valid {fmt.upper()}: "
                             f"{clip(_one_line(e), 120)}") from None


def load_file(path: "str | Path", what: str, fmt: str, limit: int = MAX_INPUT_BYTES) -> Any:
    """Read (size-limited), decode and parse a TOML or JSON file."""
    return parse_text(read_limited(path, what, limit), path, what, fmt)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())
