"""The one exception hierarchy of bowsynth.

Every failure a user can cause is a :class:`BowsynthError`; the command line
prints its message as one line and exits with status 2.  Anything else is an
internal error (exit 1, the traceback with ``--debug``).
"""


class BowsynthError(Exception):
    """Base class of every error bowsynth raises on purpose."""


class ParameterError(BowsynthError, ValueError):
    """A parameter is missing, of the wrong type or out of its valid range."""


class InputFileError(BowsynthError):
    """A preset, control or MIDI file cannot be used; the message names the file."""


class OutputFileError(ParameterError):
    """An output path cannot be written (folder missing or not writable, a name too long,
    a file, folder or symlink in the way); the message names the path.  A ParameterError
    too: the path is a bad argument, found before any work is done."""


class InstabilityError(BowsynthError, FloatingPointError):
    """The state became non-finite, or a run needs unbounded work; the message names the
    block and the parameters."""


class BowsynthWarning(UserWarning):
    """Something valid but probably unintended (a huge normalisation gain, an all-zero
    output, a cache folder that cannot be written); the command line prints it as one
    ``bowsynth: warning:`` line."""
