"""The library's own errors. Only the ``vservo-sim`` command maps them to exit statuses (docs/design.md)."""

from __future__ import annotations

__all__ = ["VservoError", "InputError", "OutputPathError", "UserError"]


class VservoError(Exception):
    """Base of every error vservo-sim raises on purpose."""


class InputError(VservoError, ValueError):
    """What the user gave is wrong (a scenario file, a name, a path, an argument): the message is one line
    that names the file or key; ``vservo-sim`` prints it and exits with status 2."""


class OutputPathError(InputError):
    """An output path (``--out``, ``--rrd``, ``--report``) cannot be written; found before the run starts."""


#: The former name of :class:`InputError`.
UserError = InputError
