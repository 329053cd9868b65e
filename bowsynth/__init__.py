"""bowsynth: bowed-string synthesis from the reduced order model of Szalai's
piecewise-smooth string, with sample-exact stick/slip switching.

Public entry points: :func:`render` (a bowed note as audio, from a preset),
:func:`render_midi` (a MIDI file as a bowed-string performance, with a per-note report),
:func:`simulate` and :class:`Voice` (the engine, dimensionless),
:mod:`bowsynth.theory` (the paper's closed forms, corrected),
:mod:`bowsynth.friction` (friction laws and the contact problem),
:mod:`bowsynth.reference` (independent reference solvers).
"""
from .audio import render
from .engine import Result, Voice, simulate
from .errors import BowsynthError, InputFileError, InstabilityError, ParameterError
from .midi import render_midi
from .params import StringParams

__version__ = "0.1.0"

__all__ = ["BowsynthError", "InputFileError", "InstabilityError", "ParameterError", "Result",
           "StringParams", "Voice", "render", "render_midi", "simulate"]
