"""The instruments of a MIDI performance: their strings and the reach of a hand.

Plain data, without the engine, so that the command line (``bowsynth midi --help``,
``bowsynth presets``) starts without loading numba.
"""
from __future__ import annotations

import math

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


def key_of(f_hz: float) -> float:
    """MIDI key (A4 = 69 = 440 Hz, fractional) of a frequency."""
    return 69.0 + 12.0 * math.log2(f_hz / 440.0)
