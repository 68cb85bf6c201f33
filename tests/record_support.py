"""Test support for the recordings: steps and runs to record, and the file read back (Rerun's own reader).

Two sets of inputs: ``step``/``recorder`` (four points, a 64x48 image: quick to log by the hundred, for the
closing, replay and signal tests) and ``record_run`` (a 640x480 run of ``STEPS`` steps with images, links and
scalars, for the content tests)."""

from __future__ import annotations

import json
import os
import signal
import warnings
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from vservo_sim.features import FeatureSet, Point
from vservo_sim.geometry import inverse, pose
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.record import Recorder

SQUARE = [Point(p) for p in ([-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0])]

# -- many quick steps ---------------------------------------------------------------------------------------

#: The small image plane of :func:`step` and :func:`recorder`.
STEP_K = Intrinsics.from_fovy(60.0, 64, 48)


def step(i: int) -> dict:
    """log_step arguments of step i (four points, a small image)."""
    z = np.full(8, 0.01 * i)
    img = np.full((STEP_K.height, STEP_K.width, 3), i % 256, np.uint8)
    return dict(iteration=i, t=0.04 * i, s=z, s_d=z, error=z, error_norm=0.1 / (i + 1), T_S=np.zeros(6),
                wMc=pose([0.0, 0.0, -1.0 + 0.01 * i]), image=img)  # fmt: skip


def recorder(path: Path, **kw) -> Recorder:
    """A recorder of the four points on :data:`STEP_K`."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    return Recorder(path, scenario_name="close", features=fs, targets=SQUARE, intrinsics=STEP_K, wMo=np.eye(4), **kw)


#: Steps of :func:`record` by default: past two flushes of the buffered series (``FLUSH_EVERY = 200``).
FLUSHED_STEPS = 450


def record(path: Path, summary: dict | None, steps: int = FLUSHED_STEPS, **kw) -> None:
    """Record ``steps`` of :func:`step` and close with ``summary``."""
    rec = recorder(path, **kw)
    for i in range(steps):
        rec.log_step(**step(i))
    rec.close(summary)


def kill_recording_process(rec: Recorder) -> None:
    """SIGKILL the recording process of ``rec`` (worker="process") and reap it."""
    os.kill(rec._sink.pid, signal.SIGKILL)
    rec._sink._proc.wait(10)


# -- a run with images, links and scalars -------------------------------------------------------------------

K = Intrinsics.from_fovy(60.0, 640, 480)
STEPS = 12
wMo = pose([0.3, -0.2, 0.1], [0.0, 0.0, 0.4])


def camera_at(i: int) -> np.ndarray:
    """cMo of step i: the camera approaching the object."""
    return pose([0.05, 0.02, 1.2 - 0.03 * i], [0.1, -0.05, 0.2])


def frame(i: int) -> np.ndarray:
    """A distinct RGB image for step i (red disc on a blue background)."""
    img = np.zeros((K.height, K.width, 3), np.uint8)
    img[...] = (20, 40, 200)
    cv2.circle(img, (200 + 10 * i, 240), 60, (230, 30, 30), -1)
    return img


def links_at(i: int) -> dict[str, np.ndarray]:
    """World poses of three robot links at step i."""
    return {"base": np.eye(4), "shoulder": pose([0.0, 0.0, 0.3 + 0.01 * i]), "camera": wMo @ inverse(camera_at(i))}


def record_run(
    path,
    features: FeatureSet,
    targets,
    *,
    images: bool,
    intrinsics=K,
    s_true: bool = False,
    robot: bool = False,
    scalars: bool = True,
    deferred: bool = False,
    **kw,
) -> list[dict]:
    """Record STEPS steps (with the robot's links when robot, qdot and cond(J) when scalars; when deferred, as
    the runner does: each step logged deferred, hand_over() before the next); return what was logged at each
    step."""
    logged = []
    kw.setdefault("view_every", 1)
    with Recorder(
        path, scenario_name="four-points", features=features, targets=targets, intrinsics=intrinsics, wMo=wMo, **kw
    ) as rec:
        for i in range(STEPS):
            if deferred:
                rec.hand_over()
            cMo = camera_at(i)
            s = features.project(cMo)
            e = features.error(s)
            step = dict(
                iteration=i,
                t=0.05 * i,
                s=s,
                s_d=features.s_d,
                error=e,
                error_norm=float(np.linalg.norm(e)),
                T_S=0.01 * np.arange(1, 7) * (i + 1),
                wMc=wMo @ inverse(cMo),
                image=frame(i) if images and i % 2 == 0 else None,
                scalars={"cond_J": 2.0 + i} | {f"qdot/{j}": -0.1 * i * (j + 1) for j in range(6)} if scalars else None,
                s_true=s + 1e-3 if s_true else None,
            )
            rec.log_step(**step, deferred=deferred)
            if robot:
                rec.log_robot(links_at(i))
            logged.append(step)
        rec.close({"status": "max_iterations", "iterations": STEPS})  # the with block's close then does nothing
    return logged


# -- the file read back ---------------------------------------------------------------------------------------


def has_footer(path: Path) -> bool:
    """Whether the file ends with Rerun's footer (what `rerun rrd verify` asks of a finished file)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            rr.chunk.RrdReader(path).store()
        except RuntimeError:
            return False
    return True


def static_json(path: Path, entity: str):
    """The JSON document logged statically at ``entity``, or None."""
    for ch in rr.chunk.RrdReader(path).stream().collect().stream():
        if ch.entity_path == "/" + entity and ch.is_static:
            return json.loads(ch.to_record_batch().column("TextDocument:text").to_pylist()[0][0])
    return None


def iterations(path: Path, entity: str | None = "/plots/error_norm") -> list[int]:
    """The iterations that ``entity`` (any entity when None) holds rows of, sorted, without repeats."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = list(rr.chunk.RrdReader(path).stream().collect().stream())
    out: set[int] = set()
    for ch in chunks:
        if (entity is None or ch.entity_path == entity) and not ch.is_static:
            names = ch.to_record_batch().schema.names
            out |= set(ch.to_record_batch().column("iteration").to_pylist()) if "iteration" in names else set()
    return sorted(out)


def columns(path, entity: str, component: str) -> tuple[list[int], list]:
    """The (iteration, value) rows of one component of one entity, straight from rr.chunk.RrdReader."""
    its, vals = [], []
    for ch in rr.chunk.RrdReader(path).stream().collect().stream():
        if ch.entity_path != entity or ch.is_static:
            continue
        b = ch.to_record_batch()
        if component in b.schema.names:
            its += b.column("iteration").to_pylist()
            vals += b.column(component).to_pylist()
    order = np.argsort(its)
    return [its[k] for k in order], [vals[k] for k in order]


def decode(blob) -> np.ndarray:
    """The RGB image of one EncodedImage:blob cell read back."""
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(bytes(blob[0]), np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
