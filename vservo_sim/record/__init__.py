"""Rerun recording of a run, laid out like the paper's Figure 6, and the ``vservo-sim replay`` command.

A recording (one ``.rrd`` file, written offline) holds, on the timelines ``iteration`` (sequence) and
``time`` (duration):

- ``world/targets/<k>_<kind>``: the target primitives in world coordinates (static);
- ``world/camera``: the camera pose ``wMc`` (with its axes); ``world/camera/image``: its pinhole (frustum,
  RDF = our x right, y down, z forward), the JPEG image and the current / desired / true features drawn in
  pixels; ``world/camera_start``: the initial frustum; ``world/camera_path``: the path of the camera centre;
- ``world/robot/<link>``: link frames (with their axes), ``world/robot/skeleton`` and ``world/robot/joints``:
  a stick figure through the link origins, when the runner gives them (:meth:`Recorder.log_robot`);
- ``plots/error/<label>`` (``s_i - s_di``), ``plots/error_norm`` (``||s - s_d||``), ``plots/T_S/<vx..wz>``,
  ``plots/extra/<name>`` (any extra scalars: ``qdot/<j>``, ``cond_J``, ...),
  ``plots/measurement_error/<label>`` (``s - s_true``).

Figure 6 of the paper shows top the 3D scene, middle the image, bottom the three plots: the blueprint sent
with the recording does the same, with the joint velocities and ``cond(J)`` in tabs beside ``T_S``.

Cost on the control loop: :meth:`Recorder.log_step` only checks and copies its inputs (the image buffer
included) into a bounded queue. A worker thread draws the features, encodes the JPEG (``cv2.imencode``
releases the GIL) and buffers every series; the buffers go to the file as columns (``send_columns``) every
:data:`FLUSH_EVERY` steps and at :meth:`Recorder.close`, which drains the queue and finishes the file. The
queue is processed in order, so the content does not depend on thread timing; a full queue blocks the
caller rather than dropping a frame. A failure in the worker is raised as :class:`RecordingError` by the
next ``log_*`` call or by ``close``.

The package keeps the namespace of the former single module: every name below is re-exported, and a name
set on the package (``monkeypatch.setattr(record, "FLUSH_EVERY", 5)``, ``record._Writer`` patched in a
test) is set in every submodule that holds the same object, so the patch reaches the code that reads it.

Modules: :mod:`.recorder` (the caller side, the queue and the static scene), :mod:`.items` (what is queued),
:mod:`.writer` (the worker: drawings, JPEG, buffered series), :mod:`.columns` (buffers as Rerun columns),
:mod:`.entities` (shared entity paths), :mod:`.layout` (the blueprint), :mod:`.replay` (reading back and
``vservo-sim replay``), :mod:`.errors`.
"""

from __future__ import annotations

import sys
import types

from . import columns, entities, errors, items, layout, recorder, replay, writer
from .columns import Index as Index
from .columns import Send as Send
from .columns import _Buffer as _Buffer
from .columns import _joints_columns as _joints_columns
from .columns import _jpeg_columns as _jpeg_columns
from .columns import _points2d_columns as _points2d_columns
from .columns import _send_one as _send_one
from .columns import _send_scalars as _send_scalars
from .columns import _send_transforms as _send_transforms
from .columns import _strips2d_columns as _strips2d_columns
from .columns import _strips3d_columns as _strips3d_columns
from .entities import AXIS_LENGTH as AXIS_LENGTH
from .entities import IMAGE as IMAGE
from .entities import TWIST_LABELS as TWIST_LABELS
from .entities import _entity_part as _entity_part
from .errors import RecordingError
from .items import _STOP as _STOP
from .items import _describe as _describe
from .items import _Links as _Links
from .items import _Series as _Series
from .items import _Step as _Step
from .layout import blueprint
from .recorder import CURRENT_COLOR as CURRENT_COLOR
from .recorder import DEFAULT_INTRINSICS, Recorder
from .recorder import DESIRED_COLOR as DESIRED_COLOR
from .recorder import DRAWINGS as DRAWINGS
from .recorder import PATH_COLOR as PATH_COLOR
from .recorder import QUEUE_STEPS as QUEUE_STEPS
from .recorder import ROBOT_COLOR as ROBOT_COLOR
from .recorder import TARGET_COLOR as TARGET_COLOR
from .recorder import TRUE_COLOR as TRUE_COLOR
from .recorder import TWIST_COLORS as TWIST_COLORS
from .recorder import log as log
from .replay import EntitySummary, RecordingSummary, cmd_replay, format_summary, read_scalars, summarize
from .replay import _store as _store
from .writer import FLUSH_EVERY as FLUSH_EVERY
from .writer import MAX_PATH_VERTICES as MAX_PATH_VERTICES
from .writer import _work as _work
from .writer import _Writer as _Writer

__all__ = [
    "Recorder",
    "RecordingError",
    "RecordingSummary",
    "EntitySummary",
    "summarize",
    "format_summary",
    "read_scalars",
    "cmd_replay",
    "blueprint",
    "DEFAULT_INTRINSICS",
]

_SUBMODULES = (columns, entities, errors, items, layout, recorder, replay, writer)
_MISSING = object()


class _Package(types.ModuleType):
    """The package module: setting a re-exported name also sets it where a submodule holds the same object."""

    def __setattr__(self, name: str, value: object) -> None:
        old = self.__dict__.get(name, _MISSING)
        if old is not _MISSING and not isinstance(old, types.ModuleType):
            for module in _SUBMODULES:
                if module.__dict__.get(name, _MISSING) is old:
                    setattr(module, name, value)
        super().__setattr__(name, value)

    def __delattr__(self, name: str) -> None:
        old = self.__dict__.get(name, _MISSING)
        if old is not _MISSING and not isinstance(old, types.ModuleType):
            for module in _SUBMODULES:
                if module.__dict__.get(name, _MISSING) is old:
                    delattr(module, name)
        super().__delattr__(name)


sys.modules[__name__].__class__ = _Package
