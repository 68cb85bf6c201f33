"""The one error of the recording: bad input to a :class:`~vservo_sim.record.Recorder`, or a worker failure.
Defined with the library's errors (:mod:`vservo_sim.errors`), where the runner finds it without Rerun."""

from __future__ import annotations

from ..errors import RecordingError

__all__ = ["RecordingError"]
