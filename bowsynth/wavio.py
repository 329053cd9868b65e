"""WAV output: explicit subtype, clipping counted, seeded dither, atomic writes, sidecar JSON.

Every file goes through a temporary file in the target folder; the WAV, its
sidecar ``<out>.wav.json`` (the parameters and the gain) and any report are
renamed together with SIGINT and SIGTERM held off (:func:`atomic_outputs`), so
they appear together or not at all; nothing is overwritten unless asked (a
symlink or a name that appeared meanwhile included); temporary files that a
killed process left are removed by the next write to the same name.  Long
signals are kept on disk (:class:`Spool`) and quantised block by block
(:class:`Quantizer`, bit-identical to the whole-signal :func:`quantize`), so a
render of any length needs constant memory.  :func:`output_gain` is the level
policy (a fixed gain, or normalisation to a stated peak; silence reported).
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import BowsynthWarning, OutputFileError, ParameterError
from .validate import clip, integer

SAMPLE_BYTES = {"PCM_16": 2, "PCM_24": 3, "FLOAT": 4}
SUBTYPES = tuple(SAMPLE_BYTES)
WAV_MAX_DATA_BYTES = 2 ** 32 - 1 - 4096     # a RIFF chunk size is 32 bits (room for the header)


def wav_max_frames(channels: int, subtype: str) -> int:
    """The most frames a WAV file of this layout can hold (its sizes are 32-bit)."""
    return WAV_MAX_DATA_BYTES // (channels * SAMPLE_BYTES[subtype])

DEFAULT_SUBTYPE = "PCM_24"
MAX_SEED = 2 ** 63 - 1


def sidecar_path(out) -> Path:
    """The sidecar JSON of a WAV: ``note.wav`` -> ``note.wav.json``."""
    p = Path(out)
    return p.with_name(p.name + ".json")


def check_target(out, overwrite: bool) -> Path:
    """Raise OutputFileError unless ``out`` is a .wav path whose WAV, sidecar and temporary
    names are legal in a writable folder and may be (over)written: an existing file or
    symlink (dangling too) needs ``overwrite``, a folder in the way is always refused."""
    return _checked(out, overwrite, ".wav", sidecar=True)


def check_json_target(out, overwrite: bool) -> Path:
    """As :func:`check_target`, for a JSON file of its own (a report): any name, no sidecar."""
    return _checked(out, overwrite, None, sidecar=False)


def _checked(out, overwrite: bool, suffix: str | None, *, sidecar: bool) -> Path:
    if not isinstance(out, (str, os.PathLike)) or "\0" in os.fspath(out):
        raise OutputFileError(f"out = {clip(repr(out), 200)}: the output must be a path without NUL")
    try:
        return _check_target(Path(out), out, overwrite, suffix, sidecar)
    except OSError as e:                             # a folder name too long, a loop of links
        raise OutputFileError(f"out = {clip(out, 200)!r}: {e.strerror or type(e).__name__}") from None


def _check_target(p: Path, out, overwrite: bool, suffix: str | None, sidecar: bool) -> Path:
    if suffix is not None and p.suffix.lower() != suffix:
        raise OutputFileError(f"out = {clip(out, 200)!r}: the output must be a {suffix} file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise OutputFileError(f"out = {clip(out, 200)!r}: folder {clip(folder, 200)!r} does not exist")
    name_max = _name_max(folder)
    for q in (p, sidecar_path(p)) if sidecar else (p,):
        if len(os.fsencode(q.name)) > name_max:
            raise OutputFileError(f"out = {clip(out, 200)!r}: the name {clip(q.name)!r} is longer than "
                                  f"the folder allows ({name_max} bytes"
                                  + ("; the sidecar adds '.json')" if sidecar else ")"))
        if q.is_dir():
            raise OutputFileError(f"{clip(q, 200)} is a folder; choose another output name")
        if not overwrite and os.path.lexists(q):
            what = "exists" if q.exists() else "exists (a dangling symlink)"
            raise OutputFileError(f"{clip(q, 200)} {what}; use --force (overwrite=True) to replace it")
    try:
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as e:
        raise OutputFileError(f"out = {clip(out, 200)!r}: cannot create a file in folder "
                              f"{clip(folder, 200)!r} ({e.strerror or type(e).__name__})") from None
    return p


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def quantize(x: np.ndarray, subtype: str, *, seed: int = 0) -> tuple[np.ndarray, int]:
    """Samples for soundfile and the number of clipped samples.

    PCM: clip to [-1, 1] (counted), TPDF dither of +-1 LSB for PCM_16 only
    (seeded), round to integers (int16, or int32 with the 24 bits on top for
    PCM_24).  FLOAT: float32, nothing clipped (overs kept, counted).
    """
    q = Quantizer(subtype, seed=seed, total=np.asarray(x).size)
    data = q.block(x)
    return data, (q.over if subtype == "FLOAT" else q.clipped)


class Quantizer:
    """:func:`quantize` block by block, bit-identical to quantizing the whole signal.

    ``total`` is the number of values of the whole signal (frames x channels):
    the dither is the difference of two uniform streams, draws 0 .. total-1 and
    total .. 2 total-1 of one PCG64 stream (the second generator is advanced by
    ``total``), so blocks in order reproduce the whole-signal dither exactly.
    """

    def __init__(self, subtype: str, *, seed: int = 0, total: int):
        if subtype not in SUBTYPES:
            raise ParameterError(f"subtype = {subtype!r}; valid: {', '.join(SUBTYPES)}")
        self.subtype = subtype
        self.clipped = 0
        self.over = 0
        if subtype == "PCM_16":
            self.rng_a = np.random.default_rng(seed)
            self.rng_b = np.random.default_rng(seed)
            self.rng_b.bit_generator.advance(int(total))

    def block(self, x: np.ndarray) -> np.ndarray:
        over = int(np.count_nonzero(np.abs(x) > 1.0))
        self.over += over
        if self.subtype == "FLOAT":
            return x.astype(np.float32)
        xc = np.clip(x, -1.0, 1.0)
        if self.subtype == "PCM_16":
            d = (self.rng_a.random(x.size) - self.rng_b.random(x.size)).reshape(x.shape)  # TPDF, +-1 LSB
            q = np.rint(xc * 32767.0 + d)
            self.clipped += over + int(np.count_nonzero(np.abs(q) > 32767.0))   # dither past full scale
            return np.clip(q, -32768, 32767).astype(np.int16)
        self.clipped += over
        return np.rint(xc * 8388607.0).astype(np.int32) << 8


class Spool:
    """A long signal kept on disk instead of in memory: float64 frames appended block by
    block to a temporary file beside the output (removed by :meth:`close`, and by the
    next run after a SIGKILL: it is named like the other temporary files of ``target``).

    ``gain_db`` (set when the whole signal is known) is applied as the frames are read
    back.
    """

    READ_FRAMES = 1 << 16

    def __init__(self, target, channels: int = 1):
        self.path = _temp_name(Path(target))
        self.channels = int(channels)
        self.frames = 0
        self.gain_db = 0.0
        self._f = open(self.path, "w+b")

    def write(self, y: np.ndarray) -> None:
        """Append frames: ``(n,)`` for one channel or ``(channels, n)``."""
        y = np.asarray(y, dtype=np.float64)
        frames = y.reshape(self.channels, -1).T if y.ndim == 2 else y.reshape(-1, 1)
        self._f.write(np.ascontiguousarray(frames).tobytes())
        self.frames += frames.shape[0]

    def blocks(self, n_frames: int | None = None, start: int = 0):
        """``n_frames`` frames from frame ``start`` (default: all), gain applied, in blocks:
        (n,) or (n, channels)."""
        avail = max(0, self.frames - int(start))
        n_frames = avail if n_frames is None else min(int(n_frames), avail)
        self._f.flush()
        self._f.seek(8 * self.channels * int(start))
        done = 0
        while done < n_frames:
            k = min(self.READ_FRAMES, n_frames - done)
            raw = np.frombuffer(self._f.read(8 * k * self.channels), dtype=np.float64)
            raw = raw.reshape(k, self.channels)
            done += k
            y = apply_gain(raw, self.gain_db)
            yield y[:, 0] if self.channels == 1 else y

    def peak_of(self, n_frames: int, start: int = 0) -> float:
        """Largest raw magnitude of ``n_frames`` frames from ``start`` (a second pass)."""
        g, self.gain_db = self.gain_db, 0.0
        try:
            return max((float(np.max(np.abs(b))) for b in self.blocks(n_frames, start) if b.size),
                       default=0.0)
        finally:
            self.gain_db = g

    def close(self) -> None:
        self._f.close()
        try:
            os.unlink(self.path)
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


PART_SUFFIX = ".part"


def _temp_name(path: Path) -> Path:
    """``.<name>.<pid>.<random>.part`` beside ``path``, never longer than a legal name."""
    folder = path.parent if str(path.parent) else Path(".")
    name_max = _name_max(folder)
    tail = f".{os.getpid()}.{os.urandom(4).hex()}{PART_SUFFIX}"
    stem = "." + path.name
    while len(os.fsencode(stem + tail)) > name_max:
        stem = stem[:-1]
    return folder / (stem + tail)


def remove_stale_parts(path: Path) -> int:
    """Remove temporary files of ``path`` left by a process that no longer runs (SIGKILL,
    power loss); return how many.  Their names carry the writer's pid."""
    folder = path.parent if str(path.parent) else Path(".")
    removed = 0
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    for stem in {"." + path.name, "." + sidecar_path(path).name}:
        for name in names:
            rest = name[len(stem):] if name.startswith(stem + ".") else ""
            parts = rest.split(".")
            if len(parts) != 4 or "." + parts[3] != PART_SUFFIX or not parts[1].isdigit():
                continue
            pid = int(parts[1])
            if pid == os.getpid() or _alive(pid):
                continue
            try:
                os.unlink(folder / name)
                removed += 1
            except OSError:
                pass
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _create(tmp: Path) -> None:
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))   # umask's permissions


def atomic_outputs(targets, writers, *, overwrite: bool) -> None:
    """Write several files so that they appear together or not at all.

    Each writer fills a temporary file beside its target (removed on any
    exception, Ctrl-C and SIGTERM included: the CLI turns SIGTERM into an
    exception).  Then all are renamed with SIGINT and SIGTERM blocked, so a
    signal cannot leave one file without the other; without ``overwrite`` a
    target that appeared in the meantime is not replaced (a hard link, which
    fails if the name exists).  Temporary files that a killed process left
    (SIGKILL) are removed first.
    """
    import signal
    targets = [Path(t) for t in targets]
    for t in targets:
        remove_stale_parts(t)
    tmps = []
    try:
        for t, w in zip(targets, writers):
            tmp = _temp_name(t)
            while True:
                try:
                    _create(tmp)
                    break
                except FileExistsError:
                    tmp = _temp_name(t)
            tmps.append(tmp)
            w(str(tmp))
        block = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, block)
        done = []
        try:
            for t, tmp in zip(targets, tmps):
                if overwrite:
                    os.replace(tmp, t)
                else:
                    try:
                        os.link(tmp, t)
                    except FileExistsError:
                        for d in done:               # keep the set consistent: none of ours
                            os.unlink(d)
                        raise OutputFileError(f"{clip(t, 200)} appeared while rendering; "
                                              "use --force (overwrite=True) to replace it") from None
                    os.unlink(tmp)
                done.append(t)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
    except BaseException:
        for tmp in tmps:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        raise


def write_wav(out, samples, fs: int, *, subtype: str = DEFAULT_SUBTYPE,
              overwrite: bool = False, seed: int = 0, info: dict | None = None,
              extra: tuple = (), frames: int | None = None, start: int = 0) -> dict:
    """Write a WAV (explicit subtype) and its sidecar JSON; return the sidecar dict.

    ``samples`` is mono ``(n,)`` or multichannel ``(n, channels)`` (stereo for
    MIDI), or a :class:`Spool` (``frames`` frames from ``start``, its gain applied),
    which is written block by block in constant memory.

    Samples beyond +-1 are clipped (PCM) and counted, never wrapped; 16 bit
    gets seeded TPDF dither; 24 bit and float none.  The WAV, its sidecar and
    the ``extra`` files (pairs of path and JSON-able data, e.g. a MIDI
    report) appear together or not at all (:func:`atomic_outputs`); nothing
    is overwritten unless ``overwrite``.
    """
    import soundfile as sf
    integer(seed, "seed", 0, MAX_SEED, what="dither seed")
    p = check_target(out, overwrite)
    if isinstance(samples, Spool):
        n = samples.frames - start if frames is None else min(int(frames), samples.frames - start)
        channels = samples.channels
        pieces = lambda: samples.blocks(n, start)            # noqa: E731
    else:
        x = np.asarray(samples, dtype=float)
        n, channels = x.shape[0], (x.shape[1] if x.ndim == 2 else 1)
        pieces = lambda: iter((x,))                          # noqa: E731
    qz = Quantizer(subtype, seed=seed, total=n * channels)
    meta = dict(info or {})

    def w_wav(tmp):
        with sf.SoundFile(tmp, "w", samplerate=fs, channels=channels, subtype=subtype,
                          format="WAV") as f:
            for b in pieces():
                f.write(qz.block(b))
        meta.update({"wav": p.name, "subtype": subtype,
                     "clipped_samples": qz.clipped if subtype != "FLOAT" else 0,
                     "over_full_scale_samples": qz.over,
                     "dither": "TPDF +-1 LSB" if subtype == "PCM_16" else "none",
                     "dither_seed": seed if subtype == "PCM_16" else None})

    targets, writers = [p, sidecar_path(p)], [w_wav, json_writer(meta)]
    for path, obj in extra:
        targets.append(Path(path))
        writers.append(json_writer(obj))
    atomic_outputs(targets, writers, overwrite=overwrite)
    return meta


def json_writer(obj) -> Callable[[str], None]:
    """A writer for :func:`atomic_outputs`: ``obj`` as indented JSON (non-finite -> null)."""
    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(_jsonable(obj), f, indent=1, allow_nan=True)
            f.write("\n")
    return w


MAX_QUIET_GAIN_DB = 60.0         # a normalisation gain above this is reported (a nearly silent note)


def output_gain(peak_raw: float, normalize: float | None, gain: float | None = None) -> float:
    """The gain in dB of the output policy: a fixed ``gain``, or ``normalize`` (a sample
    peak in dBFS) over the raw peak, else 0.  An all-zero signal and a normalisation
    gain above MAX_QUIET_GAIN_DB are reported as BowsynthWarnings, not hidden."""
    if gain is not None:
        g_db = float(gain)
    elif normalize is not None:
        g_db = (normalize - db(peak_raw)) if peak_raw > 0 else 0.0
    else:
        g_db = 0.0
    if peak_raw == 0.0:
        warnings.warn("the output is all zero (silent): the bow never set the string moving "
                      "(check v0, the force and the position)", BowsynthWarning, stacklevel=3)
    elif gain is None and normalize is not None and g_db > MAX_QUIET_GAIN_DB:
        warnings.warn(f"normalising to {normalize:g} dBFS takes a gain of {g_db:+.1f} dB (raw peak "
                      f"{peak_raw:.3g}): the signal is nearly silent (check v0, the force and the "
                      "position)", BowsynthWarning, stacklevel=3)
    return g_db


def db(x: float) -> float:
    """20 log10 x (-inf at 0): a level in dB."""
    return 20.0 * math.log10(x) if x > 0 else -math.inf


def apply_gain(y: np.ndarray, g_db: float) -> np.ndarray:
    """y * 10^(g_db/20), without overflow for the gains a subnormal peak needs."""
    if g_db < 6000.0:
        return y * 10.0 ** (g_db / 20.0)
    return y * 10.0 ** (g_db / 40.0) * 10.0 ** (g_db / 40.0)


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
