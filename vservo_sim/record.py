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
"""

from __future__ import annotations

import logging
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .draw import Drawing2D, draw_feature, draw_target, image_border
from .features import Feature, FeatureSet
from .geometry import as_matrix
from .intrinsics import Intrinsics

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

log = logging.getLogger(__name__)

#: The image plane used for drawing features when the run gives no intrinsics (ideal mode).
DEFAULT_INTRINSICS = Intrinsics.from_fovy(60.0, 640, 480)
#: Names of the components of a camera screw ``T_S = (v, omega)``.
TWIST_LABELS = ("vx", "vy", "vz", "wx", "wy", "wz")
#: Most vertices kept in the drawn camera path (older vertices are subsampled so a step costs O(1)).
MAX_PATH_VERTICES = 256
#: Steps waiting in the queue before log_step blocks (640x480 RGB: about 0.9 MB each).
QUEUE_STEPS = 32
#: Steps buffered by the worker between two writes of the series to the file.
FLUSH_EVERY = 200
#: Length (m) of the axes drawn at the camera and at each robot link.
AXIS_LENGTH = 0.08

CURRENT_COLOR = (40, 220, 60)
DESIRED_COLOR = (230, 40, 40)
TRUE_COLOR = (250, 250, 250, 160)
TARGET_COLOR = (240, 170, 30)
PATH_COLOR = (80, 160, 255)
ROBOT_COLOR = (200, 200, 200)
TWIST_COLORS = ((230, 60, 60), (60, 200, 60), (60, 100, 240), (240, 160, 40), (170, 80, 220), (40, 200, 200))
#: (colour, line radius in pixels) of each drawn feature set; points are drawn 2.5 times wider.
DRAWINGS = {"current": (CURRENT_COLOR, 1.5), "desired": (DESIRED_COLOR, 1.5), "true": (TRUE_COLOR, 0.75)}

IMAGE = "world/camera/image"


class RecordingError(ValueError):
    """Input that cannot be recorded (wrong sizes, an image of the wrong shape, a closed recorder), or a
    failure of the recording worker."""


def _entity_part(name: str) -> str:
    return "/".join(rr.escape_entity_path_part(p) for p in str(name).split("/") if p)


# --- what log_step hands to the worker ------------------------------------------------------------------


@dataclass(frozen=True)
class _Step:
    """One control period, copied: the caller may reuse its buffers once log_step returns."""

    iteration: int
    t: float
    s: np.ndarray
    s_d: np.ndarray
    error: np.ndarray
    error_norm: float
    T_S: np.ndarray
    wMc: np.ndarray
    image: np.ndarray | None
    scalars: tuple[tuple[str, float], ...]
    s_true: np.ndarray | None


@dataclass(frozen=True)
class _Links:
    """World poses ``(n, 4, 4)`` of the named robot links, at the latest step's time."""

    names: tuple[str, ...]
    poses: np.ndarray


@dataclass(frozen=True)
class _Series:
    """Extra scalars at the latest step's time."""

    items: tuple[tuple[str, float], ...]


_STOP = object()


# --- buffered rows and how they become Rerun component columns ---------------------------------------

Index = list  # [rr.TimeColumn("iteration", ...), rr.TimeColumn("time", ...)]
Send = Callable[[rr.RecordingStream, Index, list], None]


def _send_one(entity: str, build: Callable[[list], Any]) -> Send:
    """Rows of one entity, turned into its columns by ``build``."""
    return lambda rec, index, rows: rec.send_columns(entity, indexes=index, columns=build(rows))


def _send_scalars(entities: Sequence[str]) -> Send:
    """Rows of vectors: component j is the series of ``entities[j]``."""

    def send(rec: rr.RecordingStream, index: Index, rows: list) -> None:
        A = np.asarray(rows, dtype=float).reshape(len(rows), len(entities))
        for j, ent in enumerate(entities):
            rec.send_columns(ent, indexes=index, columns=rr.Scalars.columns(scalars=A[:, j]))

    return send


def _send_transforms(entities: Sequence[str]) -> Send:
    """Rows of ``(k, 4, 4)`` poses: pose j is the transform of ``entities[j]``."""

    def send(rec: rr.RecordingStream, index: Index, rows: list) -> None:
        M = np.asarray(rows, dtype=float).reshape(len(rows), len(entities), 4, 4)
        for j, ent in enumerate(entities):
            cols = rr.Transform3D.columns(translation=M[:, j, :3, 3], mat3x3=M[:, j, :3, :3])
            rec.send_columns(ent, indexes=index, columns=cols)

    return send


def _strips2d_columns(rows: list[list[np.ndarray]]):
    return rr.LineStrips2D.columns(strips=[s for r in rows for s in r]).partition([len(r) for r in rows])


def _points2d_columns(rows: list[list[np.ndarray]]):
    flat = np.concatenate([np.reshape(r, (-1, 2)) for r in rows])
    return rr.Points2D.columns(positions=flat).partition([len(r) for r in rows])


def _strips3d_columns(rows: list[np.ndarray]):
    return rr.LineStrips3D.columns(strips=rows)


def _joints_columns(rows: list[tuple[tuple[str, ...], np.ndarray]]):
    labels = [n for names, _ in rows for n in names]
    positions = np.concatenate([p for _, p in rows])
    return rr.Points3D.columns(positions=positions, labels=labels).partition([len(p) for _, p in rows])


def _jpeg_columns(rows: list[bytes]):
    return rr.EncodedImage.columns(blob=rows, media_type=["image/jpeg"] * len(rows))


class _Buffer:
    """Rows not yet written (for one entity, or several sharing the rows' times): (iteration, time), values."""

    __slots__ = ("send_rows", "iterations", "times", "rows")

    def __init__(self, send_rows: Send) -> None:
        self.send_rows = send_rows
        self.iterations: list[int] = []
        self.times: list[float] = []
        self.rows: list = []

    def send(self, rec: rr.RecordingStream) -> None:
        if not self.rows:
            return
        nanos = np.round(np.asarray(self.times) * 1e9).astype(np.int64)  # as rr.set_time rounds a duration
        index = [
            rr.TimeColumn("iteration", sequence=np.asarray(self.iterations, dtype=np.int64)),
            rr.TimeColumn("time", duration=nanos.astype("timedelta64[ns]")),
        ]
        self.send_rows(rec, index, self.rows)
        self.iterations, self.times, self.rows = [], [], []


class _Writer:
    """Turns steps into drawings, JPEG images and buffered series, and writes them (on the worker thread)."""

    def __init__(self, rec: rr.RecordingStream, features: FeatureSet, K: Intrinsics, jpeg_quality: int) -> None:
        self.rec, self.features, self.K, self.jpeg_quality = rec, features, K, jpeg_quality
        self.error_paths = [f"plots/error/{_entity_part(lab)}" for lab in features.labels]
        self.measurement_paths = [p.replace("plots/error/", "plots/measurement_error/", 1) for p in self.error_paths]
        self._buffers: dict[object, _Buffer] = {}
        self._path: list[np.ndarray] = []
        self._s_d: np.ndarray | None = None
        self._now: tuple[int, float] = (0, 0.0)
        self._steps = 0

    def handle(self, item: _Step | _Links | _Series) -> None:
        if isinstance(item, _Step):
            self._step(item)
        elif isinstance(item, _Links):
            self._robot(item)
        else:
            self._scalars(item.items)

    def _row(self, key: object, sender: Callable[[], Send], value: Any) -> None:
        buf = self._buffers.get(key)
        if buf is None:
            buf = self._buffers[key] = _Buffer(sender())
        buf.iterations.append(self._now[0])
        buf.times.append(self._now[1])
        buf.rows.append(value)

    def flush(self, *, yield_gil: bool = False) -> None:
        """Write every buffered row; ``yield_gil`` lets a waiting control loop run between buffers."""
        for buf in self._buffers.values():
            buf.send(self.rec)
            if yield_gil:
                time.sleep(0)

    def _draw(self, s: np.ndarray) -> Drawing2D:
        out = Drawing2D()
        for f, sl in zip(self.features.features, self.features.slices):
            out.extend(draw_feature(f.labels, s[sl], self.K))
        return out

    def _drawing(self, name: str, s: np.ndarray) -> None:
        d = self._draw(s)
        ent = f"{IMAGE}/features/{name}"
        self._row(f"{ent}/lines", lambda: _send_one(f"{ent}/lines", _strips2d_columns), d.strips)
        self._row(f"{ent}/points", lambda: _send_one(f"{ent}/points", _points2d_columns), d.points)

    def _jpeg(self, img: np.ndarray) -> bytes:
        import cv2

        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR if img.shape[2] == 3 else cv2.COLOR_RGBA2BGR)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise RecordingError(f"JPEG encoding failed for an image of shape {img.shape}")
        return buf.tobytes()

    def _step(self, st: _Step) -> None:
        self._now = (st.iteration, st.t)
        M = st.wMc
        self._row("camera", lambda: _send_transforms(["world/camera"]), M)
        if self._steps == 0:
            self.rec.log("world/camera_start", rr.Transform3D(translation=M[:3, 3], mat3x3=M[:3, :3]), static=True)
        self._path.append(M[:3, 3])
        path = np.asarray(self._path)
        if len(path) > MAX_PATH_VERTICES:
            stride = -(-len(path) // MAX_PATH_VERTICES)
            path = np.vstack([path[:-1:stride], path[-1:]])
        self._row("path", lambda: _send_one("world/camera_path", _strips3d_columns), path)
        if st.image is not None:
            self._row("rgb", lambda: _send_one(f"{IMAGE}/rgb", _jpeg_columns), self._jpeg(st.image))
        self._drawing("current", st.s)
        if self._s_d is None or not np.array_equal(st.s_d, self._s_d):  # a fixed s_d is drawn once
            self._drawing("desired", st.s_d)
            self._s_d = st.s_d
        self._row("error", lambda: _send_scalars(self.error_paths), st.error)
        self._row("error_norm", lambda: _send_scalars(["plots/error_norm"]), st.error_norm)
        self._row("T_S", lambda: _send_scalars([f"plots/T_S/{lab}" for lab in TWIST_LABELS]), st.T_S)
        if st.s_true is not None:
            self._drawing("true", st.s_true)
            meas = self.features.error(st.s, st.s_true)
            self._row("measurement_error", lambda: _send_scalars(self.measurement_paths), meas)
        self._scalars(st.scalars)
        self._steps += 1
        if self._steps % FLUSH_EVERY == 0:
            self.flush(yield_gil=True)

    def _scalars(self, items: tuple[tuple[str, float], ...]) -> None:
        if not items:
            return
        names = tuple(n for n, _ in items)
        paths = [f"plots/extra/{_entity_part(n)}" for n in names]
        self._row(("extra", names), lambda: _send_scalars(paths), [v for _, v in items])

    def _robot(self, links: _Links) -> None:
        key = ("links", links.names)
        if key not in self._buffers:
            entities = [f"world/robot/{_entity_part(n)}" for n in links.names]
            for ent in entities:
                self.rec.log(ent, rr.TransformAxes3D(AXIS_LENGTH), static=True)
            self._buffers[key] = _Buffer(_send_transforms(entities))
        self._row(key, lambda: None, links.poses)
        origins = links.poses[:, :3, 3]
        self._row("skeleton", lambda: _send_one("world/robot/skeleton", _strips3d_columns), origins)
        self._row("joints", lambda: _send_one("world/robot/joints", _joints_columns), (links.names, origins))


# --- the recorder -------------------------------------------------------------------------------------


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
    ) -> None:
        if not 1 <= int(jpeg_quality) <= 100:
            raise RecordingError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.features = features
        self.K = intrinsics if intrinsics is not None else DEFAULT_INTRINSICS
        self.wMo = as_matrix(wMo)
        self.jpeg_quality = int(jpeg_quality)
        self._steps = 0
        self._closed = False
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
        self._thread: threading.Thread | None = None
        if background:
            self._queue = queue.Queue(maxsize=QUEUE_STEPS)
            self._thread = threading.Thread(
                target=_work, args=(self._queue, self._writer, self._fail), name="vservo-record", daemon=True
            )
            self._thread.start()

    # -- static part ---------------------------------------------------------------------------------------

    def _log_static(self, scenario_name: str, targets: Sequence[Feature], plane: float) -> None:
        rec, K = self.rec, self.K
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

    def _submit(self, item: _Step | _Links | _Series) -> None:
        if self._queue is not None:
            self._queue.put(item)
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
            image: the camera image (H, W, 3) RGB or (H, W) grey, uint8, of the intrinsics' size.
            scalars: extra series, e.g. ``{"qdot/0": ..., "cond_J": ...}``, logged under ``plots/extra``.
            s_true: the exact features when ``s`` is measured: drawn, and ``s - s_true`` plotted.

        Raises:
            RecordingError: on inputs of the wrong size, after :meth:`close`, or when the worker failed.
        """
        self._check("log_step")
        n = self.features.size
        step = _Step(
            iteration=int(iteration),
            t=float(t),
            s=self._vector("s", s, n),
            s_d=self._vector("s_d", s_d, n),
            error=self._vector("error", error, n),
            error_norm=float(error_norm),
            T_S=self._vector("T_S", T_S, 6),
            wMc=as_matrix(wMc).copy(),
            image=None if image is None else self._image(image),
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

    def log_joint_velocities(self, qdot) -> None:
        """Log joint velocities as ``plots/extra/qdot/<i>``, at the time of the latest :meth:`log_step`."""
        self._check("log_joint_velocities")
        q = np.asarray(qdot, dtype=float).reshape(-1)
        self._submit(_Series(tuple((f"qdot/{i}", float(v)) for i, v in enumerate(q))))

    @property
    def steps(self) -> int:
        """Number of steps logged so far."""
        return self._steps

    def close(self) -> None:
        """Drain the queue, write what is buffered and finish the file (idempotent).

        Raises:
            RecordingError: when the worker failed and no ``log_*`` call has reported it yet.
        """
        if self._closed:
            return
        self._closed = True
        try:
            if self._thread is not None:
                self._queue.put(_STOP)
                self._thread.join()
            else:
                try:
                    self._writer.flush()
                except Exception as exc:
                    self._fail("the final write", exc)
        finally:
            self.rec.flush()
            self.rec.disconnect()
        log.info("recorded %d steps to %s", self._steps, self.path)
        if self._failure is not None and not self._reported:
            self._check("close")

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _describe(item: object) -> str:
    if isinstance(item, _Step):
        return f"iteration {item.iteration}"
    return "the robot links" if isinstance(item, _Links) else "the extra scalars"


def _work(q: queue.Queue, writer: _Writer, fail: Callable[[str, Exception], None]) -> None:
    """The worker thread: handle items in order until _STOP, then write what is buffered. After a failure,
    later items are drained unhandled (the caller never blocks on a full queue) and the rest is still written."""
    failed = False
    while (item := q.get()) is not _STOP:
        if failed:
            continue
        try:
            writer.handle(item)
        except Exception as exc:
            failed = True
            fail(_describe(item), exc)
    try:  # after a failure too: the file keeps what was logged before it
        writer.flush()
    except Exception as exc:
        fail("the final write", exc)


def blueprint() -> rrb.Blueprint:
    """The Figure 6 layout: top the 3D scene (targets, camera frustum and path, robot), middle the image
    with the current, desired and true features, bottom errors, error norm and, in tabs, T_S, the joint
    velocities, cond(J), the measurement error and any other series."""
    image_view = rrb.Spatial2DView(origin=IMAGE, name="image")
    plots = rrb.Horizontal(
        rrb.TimeSeriesView(origin="plots/error", name="s - s_d"),
        rrb.TimeSeriesView(origin="plots/error_norm", name="||s - s_d||"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin="plots/T_S", name="T_S"),
            rrb.TimeSeriesView(origin="plots/extra/qdot", name="qdot"),
            rrb.TimeSeriesView(origin="plots/extra/cond_J", name="cond(J)"),
            rrb.TimeSeriesView(origin="plots/measurement_error", name="s - s_true"),
            rrb.TimeSeriesView(
                origin="plots/extra", contents=["+ $origin/**", "- $origin/qdot/**", "- $origin/cond_J"], name="other"
            ),
        ),
    )
    layout = rrb.Vertical(
        rrb.Spatial3DView(origin="world", name="scene"), image_view, plots, row_shares=[3.0, 3.0, 2.0]
    )
    return rrb.Blueprint(layout, collapse_panels=True)


# --- reading back ---------------------------------------------------------------------------------------


@dataclass
class EntitySummary:
    """What one entity of a recording holds."""

    path: str
    #: rows on the timelines (one per logged step).
    rows: int = 0
    #: whether it also holds static data (logged once, valid at all times).
    static: bool = False
    timelines: set[str] = field(default_factory=set)
    components: set[str] = field(default_factory=set)


@dataclass
class RecordingSummary:
    """What a recording holds: its entities, timelines, iterations and final error norm."""

    path: Path
    entities: dict[str, EntitySummary]
    timelines: set[str]
    iterations: int
    final_error_norm: float | None
    scenario: str | None


def _store(path: str | os.PathLike):
    from .cli import UserError

    p = Path(path)
    if not p.is_file():
        raise UserError(f"recording not found: {p}")
    try:
        return rr.chunk.RrdReader(p).stream().collect()
    except (ValueError, OSError, RuntimeError) as exc:
        raise UserError(f"not a readable Rerun recording: {p} ({exc})") from exc


def read_scalars(path: str | os.PathLike, entity: str, timeline: str = "iteration") -> tuple[np.ndarray, np.ndarray]:
    """The series logged as ``rr.Scalars`` at ``entity``: its ``timeline`` values and its values, sorted."""
    entity = "/" + entity.strip("/")
    keys, vals = [], []
    for ch in _store(path).stream():
        if ch.entity_path != entity or ch.is_static:
            continue
        b = ch.to_record_batch()
        if "Scalars:scalars" not in b.schema.names:
            continue
        keys += b.column(timeline).cast("int64").to_pylist()
        vals += [v[0] for v in b.column("Scalars:scalars").to_pylist()]
    order = np.argsort(keys, kind="stable")
    return np.asarray(keys, dtype=np.int64)[order], np.asarray(vals, dtype=float)[order]


def summarize(path: str | os.PathLike) -> RecordingSummary:
    """Read a recording back: entity paths, row counts, timelines, number of iterations, final error norm."""
    store = _store(path)
    entities: dict[str, EntitySummary] = {}
    iterations: set[int] = set()
    last_norm: tuple[int, float] | None = None
    scenario = None
    for ch in store.stream():
        ep = ch.entity_path
        if ep.startswith("/__"):
            continue
        e = entities.setdefault(ep, EntitySummary(ep))
        if ch.is_static:
            e.static = True
        else:
            e.rows += ch.num_rows
        e.timelines |= set(ch.timeline_names)
        b = ch.to_record_batch()
        e.components |= {n for n in b.schema.names if ":" in n}
        if "iteration" in b.schema.names:
            it = b.column("iteration").to_pylist()
            iterations |= set(it)
            if ep == "/plots/error_norm" and "Scalars:scalars" in b.schema.names:
                for i, v in zip(it, b.column("Scalars:scalars").to_pylist()):
                    if last_norm is None or i >= last_norm[0]:
                        last_norm = (i, v[0])
        if ep == "/scenario" and "TextDocument:text" in b.schema.names:
            scenario = b.column("TextDocument:text").to_pylist()[0][0].splitlines()[0].lstrip("# ")
    timelines = set().union(*(e.timelines for e in entities.values())) if entities else set()
    return RecordingSummary(
        Path(path), entities, timelines, len(iterations), None if last_norm is None else last_norm[1], scenario
    )


def format_summary(s: RecordingSummary) -> str:
    """A plain-text report of a :class:`RecordingSummary`."""
    norm = "n/a" if s.final_error_norm is None else f"{s.final_error_norm:.6g}"
    out = [
        f"recording: {s.path} ({s.path.stat().st_size / 1e6:.2f} MB)",
        f"scenario: {s.scenario or 'unknown'}",
        f"timelines: {', '.join(sorted(s.timelines)) or 'none'}",
        f"iterations: {s.iterations}",
        f"final error norm: {norm}",
        f"entities ({len(s.entities)}):",
    ]
    width = max((len(p) for p in s.entities), default=0)
    for p in sorted(s.entities):
        e = s.entities[p]
        kinds = sorted({c.split(":")[0] for c in e.components})
        rows = f"{e.rows:6d} rows" if e.rows else "".rjust(11)
        out.append(f"  {p:<{width}}  {rows}  {'static' if e.static else '      '}  {', '.join(kinds)}")
    return "\n".join(out)


def cmd_replay(args) -> int:
    """``vservo-sim replay FILE [--viewer]``: summarise a recording, or open it in the Rerun viewer."""
    from .cli import UserError

    summary = summarize(args.rrd)
    if not getattr(args, "viewer", False):
        print(format_summary(summary))
        return 0
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError(
            f"the Rerun viewer needs a display (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"run `rerun {args.rrd}` on a machine with one, or drop --viewer for a summary"
        )
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    log.info("opening %s in the Rerun viewer (needs a display)", args.rrd)
    return subprocess.call([exe, str(args.rrd)])
