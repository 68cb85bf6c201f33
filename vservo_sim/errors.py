"""Exceptions shared across the package."""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """A problem with what the user asked for (a bad file, an unknown name): printed as one line by the
    ``vservo-sim`` command, which then exits with status 2."""
