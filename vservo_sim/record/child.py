"""The recording's own process (``Recorder(worker="process")``, the default): the writer out of the control loop.

On a CPU-only machine the renderer (llvmpipe) runs on every core, and a writer thread in the control process
competes with it twice: for the cores, and for the interpreter lock whenever the loop's Python runs. Here the
drawing, the JPEG encoding, the buffering and Rerun's own threads live in a child process at a lower
priority (:data:`WORKER_NICE`): it takes the cores the single-threaded parts of the loop leave idle, and the
control process only pickles a batch of steps per view step (handed over right after the next frame is
rendered, when the runner drives it: ``Recorder.hand_over``) and queues it for a sender thread that writes it
to a pipe (an image goes out of band, by ``os.writev`` from the array's own memory: no copy beyond the one
that keeps the caller free to reuse its buffers). The sender thread, not the caller's, writes: a signal
handler that raises in the caller (the run's interruption) cannot cut a frame.

The pipe carries frames: ``<meta length, buffer count, buffer lengths...>`` (little-endian u64), a pickle
(protocol 5) and its out-of-band buffers. The first frame is the :class:`~.scene.Opening`; the child answers
``ready`` once the file is open with its static scene (or says why it cannot), then handles the batches in
order until :class:`~.items._Close`. A failure of its writer is reported at once (``failed``) and the rest
is drained, as by the thread worker. The child ignores SIGINT and SIGTERM (a terminal's Ctrl-C reaches the whole process
group): the caller's ``close`` finishes the file. If the caller dies, the pipe ends and the child finishes the
file with what it got, without a summary (replay calls it incomplete).

Run as ``python -m vservo_sim.record.child DATA_FD REPORT_FD`` by :class:`ProcessSink` only.
"""

from __future__ import annotations

import io
import logging
import os
import pickle
import queue
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..app.process import configure
from . import sinks
from .errors import RecordingError
from .items import _STOP, _Close
from .scene import Opening, open_stream
from .sinks import POLL, Fail, finish_stream, put_until
from .writer import _work

log = logging.getLogger(__package__)

#: Niceness of the recording process (0 = the caller's priority; 19 = the lowest): the renderer's threads
#: go first, and the child takes the cores they leave idle (``benchmarks/bench_loop.py``, 5 alternated rounds,
#: recorded / unrecorded per round: 0.97 at 19, 1.12 at 10, on a 2-core machine with llvmpipe). On a machine
#: saturated by other processes the child gets little CPU: the caller then waits on a full queue, at most
#: :data:`~.sinks.QUEUE_BATCHES` batches ahead, and the run goes at the recording's pace.
WORKER_NICE = 19
#: Longest the caller waits for the child to start and open the file (s): the interpreter and Rerun import.
OPEN_TIMEOUT = 120.0
#: Size asked for the data pipe (bytes; Linux caps it at /proc/sys/fs/pipe-max-size, 1 MiB by default):
#: a 640x480 image and dozens of steps fit in it while the child waits for a core.
PIPE_BYTES = 1 << 20
#: Buffers smaller than this stay inside the pickle (bytes).
_OUT_OF_BAND = 1 << 16
_U64 = struct.Struct("<Q")
_F_SETPIPE_SZ = 1031  # fcntl command (Linux)


class WorkerFailure(Exception):
    """A failure reported by the recording process: its exception's type name and message."""

    def __init__(self, type_name: str, message: str) -> None:
        super().__init__(message)
        self.type_name = type_name


def _frame(obj: object) -> list:
    """``obj`` as the buffers of one frame (header, pickle, out-of-band buffers)."""
    raws: list[memoryview] = []

    def out_of_band(buf: pickle.PickleBuffer) -> bool:
        raw = buf.raw()
        if raw.nbytes < _OUT_OF_BAND:
            return True  # in band
        raws.append(raw)
        return False

    meta = pickle.dumps(obj, protocol=5, buffer_callback=out_of_band)
    head = _U64.pack(len(meta)) + _U64.pack(len(raws)) + b"".join(_U64.pack(r.nbytes) for r in raws)
    return [head, meta, *raws]


def _read_frame(stream: io.RawIOBase | io.BufferedIOBase) -> object | None:
    """The next frame's object, or None at the end of the stream (a cut frame counts as the end)."""

    def exact(n: int) -> bytearray | None:
        buf = bytearray(n)
        view, got = memoryview(buf), 0
        while got < n:
            k = stream.readinto(view[got:])
            if not k:
                return None
            got += k
        return buf

    head = exact(16)
    if head is None:
        return None
    meta_len, n = _U64.unpack_from(head, 0)[0], _U64.unpack_from(head, 8)[0]
    lens = exact(8 * n) if n else bytearray()
    if lens is None:
        return None
    meta = exact(meta_len)
    buffers = [exact(_U64.unpack_from(lens, 8 * i)[0]) for i in range(n)]
    if meta is None or any(b is None for b in buffers):
        return None
    return pickle.loads(meta, buffers=buffers)


def _write_all(fd: int, buffers: list) -> None:
    """Blocking write of ``buffers`` in order (one frame), however many writes the pipe takes."""
    views = [memoryview(b).cast("B") for b in buffers]
    while views:
        views = _advance(views, os.writev(fd, views))


def _advance(views: list[memoryview], n: int) -> list[memoryview]:
    """``views`` without their first ``n`` bytes."""
    while n and views:
        if n >= views[0].nbytes:
            n -= views[0].nbytes
            views = views[1:]
        else:
            views = [views[0][n:], *views[1:]]
            n = 0
    return views


class ProcessSink:
    """The caller's side of the recording process: start it, stream batches of items to it, read its reports."""

    batches = True

    def __init__(self, opening: Opening, fail: Fail, *, nice: int = WORKER_NICE) -> None:
        self._fail = fail
        self.path = opening.path
        data_r, data_w = os.pipe()
        report_r, report_w = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(data_w, _F_SETPIPE_SZ, PIPE_BYTES)
        except (ImportError, OSError):
            pass  # the default pipe size works, with more waiting
        root = str(Path(__file__).resolve().parents[2])  # the folder holding vservo_sim, for the child's import
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "vservo_sim.record.child", str(data_r), str(report_w), str(int(nice))],
                pass_fds=(data_r, report_w), stdin=subprocess.DEVNULL, env=env,
            )  # fmt: skip
        except OSError as exc:
            for fd in (data_r, data_w, report_r, report_w):
                os.close(fd)
            raise RecordingError(f"cannot start the recording process for {self.path}: {exc}") from exc
        os.close(data_r)
        os.close(report_w)
        self._data = data_w
        self._reports = os.fdopen(report_r, "rb", buffering=0)  # unbuffered: select sees every report
        self._done = False  # the child said it finished the file
        self._eof = False  # its reports have ended
        self._abandoned = False  # the pipes are closed
        self._broken = False  # a frame could not be written (the child is gone): the rest is dropped
        self._queue: queue.Queue = queue.Queue(maxsize=sinks.QUEUE_BATCHES)  # frames, None to end the sender
        self._sender = threading.Thread(target=self._send_frames, name="vservo-record-send", daemon=True)
        self._sender.start()
        try:
            self._handshake(opening)
        except BaseException:
            self._abandon()
            raise

    @property
    def pid(self) -> int:
        return self._proc.pid

    def _handshake(self, opening: Opening) -> None:
        deadline = time.monotonic() + OPEN_TIMEOUT
        if not self.submit(opening, deadline=deadline):
            raise RecordingError(f"the recording process for {self.path} did not start{self.stopped()}")
        while time.monotonic() < deadline:
            if select.select([self._reports], [], [], POLL)[0]:
                msg = _read_frame(self._reports)
                if msg is None:
                    raise RecordingError(f"the recording process for {self.path} stopped{self.stopped()}")
                if msg[0] == "ready":
                    return
                if msg[0] == "open_failed":
                    raise RecordingError(f"cannot record to {self.path}: {msg[1]}")
            elif self._proc.poll() is not None:
                raise RecordingError(f"the recording process for {self.path} stopped{self.stopped()}")
        raise RecordingError(f"the recording process for {self.path} did not open it within {OPEN_TIMEOUT:g} s")

    def submit(self, batch: object, *, deadline: float | None = None) -> bool:
        """Pickle ``batch`` now (a snapshot) and queue the frame for the sender thread, which writes it to the
        pipe: a signal handler that raises in the caller's thread never cuts a frame."""
        if self._broken:
            return False
        return put_until(self._queue, _frame(batch), gone=self._gone, deadline=deadline)

    def _gone(self) -> bool:
        """The child has ended, or a frame could not be written to it."""
        return self._broken or self._proc.poll() is not None

    def _send_frames(self) -> None:
        """The sender thread: write the queued frames in order (blocking writes, the GIL released)."""
        while (frame := self._queue.get()) is not None:
            if self._broken:
                continue
            try:
                _write_all(self._data, frame)
            except OSError:  # the child is gone (EPIPE) or the pipe closed
                self._broken = True

    def poll(self) -> None:
        while not (self._done or self._eof or self._abandoned) and select.select([self._reports], [], [], 0)[0]:
            self._take(_read_frame(self._reports))

    def _take(self, msg: object) -> None:
        if msg is None:  # the child has ended (or closed its end): whether it finished is "done"'s to say
            self._eof = True
        elif msg[0] == "done":
            self._done = True
        elif msg[0] == "failed":
            _, where, type_name, message = msg
            self._fail(where, WorkerFailure(type_name, message))

    def stopped(self) -> str:
        code = self._proc.poll()
        if code is None:
            return ""
        return f" (it exited with code {code})" if code >= 0 else f" (it was killed by signal {-code})"

    def finish(self, summary_text: str | None) -> None:
        deadline = time.monotonic() + sinks.CLOSE_TIMEOUT
        try:
            self.poll()
            if self._proc.poll() is None and self.submit(_Close(summary_text), deadline=deadline):
                while not (self._done or self._eof) and time.monotonic() < deadline:
                    if select.select([self._reports], [], [], POLL)[0]:
                        self._take(_read_frame(self._reports))
                    elif self._proc.poll() is not None:
                        break
            self.poll()
            if not self._done:
                if self._proc.poll() is None:
                    limit = f"{sinks.CLOSE_TIMEOUT:g} s"
                    self._fail("close", TimeoutError(f"the recording process did not finish within {limit}"))
                else:
                    self._fail("close", RuntimeError(f"the recording process stopped{self.stopped()} before "
                                                     "writing every step: the file ends where it stopped"))  # fmt: skip
        finally:
            self._abandon(wait=max(0.0, deadline - time.monotonic()))

    def _abandon(self, wait: float = 0.0) -> None:
        """Reap the child (killed when it has not ended within ``wait`` s), end the sender, close the pipes."""
        self._abandoned = True
        try:
            self._proc.wait(timeout=wait if self._done else min(wait, 1.0))
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._broken = True  # the child is gone: a write in progress fails (EPIPE), the rest is dropped
        while self._sender.is_alive():
            try:
                self._queue.put(None, timeout=POLL)
                break
            except queue.Full:
                pass
        self._sender.join(timeout=5.0)
        for close in (lambda: os.close(self._data), self._reports.close):
            try:
                close()
            except OSError:
                pass


# -- the child ---------------------------------------------------------------------------------------------


def main(argv: list[str]) -> int:
    data_fd, report_fd, nice = int(argv[0]), int(argv[1]), int(argv[2])
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller decides when the run ends, and closes
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        os.nice(nice)
    except OSError:
        pass
    configure()
    stream = os.fdopen(data_fd, "rb", buffering=PIPE_BYTES)
    report = threading.Lock()

    def say(*msg: object) -> None:
        with report:
            try:
                _write_all(report_fd, _frame(msg))
            except OSError:
                pass  # the caller is gone: the file is finished all the same

    opening = _read_frame(stream)
    if not isinstance(opening, Opening):
        return 1
    try:
        writer = open_stream(opening)
    except Exception as exc:
        say("open_failed", f"{type(exc).__name__}: {exc}")
        return 1
    say("ready")
    closing: list[_Close] = []

    def next_item() -> object:
        item = _read_frame(stream)
        if item is None or isinstance(item, _Close):  # the end, or the caller gone
            closing.extend([item] if item is not None else [])
            return _STOP
        return item

    def fail(where: str, exc: Exception) -> None:
        say("failed", where, type(exc).__name__, str(exc))

    try:
        _work(next_item, writer, fail, threading.Event())
    finally:
        try:
            finish_stream(writer, closing[0].summary_text if closing else None)
        except Exception as exc:
            fail("the final write", exc)
    say("done")
    os._exit(0)  # the file is finished: no interpreter teardown for the caller to wait for


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
