"""A :class:`~.data.RunData` from a recording alone (what ``vservo-sim run --rrd`` wrote), in one pass over
its chunks. The per-step camera path strips are skipped (the path is the camera poses), and the images and
drawings are decoded only at the first and the last iteration."""

from __future__ import annotations

import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..record.entities import (
    BASE_PATH,
    CAMERA,
    CAMERA_PATH,
    COND_J,
    ERROR,
    ERROR_NORM,
    IMAGE,
    PHASE,
    QDOT,
    ROOM_DOCUMENT,
    SCENARIO,
    SKELETON,
    SUMMARY_ENTITY,
    T_S_SERIES,
    TARGETS,
    TWIST_LABELS,
    WRITER_ENTITY,
)
from ..record.reader import check_ours, check_writer, json_document, open_recording
from .data import ImageView, RunData

_ERROR, _QDOT = f"/{ERROR}/", f"/{QDOT}/"


class _Rows:
    """Rows of one non-static entity, gathered over chunks: (iteration, time) and the record batches."""

    def __init__(self) -> None:
        self.parts: list[tuple[np.ndarray, np.ndarray, Any]] = []

    def add(self, batch) -> None:
        its = batch.column("iteration").to_numpy(zero_copy_only=False).astype(np.int64)
        t = batch.column("time").cast("int64").to_numpy(zero_copy_only=False) * 1e-9
        self.parts.append((its, t, batch))

    def values(self, component: str, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(iterations, times, values (rows, width)) of a fixed-size component, sorted by iteration."""
        its, ts, vals = [], [], []
        for i, t, b in self.parts:
            if component not in b.schema.names:
                continue
            col = b.column(component)
            flat = col.flatten()
            while hasattr(flat, "flatten") and str(flat.type).startswith(("list", "fixed_size_list")):
                flat = flat.flatten()
            v = np.asarray(flat.to_numpy(zero_copy_only=False), dtype=float)
            if v.size != len(i) * width:  # null or ragged rows: keep those with one value set
                rows = [np.asarray(np.ravel(x), float) if x is not None else None for x in col.to_pylist()]
                keep = [k for k, x in enumerate(rows) if x is not None and x.size == width]
                i, t, v = i[keep], t[keep], np.array([rows[k] for k in keep]).ravel()
            its.append(i), ts.append(t), vals.append(v.reshape(-1, width))
        if not its:
            return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, width))
        i, t, v = np.concatenate(its), np.concatenate(ts), np.concatenate(vals)
        order = np.argsort(i, kind="stable")
        return i[order], t[order], v[order]

    def cell_at(self, component: str, iteration: int, *, before: bool = True):
        """The value of ``component`` at the latest row at or before ``iteration`` (at or after, when not
        ``before``), as Python objects, and its iteration; (None, None) when there is none."""
        best = None
        for i, _, b in self.parts:
            if component not in b.schema.names:
                continue
            ok = np.flatnonzero(i <= iteration) if before else np.flatnonzero(i >= iteration)
            if ok.size == 0:
                continue
            k = ok[np.argmax(i[ok])] if before else ok[np.argmin(i[ok])]
            if best is None or (i[k] > best[0] if before else i[k] < best[0]):
                best = (int(i[k]), b, int(k))
        if best is None:
            return None, None
        return best[1].column(component)[best[2]].as_py(), best[0]


def _reindex(its: np.ndarray, vals: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``vals`` (rows at ``its``) on the iterations ``axis``, NaN where a row is missing."""
    out = np.full((len(axis),) + vals.shape[1:], np.nan)
    if len(its):
        pos = np.searchsorted(axis, its)
        ok = (pos < len(axis)) & (axis[np.minimum(pos, len(axis) - 1)] == its)
        out[pos[ok]] = vals[ok]
    return out


def _static_text(batch) -> str:
    return batch.column("TextDocument:text").to_pylist()[0][0]


def read_run(path: str | os.PathLike, transitions: list[tuple[int, str]] | None = None) -> RunData:
    """Everything the report shows, from the recording at ``path``.

    Args:
        path: a ``.rrd`` file written by :class:`~vservo_sim.record.Recorder`.
        transitions: phase or task changes to mark, as ``(iteration, name)``; None reads them from the
            recording's ``phase`` entity (:meth:`~vservo_sim.record.Recorder.log_phase`).

    A run that ended before its first period (lost or diverged at once) gives empty series: the figure then
    shows the scene and what the recording holds.

    Raises:
        InputError: the file is missing, not a recording, a recording of another program, or was written by a
            newer recording format or Rerun.
    """
    p = Path(path)
    store, _footer = open_recording(p)
    rows: dict[str, _Rows] = defaultdict(_Rows)
    static: dict[str, Any] = {}
    for ch in store.stream():
        ep = ch.entity_path
        if ep.startswith("/__") or ep == f"/{CAMERA_PATH}":
            continue
        b = ch.to_record_batch()
        if ch.is_static:
            static[ep] = b
        elif "iteration" in b.schema.names and "time" in b.schema.names:
            rows[ep].add(b)
    writer = _document(p, WRITER_ENTITY, static)
    check_writer(p, writer)
    check_ours(p, set(static) | set(rows), writer)
    summary = _document(p, SUMMARY_ENTITY, static)
    its, t, en = rows[f"/{ERROR_NORM}"].values("Scalars:scalars", 1)
    series = {}  # label -> entity of its s - s_d series (the label is the series' static name)
    for ep in sorted(e for e in rows if e.startswith(_ERROR)):
        series[_series_name(static.get(ep)) or ep[len(_ERROR) :]] = ep
    labels = list((writer or {}).get("labels") or [])
    if set(labels) != set(series):
        labels = list(series)
    error = (
        np.column_stack([_reindex(*_pick(rows[series[lab]]), its)[:, 0] for lab in labels])
        if labels
        else np.zeros((len(its), 0))
    )
    T_S = np.column_stack([_reindex(*_pick(rows[f"/{T_S_SERIES}/{lab}"]), its)[:, 0] for lab in TWIST_LABELS])
    ci, _, trans = rows[f"/{CAMERA}"].values("Transform3D:translation", 3)
    _, _, mats = rows[f"/{CAMERA}"].values("Transform3D:mat3x3", 9)
    wMc_rows = np.tile(np.eye(4), (len(ci), 1, 1))
    if len(mats) == len(ci):
        wMc_rows[:, :3, :3] = mats.reshape(-1, 3, 3).transpose(0, 2, 1)  # Rerun stores a Mat3x3 column-major
    wMc_rows[:, :3, 3] = trans
    wMc = _reindex(ci, wMc_rows, its)
    qdot_eps = sorted((ep for ep in rows if ep.startswith(_QDOT)), key=lambda e: int(e[len(_QDOT) :] or 0))
    qdot = np.column_stack([_reindex(*_pick(rows[ep]), its)[:, 0] for ep in qdot_eps]) if qdot_eps else None
    qdot_names = [_series_name(static.get(ep)) for ep in qdot_eps]
    room = _document(p, ROOM_DOCUMENT, static)
    cond = _reindex(*_pick(rows[f"/{COND_J}"]), its)[:, 0] if f"/{COND_J}" in rows else None
    K, width, height = _pinhole(static.get(f"/{IMAGE}"))
    targets, points = _targets(static)
    if transitions is None:
        transitions = _phases(rows.get(f"/{PHASE}"))
    first, last = (int(its[0]), int(its[-1])) if len(its) else (0, 0)
    return RunData(
        name=_scenario_name(static.get(f"/{SCENARIO}")) or p.stem,
        t=t, iterations=its, labels=labels, error=error, error_norm=en[:, 0], T_S=T_S, wMc=wMc,
        K=K, width=width, height=height, targets=targets, target_points=points,
        start=_view(rows, first), end=_view(rows, last),
        robot_start=_strip(rows, f"/{SKELETON}", first, before=False),
        robot_end=_strip(rows, f"/{SKELETON}", last),
        base_path=_strip(rows, f"/{BASE_PATH}", last),
        qdot=qdot, cond_J=cond, transitions=list(transitions), summary=summary,
        qdot_names=qdot_names if qdot_names and all(qdot_names) else None,
        room=list((room or {}).get("boxes") or []), robot_poses=_strips(rows, f"/{SKELETON}"),
    )  # fmt: skip


def _series_name(batch) -> str | None:
    """The name a series' static ``SeriesLines`` gives it, or None."""
    if batch is None or "SeriesLines:names" not in batch.schema.names:
        return None
    names = batch.column("SeriesLines:names").to_pylist()[0]
    return str(names[0]) if names else None


def _strips(rows: dict[str, _Rows], entity: str) -> list[tuple[int, np.ndarray]]:
    """Every ``(iteration, strip (m, 3))`` that ``entity`` draws (the robot at each view step), in order."""
    if entity not in rows:
        return []
    out = []
    for i, _, b in rows[entity].parts:
        if "LineStrips3D:strips" not in b.schema.names:
            continue
        for k, cell in zip(i.tolist(), b.column("LineStrips3D:strips").to_pylist()):
            if cell:
                out.append((int(k), np.asarray(cell[0], float).reshape(-1, 3)))
    return sorted(out, key=lambda x: x[0])


def _document(p: Path, entity: str, static: dict[str, Any]) -> dict[str, Any] | None:
    return json_document(p, entity, static[f"/{entity}"]) if f"/{entity}" in static else None


def _pick(r: _Rows) -> tuple[np.ndarray, np.ndarray]:
    i, _, v = r.values("Scalars:scalars", 1)
    return i, v


def _pinhole(batch) -> tuple[np.ndarray, int, int]:
    if batch is None:
        from ..record.recorder import DEFAULT_INTRINSICS as K0

        return K0.K, K0.width, K0.height
    K = np.array(batch.column("Pinhole:image_from_camera").to_pylist()[0][0], float).reshape(3, 3).T
    w, h = batch.column("Pinhole:resolution").to_pylist()[0][0]
    return K, int(round(w)), int(round(h))


def _targets(static: dict[str, Any]) -> tuple[list[np.ndarray], np.ndarray]:
    strips, points = [], []
    for ep, b in static.items():
        if not ep.startswith(f"/{TARGETS}/"):
            continue
        if "LineStrips3D:strips" in b.schema.names:
            strips += [np.asarray(s, float).reshape(-1, 3) for s in b.column("LineStrips3D:strips").to_pylist()[0]]
        if "Points3D:positions" in b.schema.names:
            points += [np.asarray(b.column("Points3D:positions").to_pylist()[0], float).reshape(-1, 3)]
    return strips, np.vstack(points) if points else np.zeros((0, 3))


def _scenario_name(batch) -> str | None:
    if batch is None:
        return None
    return _static_text(batch).splitlines()[0].lstrip("# ").strip() or None


def _phases(r: _Rows | None) -> list[tuple[int, str]]:
    """``(iteration, name)`` of each row of a ``phase`` text entity (TextLog or TextDocument)."""
    if r is None:
        return []
    out = []
    for i, _, b in r.parts:
        col = next((c for c in ("TextLog:text", "TextDocument:text") if c in b.schema.names), None)
        if col is not None:
            out += [(int(k), str(v[0] if isinstance(v, list) else v)) for k, v in zip(i, b.column(col).to_pylist())]
    return sorted(out)


def _drawing(rows: dict[str, _Rows], name: str, iteration: int) -> tuple[list[np.ndarray], np.ndarray]:
    ent = f"/{IMAGE}/features/{name}"
    strips, _ = rows[f"{ent}/lines"].cell_at("LineStrips2D:strips", iteration) if f"{ent}/lines" in rows else (None, 0)
    pts, _ = rows[f"{ent}/points"].cell_at("Points2D:positions", iteration) if f"{ent}/points" in rows else (None, 0)
    return (
        [np.asarray(s, float).reshape(-1, 2) for s in strips or []],
        np.asarray(pts or [], float).reshape(-1, 2),
    )


def _strip(rows: dict[str, _Rows], entity: str, iteration: int, *, before: bool = True) -> np.ndarray | None:
    """The 3D strip ``(m, 3)`` that ``entity`` draws at ``iteration`` (its latest row at or before it; at or
    after it, when not ``before``: the view is logged at one step in ``view_every``), or None."""
    if entity not in rows:
        return None
    cell, _ = rows[entity].cell_at("LineStrips3D:strips", iteration, before=before)
    return None if not cell else np.asarray(cell[0], float).reshape(-1, 3)


def _view(rows: dict[str, _Rows], iteration: int) -> ImageView:
    """The image at ``iteration``: the latest JPEG at or before it (the first one for the start), and the
    current and desired features drawn at that iteration."""
    image = None
    if f"/{IMAGE}/rgb" in rows:
        r = rows[f"/{IMAGE}/rgb"]
        blob, _ = r.cell_at("EncodedImage:blob", iteration)
        if blob is None:
            blob, _ = r.cell_at("EncodedImage:blob", iteration, before=False)
        if blob is not None:
            import cv2

            bgr = cv2.imdecode(np.frombuffer(bytes(blob[0]), np.uint8), cv2.IMREAD_COLOR)
            image = None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    return ImageView(iteration, image, _drawing(rows, "current", iteration), _drawing(rows, "desired", iteration))
