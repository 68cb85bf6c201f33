"""The worker side: steps become drawings, JPEG images and buffered series, written as columns.

:class:`_Writer` runs in the recording process or on a worker thread (both through :func:`_work`), or
inline. Every :data:`FLUSH_EVERY` steps and at the end it writes its buffers with ``send_columns``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rerun as rr

from ..features import FeatureSet
from ..pinhole.draw import Drawing2D, draw_feature
from ..pinhole.intrinsics import Intrinsics
from .columns import (
    Send,
    _Buffer,
    _joints_columns,
    _jpeg_columns,
    _points2d_columns,
    _send_one,
    _send_scalars,
    _send_transforms,
    _strips2d_columns,
    _strips3d_columns,
)
from .entities import (
    AXIS_LENGTH,
    BASE_PATH,
    CAMERA,
    CAMERA_PATH,
    CAMERA_START,
    ERROR,
    ERROR_NORM,
    EXTRA,
    IMAGE,
    JOINTS,
    MEASUREMENT_ERROR,
    PHASE,
    ROBOT,
    SKELETON,
    T_S_SERIES,
    TWIST_LABELS,
    _entity_part,
)
from .errors import RecordingError
from .items import _STOP, _describe, _Links, _Phase, _Series, _Step, _View

#: Most vertices kept in the drawn camera path besides the latest centre (see :class:`_CameraPath`).
MAX_PATH_VERTICES = 256
#: Steps buffered by the worker between two writes of the series to the file.
FLUSH_EVERY = 200


class _CameraPath:
    """The camera centres drawn as ``world/camera_path``, in constant time and memory per step.

    Every ``stride``-th centre is kept (the first one included); when more than ``max_vertices`` are kept,
    every other one is dropped and the stride doubles. The strip drawn (:meth:`strip`) is the kept centres,
    then the latest one when it is not kept: it starts at the start, ends at the camera, and has at most
    ``max_vertices + 1`` vertices, however long the run.
    """

    def __init__(self, max_vertices: int) -> None:
        self._xyz = np.empty((max_vertices + 1, 3))
        self._step = np.empty(max_vertices + 1, dtype=np.int64)
        self._n = 0
        self._stride = 1
        self._count = 0

    def add(self, centre: np.ndarray) -> None:
        """Add the centre of the next step."""
        i = self._count
        self._count += 1
        self._latest = np.array(centre, dtype=float).reshape(3)
        if i % self._stride == 0:
            self._xyz[self._n], self._step[self._n] = centre, i
            self._n += 1
            if self._n == len(self._xyz):  # one over the bound: keep every other centre, double the stride
                self._n = (self._n + 1) // 2
                self._xyz[: self._n] = self._xyz[::2].copy()
                self._step[: self._n] = self._step[::2].copy()
                self._stride *= 2

    def strip(self) -> np.ndarray:
        """The strip to draw now, from the first centre to the latest (a new ``(m, 3)`` array)."""
        if self._step[self._n - 1] == self._count - 1:
            return self._xyz[: self._n].copy()
        return np.vstack([self._xyz[: self._n], self._latest[None, :]])


class _Writer:
    """Turns steps into drawings, JPEG images and buffered series, and writes them (in the worker)."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        features: FeatureSet,
        K: Intrinsics,
        jpeg_quality: int,
        *,
        K_believed: Intrinsics | None = None,
    ) -> None:
        self.rec, self.features, self.K, self.jpeg_quality = rec, features, K, jpeg_quality
        #: The current and desired features are in the controller's coordinates: drawn through the intrinsics it
        #: believes, they land where it measured them in the image; the true features through the true ones.
        self.K_of = {"current": K_believed or K, "desired": K_believed or K, "true": K}
        self.error_paths = [f"{ERROR}/{_entity_part(lab)}" for lab in features.labels]
        self.measurement_paths = [f"{MEASUREMENT_ERROR}/{_entity_part(lab)}" for lab in features.labels]
        self._buffers: dict[object, _Buffer] = {}
        self._path = _CameraPath(MAX_PATH_VERTICES)
        self._base_path = _CameraPath(MAX_PATH_VERTICES)  # the robot's first link (the cart's chassis)
        self._s_d: np.ndarray | None = None
        self._now: tuple[int, float] = (0, 0.0)
        self._steps = 0
        self._in_view = False  # the latest step is a view step: its robot links are drawn

    def handle(self, item: _Step | _View | _Links | _Phase | _Series) -> None:
        if isinstance(item, _Step):
            self._step(item)
        elif isinstance(item, _View):
            self._now = (item.step.iteration, item.step.t)
            self._view(item.step)
            if item.links is not None:
                self._robot_view(item.links)
        elif isinstance(item, _Links):
            self._robot(item)
        elif isinstance(item, _Phase):
            self._row("phase", lambda: _send_one(PHASE, lambda rows: rr.TextLog.columns(text=rows)), item.name)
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

    def _draw(self, s: np.ndarray, K: Intrinsics) -> Drawing2D:
        out = Drawing2D()
        for f, sl in zip(self.features.features, self.features.slices):
            out.extend(draw_feature(f, s[sl], K))
        return out

    def _drawing(self, name: str, s: np.ndarray) -> None:
        d = self._draw(s, self.K_of[name])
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
        """Every step: the camera pose and the series; a view step (``st.view``) adds :meth:`_view`."""
        self._now = (st.iteration, st.t)
        M = st.wMc
        self._row("camera", lambda: _send_transforms([CAMERA]), M)
        if self._steps == 0:
            self.rec.log(CAMERA_START, rr.Transform3D(translation=M[:3, 3], mat3x3=M[:3, :3]), static=True)
        self._path.add(M[:3, 3])
        self._in_view = st.view
        if st.view:
            self._view(st)
        self._row("error", lambda: _send_scalars(self.error_paths), st.error)
        self._row("error_norm", lambda: _send_scalars([ERROR_NORM]), st.error_norm)
        self._row("T_S", lambda: _send_scalars([f"{T_S_SERIES}/{lab}" for lab in TWIST_LABELS]), st.T_S)
        if st.s_true is not None:
            meas = self.features.error(st.s, st.s_true)
            self._row("measurement_error", lambda: _send_scalars(self.measurement_paths), meas)
        self._scalars(st.scalars)
        self._steps += 1
        if self._steps % FLUSH_EVERY == 0:
            self.flush(yield_gil=True)

    def _view(self, st: _Step) -> None:
        """What the 3D and image views draw at a step: the camera path, the image, the features."""
        self._row("path", lambda: _send_one(CAMERA_PATH, _strips3d_columns), self._path.strip())
        if st.image is not None:
            self._row("rgb", lambda: _send_one(f"{IMAGE}/rgb", _jpeg_columns), self._jpeg(st.image))
        self._drawing("current", st.s)
        if self._s_d is None or not np.array_equal(st.s_d, self._s_d):  # a fixed s_d is drawn once
            self._drawing("desired", st.s_d)
            self._s_d = st.s_d
        if st.s_true is not None:
            self._drawing("true", st.s_true)

    def _scalars(self, items: tuple[tuple[str, float], ...]) -> None:
        if not items:
            return
        names = tuple(n for n, _ in items)

        def sender() -> Send:  # called once per set of names, when its buffer is made
            return _send_scalars([f"{EXTRA}/{_entity_part(n)}" for n in names])

        self._row(("extra", names), sender, [v for _, v in items])

    def _robot(self, links: _Links) -> None:
        """Every step: the first link's path; at a view step, the links, the stick figure and the path drawn."""
        self._base_path.add(links.poses[0, :3, 3])
        if self._in_view:
            self._robot_view(links)

    def _robot_view(self, links: _Links) -> None:
        key = ("links", links.names)
        if key not in self._buffers:
            entities = [f"{ROBOT}/{_entity_part(n)}" for n in links.names]
            for ent in entities:
                self.rec.log(ent, rr.TransformAxes3D(AXIS_LENGTH), static=True)
            self._buffers[key] = _Buffer(_send_transforms(entities))
        self._row(key, lambda: None, links.poses)
        origins = links.poses[:, :3, 3]
        self._row("skeleton", lambda: _send_one(SKELETON, _strips3d_columns), origins)
        self._row("joints", lambda: _send_one(JOINTS, _joints_columns), (links.names, origins))
        base = self._base_path.strip()
        self._row("base_path", lambda: _send_one(BASE_PATH, _strips3d_columns), base)


def _work(
    next_item: Callable[[], object], writer: _Writer, fail: Callable[[str, Exception], None], drained: threading.Event
) -> None:
    """The worker's loop (a thread's, or the recording process's): handle the batches of items in order until
    ``next_item`` returns _STOP, then write what is buffered and set ``drained``. After a failure, later items
    are drained unhandled (the caller never blocks on a full queue) and the rest is still written."""
    failed, last = False, -1
    while (batch := next_item()) is not _STOP:
        if batch.seq <= last:  # handed over again after an interruption
            continue
        last = batch.seq
        for item in batch.items:
            if failed:
                break
            try:
                writer.handle(item)
            except Exception as exc:
                failed = True
                fail(_describe(item), exc)
    try:  # after a failure too: the file keeps what was logged before it
        writer.flush()
    except Exception as exc:
        fail("the final write", exc)
    drained.set()
