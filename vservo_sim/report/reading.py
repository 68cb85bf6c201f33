"""A :class:`~.data.RunData` from a recording alone (what ``vservo-sim run --rrd`` wrote), in one pass over
its chunks. The per-step camera path strips are skipped (the path is the camera poses), and the images and
drawings are decoded only at the first and the last iteration."""

from __future__ import annotations

import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..record.entities import IMAGE, TWIST_LABELS
from ..record.metadata import SUMMARY, WRITER
from ..record.replay import check_writer, json_document, open_recording
from .data import ImageView, RunData

_ERROR, _EXTRA, _QDOT = "/plots/error/", "/plots/extra/", "/plots/extra/qdot/"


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

    Raises:
        InputError: the file is missing or not a recording, was written by a newer recording format or Rerun,
            or holds no ``||s - s_d||`` series.
    """
    p = Path(path)
    store, _footer = open_recording(p)
    rows: dict[str, _Rows] = defaultdict(_Rows)
    static: dict[str, Any] = {}
    for ch in store.stream():
        ep = ch.entity_path
        if ep.startswith("/__") or ep == "/world/camera_path":
            continue
        b = ch.to_record_batch()
        if ch.is_static:
            static[ep] = b
        elif "iteration" in b.schema.names and "time" in b.schema.names:
            rows[ep].add(b)
    writer = json_document(p, WRITER, static[f"/{WRITER}"]) if f"/{WRITER}" in static else None
    check_writer(p, writer)
    summary = json_document(p, SUMMARY, static[f"/{SUMMARY}"]) if f"/{SUMMARY}" in static else None
    its, t, en = rows["/plots/error_norm"].values("Scalars:scalars", 1)
    if not len(its):
        raise InputError(f"{p}: no ||s - s_d|| series (plots/error_norm): not a recording of a vservo-sim run")
    series = {}  # label -> entity of its s - s_d series (the label is the series' static name)
    for ep in sorted(e for e in rows if e.startswith(_ERROR)):
        b = static.get(ep)
        names = (
            b.column("SeriesLines:names").to_pylist()[0]
            if b is not None and "SeriesLines:names" in b.schema.names
            else None
        )
        series[names[0] if names else ep[len(_ERROR) :]] = ep
    labels = list((writer or {}).get("labels") or [])
    if set(labels) != set(series):
        labels = list(series)
    error = (
        np.column_stack([_reindex(*_pick(rows[series[lab]]), its)[:, 0] for lab in labels])
        if labels
        else np.zeros((len(its), 0))
    )
    T_S = np.column_stack([_reindex(*_pick(rows[f"/plots/T_S/{lab}"]), its)[:, 0] for lab in TWIST_LABELS])
    ci, _, trans = rows["/world/camera"].values("Transform3D:translation", 3)
    _, _, mats = rows["/world/camera"].values("Transform3D:mat3x3", 9)
    wMc_rows = np.tile(np.eye(4), (len(ci), 1, 1))
    if len(mats) == len(ci):
        wMc_rows[:, :3, :3] = mats.reshape(-1, 3, 3).transpose(0, 2, 1)  # Rerun stores a Mat3x3 column-major
    wMc_rows[:, :3, 3] = trans
    wMc = _reindex(ci, wMc_rows, its)
    qdot_eps = sorted((ep for ep in rows if ep.startswith(_QDOT)), key=lambda e: int(e[len(_QDOT) :] or 0))
    qdot = np.column_stack([_reindex(*_pick(rows[ep]), its)[:, 0] for ep in qdot_eps]) if qdot_eps else None
    cond = _reindex(*_pick(rows[_EXTRA + "cond_J"]), its)[:, 0] if _EXTRA + "cond_J" in rows else None
    K, width, height = _pinhole(static.get(f"/{IMAGE}"))
    targets, points = _targets(static)
    if transitions is None:
        transitions = _phases(rows.get("/phase"))
    return RunData(
        name=_scenario_name(static.get("/scenario")) or p.stem,
        t=t, iterations=its, labels=labels, error=error, error_norm=en[:, 0], T_S=T_S, wMc=wMc,
        K=K, width=width, height=height, targets=targets, target_points=points,
        start=_view(rows, int(its[0])), end=_view(rows, int(its[-1])),
        robot_start=_strip(rows, "/world/robot/skeleton", int(its[0]), before=False),
        robot_end=_strip(rows, "/world/robot/skeleton", int(its[-1])),
        base_path=_strip(rows, "/world/robot/base_path", int(its[-1])),
        qdot=qdot, cond_J=cond, transitions=list(transitions), summary=summary,
    )  # fmt: skip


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
        if not ep.startswith("/world/targets/"):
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
