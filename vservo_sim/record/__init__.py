"""Rerun recording of a run, laid out like the paper's Figure 6, and reading it back.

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

Cost on the control loop: :meth:`Recorder.log_step` only checks and copies its inputs into a batch; the
batch goes to the writer at each view step (``Recorder(view_every=k)``, default :data:`VIEW_EVERY` = 8).
The writer runs in the recording's own process by default (``worker="process"``, :mod:`.child`: the batch
is pickled in the caller, the image out of band, and a sender thread writes it to a pipe), at a lower
priority, so that it takes the cores the renderer and the loop's single-threaded parts leave idle and never
holds the caller's interpreter lock; ``worker="thread"`` runs it on a thread of the caller's process,
``"inline"`` inside the calls. The writer draws the features, encodes the JPEG and buffers every series; the
buffers go to the file as columns (``send_columns``) every :data:`FLUSH_EVERY` steps and at
:meth:`Recorder.close`, which hands over what is left and finishes the file. Batches are numbered and handled
in order, so the content does not depend on timing (``tests/test_record.py`` compares every worker with the
inline writer); a full queue blocks the caller rather than dropping a step. A failure of the writer is raised
as :class:`RecordingError` by a later ``log_*`` call or by ``close``. ``close`` is safe after an exception
raised in the caller's thread in the middle of a ``log_*`` call (the batch is handed over again, and written
once), safe twice, and bounded in time when the worker died or hangs. A recording process ignores SIGINT and
SIGTERM (a terminal's Ctrl-C reaches the process group: the caller closes), and finishes the file when its
caller dies without closing (without a summary: replay calls it incomplete).

Each step's cost is constant: the series are buffered and written in blocks, and the camera path drawn
at a step has at most ``writer.MAX_PATH_VERTICES + 1`` vertices however long the run. The series and the
camera pose are logged at every step; the view (the camera image, the features drawn on it, the camera and
robot paths, the robot's links) at one step in ``view_every`` and at the last step: the view is most of the
writer's work, JPEG encoding first, and on a machine without a GPU that work competes with the renderer
(llvmpipe renders on every core). ``benchmarks/bench_loop.py --workers process thread`` times the rendered
UR5 loop recorded by each worker beside the same loop unrecorded, in alternated rounds. There is no
coordination between the camera and the recorder and no process-wide state: every recorder owns its sink,
worker and stream, and two can record at once.

The public API is re-exported here; tuning constants are read where they are used (``writer.FLUSH_EVERY``,
``sinks.QUEUE_BATCHES``, ``sinks.CLOSE_TIMEOUT``), so that is where a test patches them (for the thread and
inline writers: a recording process has its own copy of the modules).

Modules: :mod:`.recorder` (the caller side and its batches), :mod:`.sinks` (inline and thread writers),
:mod:`.child` (the recording process), :mod:`.scene` (opening a file: the static scene and blueprint),
:mod:`.items` (what is handed over), :mod:`.writer` (drawings, JPEG, buffered series), :mod:`.columns`
(buffers as Rerun columns),
:mod:`.entities` (shared entity paths), :mod:`.metadata` (the ``writer`` and ``summary`` documents),
:mod:`.layout` (the blueprint), :mod:`.reader` (reading back: what ``vservo-sim replay`` and the report read),
:mod:`.errors`. The ``replay`` command is :mod:`vservo_sim.app.commands.replay`.
"""

from __future__ import annotations

from .entities import IMAGE, TWIST_LABELS
from .errors import RecordingError
from .layout import blueprint
from .metadata import FORMAT, SUMMARY_ENTITY, WRITER_ENTITY
from .reader import (
    EntitySummary,
    RecordingSummary,
    format_summary,
    incomplete_message,
    read_scalars,
    summarize,
)
from .recorder import DEFAULT_INTRINSICS, VIEW_EVERY, WORKERS, Recorder
from .sinks import CLOSE_TIMEOUT, QUEUE_BATCHES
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
    "blueprint",
    "DEFAULT_INTRINSICS",
    "CLOSE_TIMEOUT",
    "VIEW_EVERY",
    "WORKERS",
    "FORMAT",
    "SUMMARY_ENTITY",
    "WRITER_ENTITY",
    "FLUSH_EVERY",
    "IMAGE",
    "QUEUE_BATCHES",
    "TWIST_LABELS",
]
