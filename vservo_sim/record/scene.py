"""Opening a recording: the Rerun stream and its file, the static scene, the blueprint and the writer.

One home for what the writer needs before the first step, whichever side writes: the caller's process
(``Recorder(worker="thread")`` or ``"inline"``) or the recording's own process (``worker="process"``,
:mod:`.child`). Everything here is picklable data in, a :class:`~.writer._Writer` out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from ..features import Feature, FeatureSet
from ..pinhole.draw import draw_target, image_border
from ..pinhole.intrinsics import Intrinsics
from .entities import (
    AXIS_LENGTH,
    BASE_PATH,
    CAMERA,
    CAMERA_PATH,
    CAMERA_START,
    COND_J,
    ERROR_NORM,
    IMAGE,
    JOINTS,
    QDOT,
    ROOM,
    ROOM_DOCUMENT,
    SCENARIO,
    SKELETON,
    T_S_SERIES,
    TARGETS,
    TWIST_LABELS,
    WORLD,
    WRITER_ENTITY,
)
from .layout import blueprint
from .metadata import log_json, recording_json, writer_info
from .writer import _Writer

CURRENT_COLOR = (40, 220, 60)
DESIRED_COLOR = (230, 40, 40)
TRUE_COLOR = (250, 250, 250, 160)
TARGET_COLOR = (240, 170, 30)
PATH_COLOR = (80, 160, 255)
BASE_PATH_COLOR = (255, 120, 200)
ROBOT_COLOR = (200, 200, 200)
ROOM_COLOR = (150, 150, 160, 60)
TWIST_COLORS = ((230, 60, 60), (60, 200, 60), (60, 100, 240), (240, 160, 40), (170, 80, 220), (40, 200, 200))
#: (colour, line radius in pixels) of each drawn feature set; points are drawn 2.5 times wider.
DRAWINGS = {"current": (CURRENT_COLOR, 1.5), "desired": (DESIRED_COLOR, 1.5), "true": (TRUE_COLOR, 0.75)}


@dataclass(frozen=True)
class Opening:
    """What a recording is opened with (checked by :class:`~.recorder.Recorder` before it gets here)."""

    path: Path
    recording_id: str
    scenario_name: str
    features: FeatureSet
    targets: Sequence[Feature]
    K: Intrinsics
    K_believed: Intrinsics | None  #: what the controller reads pixels with (None: K), for the current and desired
    wMo: np.ndarray
    jpeg_quality: int
    image_plane_distance: float
    qdot_names: tuple[str, ...] = ()  #: the joint velocity series' names, with their units
    room: tuple[dict, ...] = ()  #: the scene's fixed boxes (:func:`vservo_sim.sim.room.room_boxes`)


def open_stream(o: Opening) -> _Writer:
    """Start writing ``o.path``: a new stream saved to the file, the static scene and the blueprint logged.
    Returns the writer of the per-step content (its ``rec`` is the stream)."""
    rec = rr.RecordingStream("vservo-sim", recording_id=o.recording_id)
    rec.save(str(o.path))
    rec.set_log_time_enabled(False)
    rec.send_recording_name(o.scenario_name)
    writer = _Writer(rec, o.features, o.K, o.jpeg_quality, K_believed=o.K_believed)
    _log_static(writer, o)
    rec.send_blueprint(blueprint())
    return writer


def _log_static(writer: _Writer, o: Opening) -> None:
    rec, K, features = writer.rec, o.K, o.features
    log_json(rec, WRITER_ENTITY, recording_json(writer_info(features.labels)))
    lines = [f"# {o.scenario_name}", "", "features:"] + [f"- {f.describe()}" for f in features.features]
    rec.log(SCENARIO, rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for k, target in enumerate(o.targets):
        d = draw_target(target, o.wMo)
        ent = f"{TARGETS}/{k}_{getattr(target, 'kind', 'target') or 'target'}"
        if d.strips:
            rec.log(f"{ent}/lines", rr.LineStrips3D(d.strips, colors=TARGET_COLOR, radii=0.003), static=True)
        if d.points:
            rec.log(f"{ent}/points", rr.Points3D(d.points, colors=TARGET_COLOR, radii=0.01), static=True)
    pinhole = rr.Pinhole(
        image_from_camera=K.K,
        resolution=[K.width, K.height],
        camera_xyz=rr.ViewCoordinates.RDF,
        image_plane_distance=o.image_plane_distance,
    )
    rec.log(IMAGE, pinhole, static=True)
    rec.log(CAMERA, rr.TransformAxes3D(AXIS_LENGTH), static=True)
    rec.log(f"{CAMERA_START}/image", pinhole, static=True)
    rec.log(f"{IMAGE}/border", rr.LineStrips2D([image_border(K)], colors=(128, 128, 128)), static=True)
    rec.log(f"{IMAGE}/rgb", rr.EncodedImage.from_fields(draw_order=-10.0), static=True)
    for name, (color, radius) in DRAWINGS.items():  # per-step rows carry only the geometry
        ent = f"{IMAGE}/features/{name}"
        rec.log(f"{ent}/lines", rr.LineStrips2D.from_fields(colors=color, radii=radius), static=True)
        rec.log(f"{ent}/points", rr.Points2D.from_fields(colors=color, radii=2.5 * radius), static=True)
    rec.log(CAMERA_PATH, rr.LineStrips3D.from_fields(colors=PATH_COLOR, radii=0.002), static=True)
    rec.log(SKELETON, rr.LineStrips3D.from_fields(colors=ROBOT_COLOR, radii=0.01), static=True)
    rec.log(BASE_PATH, rr.LineStrips3D.from_fields(colors=BASE_PATH_COLOR, radii=0.004), static=True)
    rec.log(JOINTS, rr.Points3D.from_fields(radii=0.015), static=True)
    for lab, ent, meas in zip(features.labels, writer.error_paths, writer.measurement_paths):
        rec.log(ent, rr.SeriesLines(names=lab), static=True)
        rec.log(meas, rr.SeriesLines(names=lab), static=True)
    rec.log(ERROR_NORM, rr.SeriesLines(names="||s - s_d||", colors=(255, 255, 255)), static=True)
    rec.log(COND_J, rr.SeriesLines(names="cond(J)"), static=True)
    for j, name in enumerate(o.qdot_names):
        rec.log(f"{QDOT}/{j}", rr.SeriesLines(names=name), static=True)
    if o.room:
        _log_room(rec, o.room)
    for lab, color in zip(TWIST_LABELS, TWIST_COLORS):
        rec.log(f"{T_S_SERIES}/{lab}", rr.SeriesLines(names=lab, colors=color), static=True)


def _log_room(rec: rr.RecordingStream, room: Sequence[dict]) -> None:
    """The scene's fixed boxes: drawn for the viewer (faint), and as a JSON document for the report."""
    import json

    rec.log(
        f"{ROOM}/boxes",
        rr.Boxes3D(
            centers=[b["centre"] for b in room], half_sizes=[b["half_sizes"] for b in room],
            quaternions=[b["quat_xyzw"] for b in room], colors=ROOM_COLOR,
            labels=[b["name"] for b in room], fill_mode="solid",
        ),
        static=True,
    )  # fmt: skip
    log_json(rec, ROOM_DOCUMENT, json.dumps({"boxes": list(room)}))
