"""bowsynth: bowed-string synthesis from the reduced order model of Szalai's
piecewise-smooth string, with sample-exact stick/slip switching.

Public entry points: :func:`render` (a bowed note as audio, from a preset),
:func:`render_midi` (a MIDI file as a bowed-string performance, with a per-note report),
:func:`simulate` and :class:`Voice` (the engine, dimensionless),
:mod:`bowsynth.theory` (the paper's closed forms, corrected),
:mod:`bowsynth.friction` (friction laws and the contact problem),
:mod:`bowsynth.reference` (independent reference solvers).

The engine (numpy, scipy, numba) is imported on first use of these names, so
``import bowsynth.cli`` is quick and the command line can report a Ctrl-C
during start-up as one line.
"""
from .errors import (BowsynthError, BowsynthWarning, InputFileError, InstabilityError,
                     OutputFileError, ParameterError)

__version__ = "0.1.0"

_LAZY = {"render": "audio", "Result": "engine", "Voice": "engine", "simulate": "engine",
         "StringParams": "params", "render_midi": "midi"}

__all__ = ["BowsynthError", "BowsynthWarning", "InputFileError", "InstabilityError",
           "OutputFileError", "ParameterError", "Result", "StringParams", "Voice", "render",
           "render_midi", "simulate"]


def __getattr__(name):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bowsynth' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
