"""The caller side of a recording: :class:`Recorder` checks and copies each step and hands it to a sink
(:mod:`.sinks`): the recording's own process (:mod:`.child`, the default), a worker thread, or inline."""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..features import Feature, FeatureSet
from ..geometry import as_matrix
from ..pinhole.intrinsics import Intrinsics
from .errors import RecordingError
from .items import _Batch, _Links, _Phase, _Series, _Step, _View
from .metadata import recording_json
from .scene import Opening, open_stream
from .sinks import InlineSink, Sink, ThreadSink

log = logging.getLogger(__package__)

#: The image plane used for drawing features when the run gives no intrinsics (ideal mode).
DEFAULT_INTRINSICS = Intrinsics.from_fovy(60.0, 640, 480)
#: Default of ``Recorder(view_every=...)``: the view (the camera image, the features drawn on it, the camera
#: and robot paths, the robot's links) is logged at one step in this many (at 25 Hz, about 3 per second of the
#: run), and at the run's last step always; the series and the camera pose at every step. The view is most of
#: the writer's work (about 2.5 ms of CPU each, in the recording's process), and on a 2-core machine that work
#: slows the loop even from the other core: ``benchmarks/bench_loop.py`` measured the recorded loop at
#: 1.22-1.24x rendering alone with a view in 4, 1.19-1.24x with a view in 8, 0.01-0.03 less in alternated runs
#: (the unrecorded loop 1.15-1.20x).
VIEW_EVERY = 8
#: Where the writer runs (``Recorder(worker=...)``).
WORKERS = ("process", "thread", "inline")
Worker = Literal["process", "thread", "inline"]
#: The default worker: the recording's own process where pipes can be handed to a child (POSIX), else a thread.
DEFAULT_WORKER: Worker = "process" if os.name == "posix" else "thread"


class Recorder:
    """Write a run to a Rerun file: the static scene and blueprint now, then one :meth:`log_step` per period.

    Args:
        path: the ``.rrd`` file to write (its folder is created).
        scenario_name: recorded as the recording's name and in ``scenario``.
        features: the feature set; its ``labels`` name the error series, its ``slices`` split ``s``.
        targets: the 3D primitives, drawn in the world (``wMo`` times their object-frame geometry).
        intrinsics: the camera; ``None`` uses :data:`DEFAULT_INTRINSICS` (640x480, fovy 60 deg).
        believed_intrinsics: the intrinsics the controller reads the image with, when they differ from the
            camera's (``[perturbations]``): the current and desired features are drawn through them, so that
            they lie where they were measured; the true features through ``intrinsics``. Default: the same.
        wMo: pose of the object frame in the world.
        jpeg_quality: JPEG quality of logged images.
        image_plane_distance: depth (m) at which the frustum's image plane is drawn in 3D.
        view_every: log the view (image, drawn features, paths, robot links) at one step in this many (the
            first included), and at the last step at :meth:`close`; 1 logs it at every step. The series
            (errors, ``T_S``, extras) and the camera pose are logged at every step.
        worker: where the drawing, encoding and writing happen, with the same content: ``"process"`` (the
            default on POSIX systems) in the recording's own process at a lower priority (:mod:`.child`: the
            control loop only pickles its batches), ``"thread"`` on a worker thread of this process,
            ``"inline"`` inside the ``log_*`` calls.
        qdot_names: what each joint velocity of the steps' ``scalars`` is, with its unit (``"v (m/s)"``): the
            names of the ``qdot`` series.
        room: the scene's fixed boxes and planes (:func:`vservo_sim.sim.room.room_boxes`), drawn in the world.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        scenario_name: str,
        features: FeatureSet,
        targets: Sequence[Feature],
        intrinsics: Intrinsics | None,
        wMo: np.ndarray,
        believed_intrinsics: Intrinsics | None = None,
        jpeg_quality: int = 85,
        image_plane_distance: float = 0.1,
        view_every: int = VIEW_EVERY,
        worker: Worker = DEFAULT_WORKER,
        qdot_names: Sequence[str] | None = None,
        room: Sequence[dict] | None = None,
    ) -> None:
        if not 1 <= int(jpeg_quality) <= 100:
            raise RecordingError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
        if int(view_every) < 1:
            raise RecordingError(f"view_every must be a positive integer, got {view_every}")
        if worker not in WORKERS:
            raise RecordingError(f"worker must be one of {', '.join(WORKERS)}, got {worker!r}")
        self.view_every = int(view_every)
        self.worker = worker
        self._held: _Step | None = None  # the latest step when not a view step: its view is logged at close
        self._held_buffer: np.ndarray | None = None  # the held step's image is copied here (no allocation per step)
        self._held_image: np.ndarray | None = None  # that buffer, the caller's array (copy_image=False), or None
        self._held_links: _Links | None = None  # the robot's links at the latest step
        self._batch: list = []  # items not yet handed to the sink
        self._batch_seq = 0  # the number of the next batch
        self._view_due = False  # a view step logged deferred waits in the batch for hand_over()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.features = features
        self.K = intrinsics if intrinsics is not None else DEFAULT_INTRINSICS
        self._steps = 0
        self._closed = False  # no more log_* calls
        self._finished = False  # the file has its footer
        self._failure: tuple[str, Exception] | None = None
        self._reported = False
        opening = Opening(
            path=self.path, recording_id=f"{scenario_name}-{os.getpid()}-{id(self):x}", scenario_name=scenario_name,
            features=features, targets=list(targets), K=self.K, K_believed=believed_intrinsics,
            wMo=as_matrix(wMo).copy(),
            jpeg_quality=int(jpeg_quality), image_plane_distance=float(image_plane_distance),
            qdot_names=tuple(qdot_names or ()), room=tuple(room or ()),
        )  # fmt: skip
        self._sink: Sink
        if worker == "process":
            from .child import ProcessSink

            self._sink = ProcessSink(opening, self._fail)
        else:
            writer = open_stream(opening)
            self._sink = ThreadSink(writer, self._fail) if worker == "thread" else InlineSink(writer, self._fail)

    # -- per step ------------------------------------------------------------------------------------------

    def _fail(self, where: str, exc: Exception) -> None:
        """Called by the sink: keep the first failure for the caller."""
        if self._failure is None:
            log.error("recording to %s failed at %s: %s", self.path, where, exc)
            self._failure = (where, exc)

    def _check(self, what: str) -> None:
        if self._failure is not None:
            self._reported = True
            where, exc = self._failure
            kind = getattr(exc, "type_name", type(exc).__name__)
            raise RecordingError(f"recording failed at {where}: {kind}: {exc}") from exc
        if self._closed:
            raise RecordingError(f"{what} on a closed Recorder")

    def _submit(self, item: _Step | _View | _Links | _Phase | _Series, *, deferred: bool = False) -> None:
        """Add ``item`` to the batch; a batching sink gets the batch at each view step (one hand-over per
        ``view_every`` steps, whatever the number of ``log_*`` calls, the image at once), or at the next
        :meth:`hand_over` when the step is ``deferred``; an inline sink gets each item at once."""
        self._batch.append(item)
        if not self._sink.batches:
            self._hand_over()
        elif isinstance(item, _Step) and item.view:
            if deferred and not self._view_due:
                self._view_due = True  # waits for hand_over()
            else:  # at once, with a previous view step that still waited, if any
                self._view_due = False
                self._hand_over()

    def hand_over(self) -> None:
        """Give the steps logged so far to the worker, if a view step among them waits (logged ``deferred``);
        otherwise nothing. The runner calls it right after each frame is rendered.

        Raises:
            RecordingError: when the worker failed or stopped.
        """
        if self._view_due and not self._closed:
            self._view_due = False
            self._hand_over()

    def _hand_over(self) -> None:
        """Give the batch to the sink. An exception raised meanwhile in this thread (a signal handler's) goes
        through and keeps the batch, which ``close`` hands over again: the writer skips a number it has had."""
        self._sink.poll()  # first: its system call then finds the interpreter lock free, before a sender wakes
        handed = self._sink.submit(_Batch(self._batch_seq, self._batch))
        self._batch_seq += 1
        self._batch = []
        if self._failure is not None:
            self._check("")
        if not handed:
            raise RecordingError(f"the recording worker of {self.path} has stopped{self._sink.stopped()}")

    def _image(self, image: np.ndarray) -> np.ndarray:
        img = np.asarray(image)
        if img.ndim not in (2, 3) or img.shape[:2] != (self.K.height, self.K.width):
            raise RecordingError(
                f"image of shape {img.shape}: expected {self.K.height}x{self.K.width} (the intrinsics' size)"
            )
        if img.ndim == 3 and img.shape[2] not in (1, 3, 4):
            raise RecordingError(f"image of shape {img.shape}: expected 1, 3 (RGB) or 4 (RGBA) channels")
        if img.ndim == 3 and img.shape[2] == 1:
            img = img[..., 0]
        if img.dtype != np.uint8:
            return np.clip(img, 0, 255).astype(np.uint8)
        return img  # checked, not copied (log_step copies what it keeps)

    def log_step(
        self,
        *,
        iteration: int,
        t: float,
        s,
        s_d,
        error,
        error_norm: float,
        T_S,
        wMc,
        image: np.ndarray | None = None,
        scalars: Mapping[str, float] | None = None,
        s_true=None,
        copy_image: bool = True,
        deferred: bool = False,
    ) -> None:
        """Log one control period: the camera, the image and features, and the time series.

        Only checks and copies its inputs; the drawing, encoding and writing happen in the worker.

        Args:
            iteration, t: the period's index and time (s).
            s, s_d, error: current and desired features and the error ``s - s_d`` (angles wrapped).
            error_norm: ``||s - s_d||``.
            T_S: the camera screw ``(v, omega)`` applied (Eq. 3).
            wMc: the camera pose in the world.
            image: the camera image (H, W, 3) RGB or (H, W) grey, uint8, of the intrinsics' size: logged at
                a view step (``view_every``), and the last one at close.
            scalars: extra series, e.g. ``{"qdot/0": ..., "cond_J": ...}``, logged under ``plots/extra``.
            s_true: the exact features when ``s`` is measured: drawn, and ``s - s_true`` plotted.
            copy_image: False when the caller hands ``image`` over: it never writes to it again (a plant's
                frame is a new array each period, :class:`~vservo_sim.sim.plant.Observation`). It is then kept
                without a copy (a 640x480 copy is about 0.07 ms here, at most steps); by default it is copied.
            deferred: True when the caller hands a view step's batch over itself, with :meth:`hand_over`, at
                the moment the worker's CPU costs it least: the runner does it right after the next frame is
                rendered, when the extraction leaves a core idle (``docs/design.md``). The batch waits at most
                until the next view step (or :meth:`close`). By default it goes at once.

        Raises:
            RecordingError: on inputs of the wrong size, after :meth:`close`, or when the worker failed.
        """
        self._check("log_step")
        n = self.features.size
        view = self._steps % self.view_every == 0
        img = None if image is None else self._image(image)
        vectors = [("s", s, n), ("s_d", s_d, n), ("error", error, n), ("T_S", T_S, 6)]
        if s_true is not None:
            vectors.append(("s_true", s_true, n))
        for name, x, k in vectors:
            if np.size(x) != k:
                raise RecordingError(f"{name}: expected {k} values, got {np.size(x)}")
        step = _Step(
            iteration=int(iteration),
            t=float(t),
            values=_Step.pack(s, s_d, error, T_S, as_matrix(wMc), s_true),  # a copy
            n=n,
            error_norm=float(error_norm),
            image=(np.array(img) if copy_image else img) if view and img is not None else None,
            scalars=tuple((str(k), float(v)) for k, v in (scalars or {}).items()),
            view=view,
        )
        self._held, self._held_links = (None if view else step), None
        self._held_image = None
        if not view and img is not None:  # kept for the last step's view
            if not copy_image:
                self._held_image = img
            else:
                if self._held_buffer is None or self._held_buffer.shape != img.shape:
                    self._held_buffer = np.empty_like(img)
                np.copyto(self._held_buffer, img)
                self._held_image = self._held_buffer
        self._submit(step, deferred=deferred)
        self._steps += 1

    def log_robot(self, link_poses: Mapping[str, np.ndarray]) -> None:
        """Log the robot's link frames (each a 4x4 pose in the world) and a stick figure through them, in
        their order, at the time of the latest :meth:`log_step`."""
        self._check("log_robot")
        if not link_poses:
            return
        names = tuple(str(k) for k in link_poses)
        poses = np.array([as_matrix(link_poses[k]) for k in link_poses], dtype=float)
        if poses.shape[1:] != (4, 4):
            raise RecordingError(f"link poses: expected 4x4 matrices, got shape {poses.shape[1:]}")
        links = _Links(names, poses)
        self._held_links = links
        self._submit(links)

    def log_phase(self, name: str) -> None:
        """Mark a phase or task transition named ``name`` at the time of the latest :meth:`log_step` (the
        first iteration of the new phase): a text row at ``phase``, drawn as a vertical line on the report's
        time plots."""
        self._check("log_phase")
        self._submit(_Phase(str(name)))

    def log_joint_velocities(self, qdot) -> None:
        """Log joint velocities as ``plots/extra/qdot/<i>``, at the time of the latest :meth:`log_step`."""
        self._check("log_joint_velocities")
        q = np.asarray(qdot, dtype=float).reshape(-1)
        self._submit(_Series(tuple((f"qdot/{i}", float(v)) for i, v in enumerate(q))))

    @property
    def steps(self) -> int:
        """Number of steps logged so far."""
        return self._steps

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Write what is queued and buffered, log ``summary``, and finish the file with its footer.

        Call it once the run has ended, however it ended: after an exception raised in the caller's thread in
        the middle of a ``log_*`` call (a KeyboardInterrupt, or an exception raised by a signal handler), a
        failed or dead worker, or a worker that hangs (it waits at most :data:`~.sinks.CLOSE_TIMEOUT`). A second
        call does nothing. The file is finished even when this raises, but for one case: a recording process
        that was killed leaves the file where it stopped (replay calls it incomplete).

        Args:
            summary: the run's summary (e.g. ``status``, ``iterations``, ``final_error_norm``), logged
                statically at ``summary`` as strict JSON (NaN and infinities become ``null``). A recording
                without a summary replays as incomplete: give one for every run that ended, interrupted
                ones included (``status = "interrupted"``).

        Raises:
            RecordingError: when the worker failed and no ``log_*`` call has reported it yet, or when
                ``summary`` has a value with no JSON form.
        """
        if self._finished:
            return
        self._closed = True
        text, bad_summary = None, None
        try:
            if summary is not None:
                try:
                    text = recording_json(summary)
                except RecordingError as exc:
                    bad_summary = exc
            if self._held is not None:  # the last step's view
                step = dataclasses.replace(self._held, image=self._held_image, view=True)
                self._batch.append(_View(step, self._held_links))
                self._held = None
            self._view_due = False
            if self._batch:
                self._sink.poll()
                if self._failure is None:
                    try:
                        self._hand_over()
                    except RecordingError:
                        pass  # the worker failed or stopped: reported below
        finally:
            try:
                self._sink.finish(text)
            finally:
                self._finished = True
        log.info("recorded %d steps to %s", self._steps, self.path)
        if self._failure is not None and not self._reported:
            self._check("close")
        if bad_summary is not None:
            raise bad_summary

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
