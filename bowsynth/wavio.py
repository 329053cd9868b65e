"""WAV output: explicit subtype, clipping counted, seeded dither, atomic writes, sidecar JSON.

Every file goes through a temporary file in the target folder that is renamed
at the end (no partial files); nothing is overwritten unless asked; the
sidecar ``<out>.wav.json`` records the parameters and the gain.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import ParameterError

SUBTYPES = ("PCM_16", "PCM_24", "FLOAT")
DEFAULT_SUBTYPE = "PCM_24"


def sidecar_path(out) -> Path:
    """The sidecar JSON of a WAV: ``note.wav`` -> ``note.wav.json``."""
    p = Path(out)
    return p.with_name(p.name + ".json")


def check_target(out, overwrite: bool) -> Path:
    """Raise ParameterError unless ``out`` is a writable .wav path that may be (over)written."""
    p = Path(out)
    if p.suffix.lower() != ".wav":
        raise ParameterError(f"out = {str(out)!r}: the output must be a .wav file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise ParameterError(f"out = {str(out)!r}: folder {str(folder)!r} does not exist")
    if not overwrite:
        for q in (p, sidecar_path(p)):
            if q.exists():
                raise ParameterError(f"{q} exists; use --force (overwrite=True) to replace it")
    if p.is_dir():
        raise ParameterError(f"out = {str(out)!r} is a folder")
    return p


def quantize(x: np.ndarray, subtype: str, *, seed: int = 0) -> tuple[np.ndarray, int]:
    """Samples for soundfile and the number of clipped samples.

    PCM: clip to [-1, 1] (counted), TPDF dither of +-1 LSB for PCM_16 only
    (seeded), round to integers (int16, or int32 with the 24 bits on top for
    PCM_24).  FLOAT: float32, nothing clipped (overs kept, counted).
    """
    if subtype not in SUBTYPES:
        raise ParameterError(f"subtype = {subtype!r}; valid: {', '.join(SUBTYPES)}")
    over = int(np.count_nonzero(np.abs(x) > 1.0))
    if subtype == "FLOAT":
        return x.astype(np.float32), over
    xc = np.clip(x, -1.0, 1.0)
    if subtype == "PCM_16":
        rng = np.random.default_rng(seed)
        d = (rng.random(x.size) - rng.random(x.size)).reshape(x.shape)     # TPDF, +-1 LSB
        q = np.rint(xc * 32767.0 + d)
        clipped = over + int(np.count_nonzero(np.abs(q) > 32767.0))   # dither past full scale
        return np.clip(q, -32768, 32767).astype(np.int16), clipped
    q = np.rint(xc * 8388607.0).astype(np.int32) << 8
    return q, over


def _atomic_write(path: Path, writer: Callable[[str], None]):
    """Write through a temporary file in the target folder, renamed at the end."""
    folder = path.parent if str(path.parent) else Path(".")
    while True:                    # like mkstemp, but with the umask's permissions
        tmp = str(folder / f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.part")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:
            continue
    try:
        writer(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_wav(out, samples: np.ndarray, fs: int, *, subtype: str = DEFAULT_SUBTYPE,
              overwrite: bool = False, seed: int = 0, info: dict | None = None) -> dict:
    """Write a WAV (explicit subtype) and its sidecar JSON; return the sidecar dict.

    ``samples`` is mono ``(n,)`` or multichannel ``(n, channels)`` (stereo for MIDI).

    Samples beyond +-1 are clipped (PCM) and counted, never wrapped; 16 bit
    gets seeded TPDF dither; 24 bit and float none.  Both files go through a
    temporary file in the target folder; nothing is overwritten unless
    ``overwrite``.
    """
    import soundfile as sf
    p = check_target(out, overwrite)
    data, clipped = quantize(np.asarray(samples, dtype=float), subtype, seed=seed)
    meta = dict(info or {})
    meta.update({"wav": p.name, "subtype": subtype, "clipped_samples": clipped if subtype != "FLOAT" else 0,
                 "over_full_scale_samples": int(np.count_nonzero(np.abs(samples) > 1.0)),
                 "dither": "TPDF +-1 LSB" if subtype == "PCM_16" else "none",
                 "dither_seed": seed if subtype == "PCM_16" else None})

    def w_wav(tmp):
        sf.write(tmp, data, fs, subtype=subtype, format="WAV")

    def w_json(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(_jsonable(meta), f, indent=1, allow_nan=True)
            f.write("\n")

    _atomic_write(p, w_wav)
    _atomic_write(sidecar_path(p), w_json)
    return meta


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating,)):
        x = float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
