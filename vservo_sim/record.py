"""Rerun recording of a run, laid out like the paper's Figure 6, and the ``vservo-sim replay`` command.

A recording (one ``.rrd`` file, written offline) holds, on the timelines ``iteration`` (sequence) and
``time`` (duration):

- ``world/targets/<k>_<kind>``: the target primitives in world coordinates (static);
- ``world/camera``: the camera pose ``wMc``; ``world/camera/image``: its pinhole (frustum, RDF = our
  x right, y down, z forward), the JPEG image and the current / desired features drawn in pixels;
  ``world/camera_start``: the initial frustum; ``world/camera_path``: the path of the camera centre;
- ``world/robot``: link frames, when the runner gives them;
- ``plots/error/<label>`` (``s_i - s_di``), ``plots/error_norm`` (``||s - s_d||``), ``plots/T_S/<vx..wz>``,
  ``plots/extra/<name>`` (any extra scalars), ``plots/measurement_error/<label>`` (``s - s_true``).

Figure 6 of the paper shows top the 3D scene, middle the image, bottom the three plots: the blueprint sent
with the recording does the same.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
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
    "DEFAULT_INTRINSICS",
]

log = logging.getLogger(__name__)

#: The image plane used for drawing features when the run gives no intrinsics (ideal mode).
DEFAULT_INTRINSICS = Intrinsics.from_fovy(60.0, 640, 480)
#: Names of the components of a camera screw ``T_S = (v, omega)``.
TWIST_LABELS = ("vx", "vy", "vz", "wx", "wy", "wz")
#: Most vertices kept in the drawn camera path (older vertices are subsampled so a step costs O(1)).
MAX_PATH_VERTICES = 256

CURRENT_COLOR = (40, 220, 60)
DESIRED_COLOR = (230, 40, 40)
TRUE_COLOR = (250, 250, 250, 160)
TARGET_COLOR = (240, 170, 30)
PATH_COLOR = (80, 160, 255)
TWIST_COLORS = ((230, 60, 60), (60, 200, 60), (60, 100, 240), (240, 160, 40), (170, 80, 220), (40, 200, 200))

IMAGE = "world/camera/image"


class RecordingError(ValueError):
    """Input that cannot be recorded (wrong sizes, an image of the wrong shape, a closed recorder)."""


def _entity_part(name: str) -> str:
    return "/".join(rr.escape_entity_path_part(p) for p in str(name).split("/") if p)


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
    ) -> None:
        if not 1 <= int(jpeg_quality) <= 100:
            raise RecordingError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.features = features
        self.K = intrinsics if intrinsics is not None else DEFAULT_INTRINSICS
        self.wMo = as_matrix(wMo)
        self.jpeg_quality = int(jpeg_quality)
        self._error_paths = [f"plots/error/{_entity_part(lab)}" for lab in features.labels]
        self._path: list[np.ndarray] = []
        self._steps = 0
        self._closed = False
        self.rec = rr.RecordingStream("vservo-sim", recording_id=f"{scenario_name}-{os.getpid()}-{id(self):x}")
        self.rec.save(str(self.path))
        self.rec.set_log_time_enabled(False)
        self.rec.send_recording_name(scenario_name)
        self._log_static(scenario_name, targets, image_plane_distance)
        self.rec.send_blueprint(blueprint())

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
        rec.log("world/camera_start/image", pinhole, static=True)
        rec.log(f"{IMAGE}/border", rr.LineStrips2D([image_border(K)], colors=(128, 128, 128)), static=True)
        for lab, ent in zip(self.features.labels, self._error_paths):
            rec.log(ent, rr.SeriesLines(names=lab), static=True)
            rec.log(ent.replace("plots/error/", "plots/measurement_error/", 1), rr.SeriesLines(names=lab), static=True)
        rec.log("plots/error_norm", rr.SeriesLines(names="||s - s_d||", colors=(255, 255, 255)), static=True)
        for lab, color in zip(TWIST_LABELS, TWIST_COLORS):
            rec.log(f"plots/T_S/{lab}", rr.SeriesLines(names=lab, colors=color), static=True)

    # -- per step ------------------------------------------------------------------------------------------

    def _vector(self, name: str, x: Any, n: int) -> np.ndarray:
        v = np.asarray(x, dtype=float).reshape(-1)
        if v.shape != (n,):
            raise RecordingError(f"{name}: expected {n} values, got {v.size}")
        return v

    def _draw(self, s: np.ndarray) -> Drawing2D:
        out = Drawing2D()
        for f, sl in zip(self.features.features, self.features.slices):
            out.extend(draw_feature(f.labels, s[sl], self.K))
        return out

    def _log_drawing(self, name: str, d: Drawing2D, color: tuple[int, ...], radius: float) -> None:
        ent = f"{IMAGE}/features/{name}"
        self.rec.log(f"{ent}/lines", rr.LineStrips2D(d.strips, colors=color, radii=radius))
        self.rec.log(f"{ent}/points", rr.Points2D(d.points, colors=color, radii=2.5 * radius))

    def _log_image(self, image: np.ndarray) -> None:
        import cv2

        img = np.asarray(image)
        if img.ndim not in (2, 3) or img.shape[:2] != (self.K.height, self.K.width):
            raise RecordingError(
                f"image of shape {img.shape}: expected {self.K.height}x{self.K.width} (the intrinsics' size)"
            )
        if img.dtype != np.uint8:
            img = np.clip(img, 0, 255).astype(np.uint8)
        if img.ndim == 3 and img.shape[2] == 3:
            img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise RecordingError(f"JPEG encoding failed for an image of shape {img.shape}")
        self.rec.log(f"{IMAGE}/rgb", rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg", draw_order=-10))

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

        Args:
            iteration, t: the period's index and time (s).
            s, s_d, error: current and desired features and the error ``s - s_d`` (angles wrapped).
            error_norm: ``||s - s_d||``.
            T_S: the camera screw ``(v, omega)`` applied (Eq. 3).
            wMc: the camera pose in the world.
            image: the camera image (H, W, 3) RGB or (H, W) grey, uint8, of the intrinsics' size.
            scalars: extra series, e.g. ``{"qdot/0": ..., "cond_J": ...}``, logged under ``plots/extra``.
            s_true: the exact features when ``s`` is measured: drawn, and ``s - s_true`` plotted.
        """
        if self._closed:
            raise RecordingError("log_step on a closed Recorder")
        n = self.features.size
        s, s_d, e = self._vector("s", s, n), self._vector("s_d", s_d, n), self._vector("error", error, n)
        T_S = self._vector("T_S", T_S, 6)
        M = as_matrix(wMc)
        rec = self.rec
        rec.set_time("iteration", sequence=int(iteration))
        rec.set_time("time", duration=float(t))

        rec.log("world/camera", rr.Transform3D(translation=M[:3, 3], mat3x3=M[:3, :3]))
        if self._steps == 0:
            rec.log("world/camera_start", rr.Transform3D(translation=M[:3, 3], mat3x3=M[:3, :3]), static=True)
        self._path.append(M[:3, 3].copy())
        path = np.asarray(self._path)
        if len(path) > MAX_PATH_VERTICES:
            stride = -(-len(path) // MAX_PATH_VERTICES)
            path = np.vstack([path[:-1:stride], path[-1:]])
        rec.log("world/camera_path", rr.LineStrips3D([path], colors=PATH_COLOR, radii=0.002))

        if image is not None:
            self._log_image(image)
        self._log_drawing("current", self._draw(s), CURRENT_COLOR, 1.5)
        self._log_drawing("desired", self._draw(s_d), DESIRED_COLOR, 1.5)

        for ent, v in zip(self._error_paths, e):
            rec.log(ent, rr.Scalars(v))
        rec.log("plots/error_norm", rr.Scalars(float(error_norm)))
        for lab, v in zip(TWIST_LABELS, T_S):
            rec.log(f"plots/T_S/{lab}", rr.Scalars(v))
        if s_true is not None:
            s_true = self._vector("s_true", s_true, n)
            self._log_drawing("true", self._draw(s_true), TRUE_COLOR, 0.75)
            for ent, v in zip(self._error_paths, self.features.error(s, s_true)):
                rec.log(ent.replace("plots/error/", "plots/measurement_error/", 1), rr.Scalars(v))
        for name, v in (scalars or {}).items():
            rec.log(f"plots/extra/{_entity_part(name)}", rr.Scalars(float(v)))
        self._steps += 1

    def log_robot(self, link_poses: Mapping[str, np.ndarray]) -> None:
        """Log the robot's link frames (each a 4x4 pose in the world) and a stick figure through them."""
        if self._closed:
            raise RecordingError("log_robot on a closed Recorder")
        if not link_poses:
            return
        names = list(link_poses)
        Ms = [as_matrix(link_poses[k]) for k in names]
        origins = np.array([M[:3, 3] for M in Ms])
        for k, M in zip(names, Ms):
            self.rec.log(f"world/robot/{_entity_part(k)}", rr.Transform3D(translation=M[:3, 3], mat3x3=M[:3, :3]))
        self.rec.log("world/robot/skeleton", rr.LineStrips3D([origins], colors=(200, 200, 200), radii=0.01))
        self.rec.log("world/robot/joints", rr.Points3D(origins, labels=names, radii=0.015))

    def log_joint_velocities(self, qdot) -> None:
        """Log joint velocities as ``plots/extra/qdot/<i>`` (on the current step's time)."""
        for i, v in enumerate(np.asarray(qdot, dtype=float).reshape(-1)):
            self.rec.log(f"plots/extra/qdot/{i}", rr.Scalars(v))

    @property
    def steps(self) -> int:
        """Number of steps logged so far."""
        return self._steps

    def close(self) -> None:
        """Flush and finish the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.rec.flush()
        self.rec.disconnect()
        log.info("recorded %d steps to %s", self._steps, self.path)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def blueprint() -> rrb.Blueprint:
    """The Figure 6 layout: top the 3D scene, middle the image, bottom errors, error norm and T_S."""
    image_view = rrb.Spatial2DView(origin=IMAGE, name="image")
    plots = rrb.Horizontal(
        rrb.TimeSeriesView(origin="plots/error", name="s - s_d"),
        rrb.TimeSeriesView(origin="plots/error_norm", name="||s - s_d||"),
        rrb.Tabs(
            rrb.TimeSeriesView(origin="plots/T_S", name="T_S"),
            rrb.TimeSeriesView(origin="plots/extra", name="extra"),
            rrb.TimeSeriesView(origin="plots/measurement_error", name="s - s_true"),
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
