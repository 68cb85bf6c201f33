"""What a recording says about itself: who wrote it (``writer``) and how the run ended (``summary``).

Both are static JSON text documents. ``writer`` is logged when the recording opens: the recording format
(:data:`FORMAT`, raised when a change would mislead an older reader), the vservo-sim and rerun-sdk versions,
and the feature labels in the order of ``s``.
``summary`` is logged by :meth:`~vservo_sim.record.Recorder.close` when the caller gives the run's summary:
a recording holds its summary only when it was closed, so replay can tell a finished file from a cut one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np
import rerun as rr

from .errors import RecordingError

#: Entity of the writer's versions (static JSON).
WRITER = "writer"
#: Entity of the run summary given to ``close`` (static JSON).
SUMMARY = "summary"
#: Version of what this package writes into a recording (entities, their meaning): a reader refuses newer ones.
FORMAT = 1


def writer_info(labels: list[str] | tuple[str, ...] = ()) -> dict[str, Any]:
    """The ``writer`` document: recording format, vservo-sim and rerun-sdk versions, and the feature labels
    in the order of ``s`` (the order in which a reader lists the ``plots/error/<label>`` series)."""
    from .. import __version__

    return {"format": FORMAT, "vservo_sim": __version__, "rerun_sdk": rr.__version__, "labels": list(labels)}


def _plain(x: Any, where: str) -> Any:
    """``x`` as plain JSON values: numpy scalars and arrays, tuples and paths converted, NaN and infinities
    as ``None`` (strict JSON has no such numbers)."""
    if isinstance(x, Mapping):
        return {str(k): _plain(v, f"{where}.{k}") for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(x)]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, PurePath):
        return str(x)
    raise RecordingError(f"summary: {where} is a {type(x).__name__}, which has no JSON form")


def strict_json(doc: Mapping[str, Any]) -> str:
    """``doc`` as strict JSON text (no NaN or Infinity), indented.

    Raises:
        RecordingError: a value that has no JSON form (an object, a set).
    """
    if not isinstance(doc, Mapping):
        raise RecordingError(f"summary: expected a mapping, got a {type(doc).__name__}")
    return json.dumps(_plain(doc, "summary"), indent=2, allow_nan=False)


def log_json(rec: rr.RecordingStream, entity: str, text: str) -> None:
    """Log JSON ``text`` statically at ``entity``, as a text document the viewer shows."""
    rec.log(entity, rr.TextDocument(text, media_type=rr.MediaType.TEXT), static=True)
