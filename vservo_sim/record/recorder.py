"""The caller side of a recording: :class:`Recorder` logs the static scene and the blueprint, checks and
copies each step, and queues it for the worker (:mod:`.writer`)."""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from ..draw import draw_target, image_border
from ..features import Feature, FeatureSet
from ..geometry import as_matrix
from ..intrinsics import Intrinsics
from .entities import AXIS_LENGTH, IMAGE, TWIST_LABELS
from .errors import RecordingError
from .items import _STOP, _describe, _Image, _Links, _Phase, _Series, _Step
from .layout import blueprint
from .metadata import SUMMARY, WRITER, log_json, strict_json, writer_info
from .writer import _work, _Writer

log = logging.getLogger(__package__)

#: The image plane used for drawing features when the run gives no intrinsics (ideal mode).
DEFAULT_INTRINSICS = Intrinsics.from_fovy(60.0, 640, 480)
#: Default of ``Recorder(image_every=...)``: one camera image in this many is encoded and logged (at 25 Hz,
#: about 6 images per second of the run), the run's last image always. Encoding (JPEG) is most of the
#: recorder's CPU work, and it competes with the renderer for the cores (``benchmarks/bench_loop.py``).
IMAGE_EVERY = 4
#: Steps waiting in the queue before log_step blocks (640x480 RGB: about 0.9 MB each).
QUEUE_STEPS = 32
#: Longest :meth:`Recorder.close` waits for the worker to write what is queued (s) before finishing the file
#: without it (a worker that hangs must not hang the caller's exit).
CLOSE_TIMEOUT = 30.0
#: How often a caller blocked on a full queue checks that the worker is still alive (s).
_POLL = 0.2

CURRENT_COLOR = (40, 220, 60)
DESIRED_COLOR = (230, 40, 40)
TRUE_COLOR = (250, 250, 250, 160)
TARGET_COLOR = (240, 170, 30)
PATH_COLOR = (80, 160, 255)
BASE_PATH_COLOR = (255, 120, 200)
ROBOT_COLOR = (200, 200, 200)
TWIST_COLORS = ((230, 60, 60), (60, 200, 60), (60, 100, 240), (240, 160, 40), (170, 80, 220), (40, 200, 200))
#: (colour, line radius in pixels) of each drawn feature set; points are drawn 2.5 times wider.
DRAWINGS = {"current": (CURRENT_COLOR, 1.5), "desired": (DESIRED_COLOR, 1.5), "true": (TRUE_COLOR, 0.75)}


class Recorder:
    """Write a run to a Rerun file: the static scene and blueprint now, then one :meth:`log_step` per period.

    Args:
        path: the ``.rrd`` file to write (its folder is created).
        scenario_name: recorded as the recording's name and in ``scenario``.
        features: the feature set; its ``labels`` name the error series, its ``slices`` split ``s``.
        targets: the 3D primitives, drawn in the world (``wMo`` times their object-frame geometry).
        intrinsics: the camera; ``None`` uses :data:`DEFAULT_INTRINSICS` (640x480, fovy 60 deg).
        wMo: pose of the object frame in the world.
        jpeg_quality: JPEG quality of logged images.
        image_plane_distance: depth (m) at which the frustum's image plane is drawn in 3D.
        image_every: log one camera image in this many of the steps that bring one (the first included),
            and the last one at :meth:`close`; 1 logs them all. Features and series are logged every step.
        background: draw, encode and write on a worker thread (the default); ``False`` does it all inside
            the ``log_*`` calls, with the same content.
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
        jpeg_quality: int = 85,
        image_plane_distance: float = 0.1,
        background: bool = True,
        image_every: int = IMAGE_EVERY,
    ) -> None:
        if not 1 <= int(jpeg_quality) <= 100:
            raise RecordingError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
        if int(image_every) < 1:
            raise RecordingError(f"image_every must be a positive integer, got {image_every}")
        self.image_every = int(image_every)
        self._images = 0  # steps that brought an image
        self._held: _Image | None = None  # the latest image not logged (image_every), logged at close
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.features = features
        self.K = intrinsics if intrinsics is not None else DEFAULT_INTRINSICS
        self.wMo = as_matrix(wMo)
        self.jpeg_quality = int(jpeg_quality)
        self._steps = 0
        self._closed = False  # no more log_* calls
        self._finished = False  # the file has its footer
        self._failure: tuple[str, Exception] | None = None
        self._reported = False
        self.rec = rr.RecordingStream("vservo-sim", recording_id=f"{scenario_name}-{os.getpid()}-{id(self):x}")
        self.rec.save(str(self.path))
        self.rec.set_log_time_enabled(False)
        self.rec.send_recording_name(scenario_name)
        self._writer = _Writer(self.rec, features, self.K, self.jpeg_quality)
        self._log_static(scenario_name, targets, image_plane_distance)
        self.rec.send_blueprint(blueprint())
        self._queue: queue.Queue | None = None
        self._drained = threading.Event()  # set by the worker once it has written everything, at _STOP
        self._thread: threading.Thread | None = None
        if background:
            self._queue = queue.Queue(maxsize=QUEUE_STEPS)
            self._thread = threading.Thread(
                target=_work,
                args=(self._queue, self._writer, self._fail, self._drained),
                name="vservo-record",
                daemon=True,
            )
            self._thread.start()

    # -- static part ---------------------------------------------------------------------------------------

    def _log_static(self, scenario_name: str, targets: Sequence[Feature], plane: float) -> None:
        rec, K = self.rec, self.K
        log_json(rec, WRITER, strict_json(writer_info(self.features.labels)))
        lines = [f"# {scenario_name}", "", "features:"] + [f"- {f.describe()}" for f in self.features.features]
        rec.log("scenario", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for k, target in enumerate(targets):
            d = draw_target(target, self.wMo)
            ent = f"world/targets/{k}_{getattr(target, 'kind', 'target') or 'target'}"
            if d.strips:
                rec.log(f"{ent}/lines", rr.LineStrips3D(d.strips, colors=TARGET_COLOR, radii=0.003), static=True)
            if d.points:
                rec.log(f"{ent}/points", rr.Points3D(d.points, colors=TARGET_COLOR, radii=0.01), static=True)
        pinhole = rr.Pinhole(
            image_from_camera=K.K,
            resolution=[K.width, K.height],
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=plane,
        )
        rec.log(IMAGE, pinhole, static=True)
        rec.log("world/camera", rr.TransformAxes3D(AXIS_LENGTH), static=True)
        rec.log("world/camera_start/image", pinhole, static=True)
        rec.log(f"{IMAGE}/border", rr.LineStrips2D([image_border(K)], colors=(128, 128, 128)), static=True)
        rec.log(f"{IMAGE}/rgb", rr.EncodedImage.from_fields(draw_order=-10.0), static=True)
        for name, (color, radius) in DRAWINGS.items():  # per-step rows carry only the geometry
            ent = f"{IMAGE}/features/{name}"
            rec.log(f"{ent}/lines", rr.LineStrips2D.from_fields(colors=color, radii=radius), static=True)
            rec.log(f"{ent}/points", rr.Points2D.from_fields(colors=color, radii=2.5 * radius), static=True)
        rec.log("world/camera_path", rr.LineStrips3D.from_fields(colors=PATH_COLOR, radii=0.002), static=True)
        rec.log("world/robot/skeleton", rr.LineStrips3D.from_fields(colors=ROBOT_COLOR, radii=0.01), static=True)
        rec.log("world/robot/base_path", rr.LineStrips3D.from_fields(colors=BASE_PATH_COLOR, radii=0.004), static=True)
        rec.log("world/robot/joints", rr.Points3D.from_fields(radii=0.015), static=True)
        for lab, ent, meas in zip(self.features.labels, self._writer.error_paths, self._writer.measurement_paths):
            rec.log(ent, rr.SeriesLines(names=lab), static=True)
            rec.log(meas, rr.SeriesLines(names=lab), static=True)
        rec.log("plots/error_norm", rr.SeriesLines(names="||s - s_d||", colors=(255, 255, 255)), static=True)
        rec.log("plots/extra/cond_J", rr.SeriesLines(names="cond(J)"), static=True)
        for lab, color in zip(TWIST_LABELS, TWIST_COLORS):
            rec.log(f"plots/T_S/{lab}", rr.SeriesLines(names=lab, colors=color), static=True)

    # -- per step ------------------------------------------------------------------------------------------

    def _fail(self, where: str, exc: Exception) -> None:
        """Called by the worker: keep the first failure for the caller."""
        if self._failure is None:
            log.error("recording to %s failed at %s: %s", self.path, where, exc)
            self._failure = (where, exc)

    def _check(self, what: str) -> None:
        if self._failure is not None:
            self._reported = True
            where, exc = self._failure
            raise RecordingError(f"recording failed at {where}: {type(exc).__name__}: {exc}") from exc
        if self._closed:
            raise RecordingError(f"{what} on a closed Recorder")

    def _put(self, item: object, *, deadline: float | None = None) -> bool:
        """Queue ``item`` for the worker; False when the worker is gone or ``deadline`` (monotonic) passed."""
        while True:
            try:
                self._queue.put(item, timeout=_POLL)
                return True
            except queue.Full:
                if not self._thread.is_alive() or (deadline is not None and time.monotonic() > deadline):
                    return False

    def _submit(self, item: _Step | _Image | _Links | _Phase | _Series) -> None:
        if self._queue is not None:
            if not self._put(item):
                self._check("")
                raise RecordingError(f"the recording worker of {self.path} has stopped")
            return
        try:
            self._writer.handle(item)
        except Exception as exc:  # the same report as from the worker
            self._fail(_describe(item), exc)
            self._check("")

    def _vector(self, name: str, x: Any, n: int) -> np.ndarray:
        v = np.array(x, dtype=float).reshape(-1)  # a copy
        if v.shape != (n,):
            raise RecordingError(f"{name}: expected {n} values, got {v.size}")
        return v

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
        return img.copy()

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
    ) -> None:
        """Log one control period: the camera, the image and features, and the time series.

        Only checks and copies its inputs; the drawing, encoding and writing happen on the worker thread.

        Args:
            iteration, t: the period's index and time (s).
            s, s_d, error: current and desired features and the error ``s - s_d`` (angles wrapped).
            error_norm: ``||s - s_d||``.
            T_S: the camera screw ``(v, omega)`` applied (Eq. 3).
            wMc: the camera pose in the world.
            image: the camera image (H, W, 3) RGB or (H, W) grey, uint8, of the intrinsics' size; one in
                ``image_every`` is logged, and the last one at close.
            scalars: extra series, e.g. ``{"qdot/0": ..., "cond_J": ...}``, logged under ``plots/extra``.
            s_true: the exact features when ``s`` is measured: drawn, and ``s - s_true`` plotted.

        Raises:
            RecordingError: on inputs of the wrong size, after :meth:`close`, or when the worker failed.
        """
        self._check("log_step")
        n = self.features.size
        img = None
        if image is not None:
            img = self._image(image)
            if self._images % self.image_every:
                self._held, img = _Image(int(iteration), float(t), img), None
            else:
                self._held = None
            self._images += 1
        step = _Step(
            iteration=int(iteration),
            t=float(t),
            s=self._vector("s", s, n),
            s_d=self._vector("s_d", s_d, n),
            error=self._vector("error", error, n),
            error_norm=float(error_norm),
            T_S=self._vector("T_S", T_S, 6),
            wMc=as_matrix(wMc).copy(),
            image=img,
            scalars=tuple((str(k), float(v)) for k, v in (scalars or {}).items()),
            s_true=None if s_true is None else self._vector("s_true", s_true, n),
        )
        self._submit(step)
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
        self._submit(_Links(names, poses))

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
        failed or dead worker, or a worker that hangs (it waits at most :data:`CLOSE_TIMEOUT`). A second call
        does nothing. The file is finished even when this raises.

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
                    text = strict_json(summary)
                except RecordingError as exc:
                    bad_summary = exc
            if self._held is not None and self._failure is None:  # the run's last image
                held, self._held = self._held, None
                try:
                    self._submit(held)
                except RecordingError:
                    pass  # the worker failed or stopped: reported below
            self._stop_worker()
        finally:
            try:
                if text is not None:
                    log_json(self.rec, SUMMARY, text)
            finally:
                self.rec.flush()
                self.rec.disconnect()
                self._finished = True
        log.info("recorded %d steps to %s", self._steps, self.path)
        if self._failure is not None and not self._reported:
            self._check("close")
        if bad_summary is not None:
            raise bad_summary

    def _stop_worker(self) -> None:
        """Let the worker (or, inline, the writer) write everything, waiting at most CLOSE_TIMEOUT."""
        if self._thread is None:
            try:
                self._writer.flush()
            except Exception as exc:
                self._fail("the final write", exc)
            return
        deadline = time.monotonic() + CLOSE_TIMEOUT
        if self._thread.is_alive() and self._put(_STOP, deadline=deadline):
            self._thread.join(max(0.0, deadline - time.monotonic()))
        if self._thread.is_alive():
            self._fail("close", TimeoutError(f"the worker did not finish within {CLOSE_TIMEOUT:g} s"))
        elif not self._drained.is_set():  # it died before _STOP: write what it had buffered
            self._fail("close", RuntimeError("the worker stopped before writing every step"))
            try:
                self._writer.flush()
            except Exception as exc:
                log.error("recording to %s: the buffered steps could not be written: %s", self.path, exc)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
