"""What a recording says about itself: who wrote it (``writer``) and how the run ended (``summary``).

Both are static JSON text documents. ``writer`` is logged when the recording opens: the recording format
(:data:`FORMAT`, raised when a change would mislead an older reader), the vservo-sim and rerun-sdk versions,
and the feature labels in the order of ``s``.
``summary`` is logged by :meth:`~vservo_sim.record.Recorder.close` when the caller gives the run's summary:
a recording holds its summary only when it was closed, so replay can tell a finished file from a cut one.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import rerun as rr

from ..files import json_text
from .entities import SUMMARY_ENTITY, WRITER_ENTITY
from .errors import RecordingError

__all__ = ["FORMAT", "SUMMARY_ENTITY", "WRITER_ENTITY", "writer_info", "recording_json", "log_json"]
#: Version of what this package writes into a recording (entities, their meaning): a reader refuses newer ones.
FORMAT = 1


def writer_info(labels: list[str] | tuple[str, ...] = ()) -> dict[str, Any]:
    """The ``writer`` document: recording format, vservo-sim and rerun-sdk versions, and the feature labels
    in the order of ``s`` (the order in which a reader lists the ``plots/error/<label>`` series)."""
    from .. import __version__

    return {"format": FORMAT, "vservo_sim": __version__, "rerun_sdk": rr.__version__, "labels": list(labels)}


def recording_json(doc: Mapping[str, Any]) -> str:
    """``doc`` as strict JSON text (no NaN or Infinity: they become ``null``), indented
    (:func:`vservo_sim.files.json_text`).

    Raises:
        RecordingError: not a mapping, or a value that has no JSON form (an object, a set).
    """
    try:
        return json_text(doc, where="summary")
    except TypeError as exc:
        raise RecordingError(f"summary: {exc}") from exc


def log_json(rec: rr.RecordingStream, entity: str, text: str) -> None:
    """Log JSON ``text`` statically at ``entity``, as a text document the viewer shows."""
    rec.log(entity, rr.TextDocument(text, media_type=rr.MediaType.TEXT), static=True)
