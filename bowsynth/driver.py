"""The one render driver: control sources -> voices -> mixing -> decimation -> post.

A *source* renders blocks of the internal rate (``fs * os``): it evaluates its
controls, advances its voices and mixes them to ``channels`` rows
(``source.block(n) -> ndarray (channels, n)``).  The :class:`Driver` feeds
every row through its decimator and the optional streaming post-filter
(``post(y) -> y`` at ``fs``).  ``bowsynth render`` runs one
:class:`NoteSource` (one voice, one :class:`~bowsynth.controls.ControlSet`)
through the aligned :class:`~bowsynth.dsp.Decimator`;
``bowsynth midi`` runs the :class:`~bowsynth.stream.Performer` (a voice per
string) through the causal :class:`~bowsynth.dsp.FirDecimator` inside
:class:`~bowsynth.stream.MidiStream`.
"""
from __future__ import annotations

import time
from typing import Callable, Sequence

import numpy as np

from .engine import CONTROL_ROWS

_SIG_ROW = {"contact_velocity": 0, "friction": 1, "bridge_force": 2}


class Driver:
    """Decimate and post-filter the blocks of a source.

    Parameters
    ----------
    source : object with ``channels`` and ``block(n) -> (channels, n)``
    decimators : one per channel (``process(x) -> y``, ``flush()`` optional),
        or one multichannel decimator (``process((channels, n)) -> (channels, m)``)
    post : callable ``(channels, m) -> (k, m)``, optional
    """

    def __init__(self, source, decimators, post: Callable | None = None):
        self.source = source
        self.decimators = decimators
        self.post = post

    def _decimate(self, x: np.ndarray) -> np.ndarray:
        if isinstance(self.decimators, Sequence):
            return np.stack([d.process(x[c]) for c, d in enumerate(self.decimators)])
        return self.decimators.process(x)

    def step(self, n_internal: int) -> np.ndarray:
        """Render ``n_internal`` internal samples; return what the decimators release."""
        y = self._decimate(self.source.block(n_internal))
        return self.post(y) if self.post is not None else y

    def flush(self) -> np.ndarray:
        """The samples the aligned decimators still hold (their input ends with zeros)."""
        y = np.stack([d.flush() for d in self.decimators])
        return self.post(y) if self.post is not None else y

    def blocks(self, n_internal: int, block: int,
               progress: Callable[[float], None] | None = None):
        """Render ``n_internal`` samples in blocks of ``block``; yield every output piece,
        the flush included (constant memory: nothing is kept)."""
        for start in range(0, n_internal, block):
            n = min(block, n_internal - start)
            yield self.step(n)
            if progress is not None:
                progress((start + n) / n_internal)
        yield self.flush()

    def run(self, n_internal: int, block: int,
            progress: Callable[[float], None] | None = None) -> np.ndarray:
        """Render ``n_internal`` samples in blocks of ``block``; every output, flush included."""
        return np.concatenate(list(self.blocks(n_internal, block, progress)), axis=1)


class NoteSource:
    """One voice driven by a :class:`~bowsynth.controls.ControlSet` (``bowsynth render``).

    ``output`` picks the signal (``bridge_force``, ``contact_velocity`` or
    ``friction``, the last times the mu row), ``scale`` converts it to
    physical units.  Counts the engine's events and releases and the time
    spent in the engine; keeps the events when ``keep_events``.  A band-limited
    bridge force (the voice's ``latency`` > 0) is aligned: the first block runs
    ``latency`` samples further and drops as many from its start.
    """

    channels = 1

    def __init__(self, voice, controls, output: str, scale: float, *, keep_events: bool = False):
        self.voice, self.ctl, self.output, self.scale = voice, controls, output, scale
        self.keep_events = keep_events
        self.pos = 0
        self.n_events = 0
        self.n_slips = 0
        self.t_engine = 0.0
        self.events = []
        self.lag = voice.latency if output == "bridge_force" else 0

    def block(self, n: int) -> np.ndarray:
        skip = self.lag if self.pos == 0 else 0
        n += skip
        rows = self.ctl.block(self.pos, n, self.voice.constant_controls(n))
        t0 = time.perf_counter()
        sig, ev = self.voice.process(n, rows)
        self.t_engine += time.perf_counter() - t0
        x = sig[_SIG_ROW[self.output]][skip:] * self.scale
        if self.output == "friction":
            x = x * rows[CONTROL_ROWS["mu"]]
        self.n_events += ev.size
        self.n_slips += int(np.count_nonzero(ev["kind"] == "slip"))
        if self.keep_events:
            self.events.append(ev)
        self.pos += n
        return x[None, :]
