"""The library's own errors. Only the ``vservo-sim`` command maps them to exit statuses (docs/design.md)."""

from __future__ import annotations

__all__ = ["VservoError", "InputError", "OutputPathError", "OutputWriteError", "RecordingError"]


class VservoError(Exception):
    """Base of every error vservo-sim raises on purpose."""


class InputError(VservoError, ValueError):
    """What the user gave is wrong (a scenario file, a name, a path, an argument): the message is one line
    that names the file or key; ``vservo-sim`` prints it and exits with status 2."""


class OutputPathError(InputError):
    """An output path (``--out``, ``--rrd``, ``--report``) cannot be written; found before the run starts."""


class OutputWriteError(OutputPathError):
    """An output could not be written once the run had ended (a full disk, a folder removed meanwhile): the
    message names the file and the reason; the outputs written before it are whole, and none is left half
    written."""


class RecordingError(VservoError, ValueError):
    """Input that cannot be recorded (wrong sizes, an image of the wrong shape, a closed recorder), or a
    failure of the recording worker (:mod:`vservo_sim.record`). A run whose recorder fails ends with status
    ``error`` and says so."""
