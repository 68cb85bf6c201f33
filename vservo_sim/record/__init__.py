"""Rerun recording of a run, laid out like the paper's Figure 6, and the ``vservo-sim replay`` command.

A recording (one ``.rrd`` file, written offline) holds, on the timelines ``iteration`` (sequence) and
``time`` (duration):

- ``writer`` (static JSON): the recording format and the vservo-sim and rerun-sdk versions that wrote it;
- ``summary`` (static JSON): the run's summary, given to :meth:`Recorder.close` (``close(summary)``) when the
  run has ended, however it ended (``status = "interrupted"`` after a signal). Only a closed recording holds
  one, and a closed recording has Rerun's footer: replay calls a file without either incomplete;
- ``phase`` (a text row per transition, :meth:`Recorder.log_phase`): the phase or task changes, marked on the
  report's time plots;
- ``world/targets/<k>_<kind>``: the target primitives in world coordinates (static);
- ``world/camera``: the camera pose ``wMc`` (with its axes); ``world/camera/image``: its pinhole (frustum,
  RDF = our x right, y down, z forward), the JPEG image and the current / desired / true features drawn in
  pixels; ``world/camera_start``: the initial frustum; ``world/camera_path``: the path of the camera centre;
- ``world/robot/base_path``: the path of the robot's first link (the cart's chassis: the cart's path);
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
next ``log_*`` call or by ``close``. ``close`` is safe after an exception raised in the caller's thread in
the middle of a ``log_*`` call, safe twice, and bounded in time when the worker died or hangs.

Each step's cost is constant: the series are buffered and written in blocks, and the camera path drawn
at a step has at most ``writer.MAX_PATH_VERTICES + 1`` vertices however long the run. Only one camera image
in ``Recorder(image_every=k)`` (default :data:`~.recorder.IMAGE_EVERY` = 4) is JPEG-encoded, plus the
run's last: encoding is most of the worker's CPU time, and on a machine without a GPU it competes with the
renderer (llvmpipe renders on every core). With k = 4 the rendered UR5 loop recorded costs what it costs
unrecorded (``benchmarks/bench_loop.py``, 5 alternated rounds, recorded / unrecorded per round: 0.98, against
1.43 with k = 1), with no coordination between the camera and the recorder and no process-wide state: every
recorder owns its queue, worker and stream, and two can record at once.

The public API is re-exported here; tuning constants are read where they are used (``writer.FLUSH_EVERY``,
``recorder.QUEUE_STEPS``), so that is where a test patches them.

Modules: :mod:`.recorder` (the caller side, the queue and the static scene), :mod:`.items` (what is queued),
:mod:`.writer` (the worker: drawings, JPEG, buffered series), :mod:`.columns` (buffers as Rerun columns),
:mod:`.entities` (shared entity paths), :mod:`.metadata` (the ``writer`` and ``summary`` documents),
:mod:`.layout` (the blueprint), :mod:`.replay` (reading back and ``vservo-sim replay``), :mod:`.errors`.
"""

from __future__ import annotations

from .entities import IMAGE, TWIST_LABELS
from .errors import RecordingError
from .layout import blueprint
from .metadata import FORMAT, SUMMARY, WRITER, strict_json
from .recorder import CLOSE_TIMEOUT, DEFAULT_INTRINSICS, IMAGE_EVERY, QUEUE_STEPS, Recorder
from .replay import (
    EntitySummary,
    RecordingSummary,
    cmd_replay,
    format_summary,
    incomplete_message,
    read_scalars,
    summarize,
)
from .writer import FLUSH_EVERY

__all__ = [
    "Recorder",
    "RecordingError",
    "RecordingSummary",
    "EntitySummary",
    "summarize",
    "format_summary",
    "incomplete_message",
    "read_scalars",
    "cmd_replay",
    "blueprint",
    "DEFAULT_INTRINSICS",
    "CLOSE_TIMEOUT",
    "IMAGE_EVERY",
    "FORMAT",
    "SUMMARY",
    "WRITER",
    "strict_json",
    "FLUSH_EVERY",
    "IMAGE",
    "QUEUE_STEPS",
    "TWIST_LABELS",
]
