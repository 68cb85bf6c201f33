"""Buffered rows and how they become Rerun component columns (one ``send_columns`` per entity and flush)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rerun as rr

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
