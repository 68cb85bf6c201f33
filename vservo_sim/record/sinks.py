"""Where a :class:`~.recorder.Recorder` hands its items: written inline, by a thread, or by a process (:mod:`.child`).

A sink takes items in order (``submit``), reports a failure of its writer through the recorder's ``fail``
callback, and at the end (``finish``) writes everything, logs the summary and finishes the file, waiting at
most ``CLOSE_TIMEOUT`` for a worker.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Protocol

from .entities import SUMMARY_ENTITY
from .items import _STOP, _Batch, _describe
from .metadata import log_json
from .writer import _work, _Writer

log = logging.getLogger(__package__)

#: Batches waiting for a worker before log_step blocks (a batch: the steps from one view step to the next,
#: one 640x480 RGB image of about 0.9 MB in each).
QUEUE_BATCHES = 8
#: Longest :meth:`Sink.finish` waits for a worker to write what is queued (s) before finishing without it
#: (a worker that hangs must not hang the caller's exit).
CLOSE_TIMEOUT = 30.0
#: How often a caller blocked on a full queue checks that the worker is still alive (s).
POLL = 0.2

Fail = Callable[[str, Exception], None]


class Sink(Protocol):
    #: Whether the recorder hands items over in batches (a worker), or one at a time (inline).
    batches: bool

    def submit(self, batch: _Batch, *, deadline: float | None = None) -> bool:
        """Hand ``batch`` over in order; False when the worker is gone or ``deadline`` (monotonic) passed."""

    def poll(self) -> None:
        """Report, through ``fail``, any failure of the worker not reported yet."""

    def stopped(self) -> str:
        """Why the worker is gone (for the caller's error), or ``""``."""

    def finish(self, summary_text: str | None) -> None:
        """Write everything, log the summary, finish the file; at most ``CLOSE_TIMEOUT`` for a worker."""


def put_until(q: queue.Queue, item: object, *, gone: Callable[[], bool], deadline: float | None) -> bool:
    """Put ``item`` on the bounded ``q``, waiting while it is full; False once ``gone()`` (the worker ended) or
    ``deadline`` (monotonic) passed."""
    while True:
        try:
            q.put(item, timeout=POLL)
            return True
        except queue.Full:
            if gone() or (deadline is not None and time.monotonic() > deadline):
                return False


def finish_stream(writer: _Writer, summary_text: str | None) -> None:
    """Log the summary (when given), flush and close the stream: the file gets Rerun's footer."""
    try:
        if summary_text is not None:
            log_json(writer.rec, SUMMARY_ENTITY, summary_text)
    finally:
        writer.rec.flush()
        writer.rec.disconnect()


class InlineSink:
    """Every item written inside the ``log_*`` call itself; a writer's exception is raised there."""

    batches = False

    def __init__(self, writer: _Writer, fail: Fail) -> None:
        self.writer, self._fail = writer, fail

    def submit(self, batch: _Batch, *, deadline: float | None = None) -> bool:
        for item in batch.items:
            try:
                self.writer.handle(item)
            except Exception as exc:  # reported as from a worker; the caller raises it at once
                self._fail(_describe(item), exc)
                break
        return True

    def poll(self) -> None:
        pass

    def stopped(self) -> str:
        return ""

    def finish(self, summary_text: str | None) -> None:
        try:
            self.writer.flush()
        except Exception as exc:
            self._fail("the final write", exc)
        finally:
            finish_stream(self.writer, summary_text)


class ThreadSink:
    """A worker thread of the caller's process draws, encodes and writes; ``submit`` copies into a bounded
    queue (a full one blocks the caller rather than dropping a step)."""

    batches = True

    def __init__(self, writer: _Writer, fail: Fail) -> None:
        self.writer, self._fail = writer, fail
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_BATCHES)
        self._drained = threading.Event()  # set by the worker once it has written everything, at _STOP
        self._thread = threading.Thread(
            target=_work, args=(self._queue.get, writer, fail, self._drained), name="vservo-record", daemon=True
        )
        self._thread.start()

    def submit(self, batch: _Batch | object, *, deadline: float | None = None) -> bool:
        return put_until(self._queue, batch, gone=lambda: not self._thread.is_alive(), deadline=deadline)

    def poll(self) -> None:
        pass  # the thread reports through fail itself

    def stopped(self) -> str:
        return "" if self._thread.is_alive() else " (its thread has ended)"

    def finish(self, summary_text: str | None) -> None:
        try:
            deadline = time.monotonic() + CLOSE_TIMEOUT
            if self._thread.is_alive() and self.submit(_STOP, deadline=deadline):
                self._thread.join(max(0.0, deadline - time.monotonic()))
            if self._thread.is_alive():
                self._fail("close", TimeoutError(f"the worker did not finish within {CLOSE_TIMEOUT:g} s"))
            elif not self._drained.is_set():  # it died before _STOP: write what it had buffered
                self._fail("close", RuntimeError("the worker stopped before writing every step"))
                try:
                    self.writer.flush()
                except Exception as exc:
                    log.error("recording: the buffered steps could not be written: %s", exc)
        finally:
            finish_stream(self.writer, summary_text)
