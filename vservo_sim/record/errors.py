"""The one error of the recording: bad input to a :class:`~vservo_sim.record.Recorder`, or a worker failure."""

from __future__ import annotations

__all__ = ["RecordingError"]


class RecordingError(ValueError):
    """Input that cannot be recorded (wrong sizes, an image of the wrong shape, a closed recorder), or a
    failure of the recording worker."""
