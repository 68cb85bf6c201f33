"""Where a sweep's chunks run: a local process pool (default) or Ray tasks (the optional ``ray`` extra).

Both call the same chunk function (:func:`~vservo_sim.sweep.chunk.run_chunk`, batched, or
:func:`~vservo_sim.sweep.chunk.run_rendered`, one rendered run at a time) on the same chunks and yield
``(chunk_id, columns)`` as chunks finish, in whatever order; the table is sorted by run afterwards, so both
give the same table.

The local pool's workers die with the sweep: closing the stream (an error, Ctrl-C, SIGTERM) terminates them,
and each worker exits by itself when the sweep's process is gone (``PR_SET_PDEATHSIG`` on Linux, and a
watchdog on the sweep's pid). A Ray cluster that does not answer within ``connect_timeout`` seconds is a
:class:`SweepError`, not a wait.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator

from .chunk import run_chunk as _batched
from .spec import SweepError

__all__ = ["available_cpus", "run_local", "run_ray", "connect", "probe_address", "CONNECT_TIMEOUT_S"]

Chunk = tuple[int, tuple]  # (chunk id, run_chunk arguments)

#: Seconds to wait for a Ray cluster's address to answer.
CONNECT_TIMEOUT_S = 10.0
_PR_SET_PDEATHSIG = 1


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _watch(parent: int) -> None:
    while True:
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:  # the pid was reused by another user's process: ours is gone
            os._exit(1)
        time.sleep(0.5)


def _worker_init(parent: int) -> None:
    """A worker dies with the sweep's process ``parent`` and leaves Ctrl-C to it (it terminates the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL))  # the parent: forkserver
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        threading.Thread(target=_watch, args=(parent,), daemon=True, name="vservo-sim-watchdog").start()


def _call(job: tuple[Callable, int, tuple]) -> tuple[int, dict[str, list]]:
    fn, cid, args = job
    return cid, fn(*args)


def run_local(chunks: list[Chunk], workers: int, fn=_batched) -> Iterator[tuple[int, dict[str, list]]]:
    """The chunks through ``fn`` (a chunk function of :mod:`.chunk`) on a pool of ``workers`` processes (in this
    process when ``workers == 1``). Closing the iterator terminates the workers."""
    if workers <= 1:
        for cid, args in chunks:
            yield cid, fn(*args)
        return
    # workers start from a fresh server process, not forked from this one: a process that already holds a
    # renderer (EGL) or other threads can deadlock its forked children
    ctx = multiprocessing.get_context("forkserver")
    pool = ctx.Pool(workers, initializer=_worker_init, initargs=(os.getpid(),))
    try:
        yield from pool.imap_unordered(_call, [(fn, cid, args) for cid, args in chunks], chunksize=1)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def probe_address(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise :class:`SweepError` unless something accepts a connection at ``address`` (``[ray://]HOST:PORT``)
    within ``timeout`` seconds; ``auto`` and ``local`` are Ray's own look-ups, not probed."""
    if address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise SweepError(f"--address {address}: expected HOST:PORT (or ray://HOST:PORT, auto)")
    try:
        socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as exc:
        why = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise SweepError(f"--address {address}: no Ray cluster there ({why} within {timeout:g} s)") from None


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """File descriptor 2 on /dev/null within the block (the logs of compiled code do not pass through Python)."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def connect(ray, address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """``ray.init(address)`` within ``timeout`` seconds, else a one-line :class:`SweepError`.

    Ray retries an address that does not answer as a Ray cluster for minutes; here the attempt runs in a
    daemon thread that is abandoned after ``timeout`` (the process can still exit, and a signal still reaches
    the main thread, which only waits)."""
    probe_address(address, timeout)
    box: dict[str, BaseException] = {}

    def init() -> None:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
        except Exception as exc:  # noqa: BLE001 - reported below, as one line
            box["error"] = exc

    th = threading.Thread(target=init, daemon=True, name="vservo-sim-ray-connect")
    with _quiet_stderr():  # Ray's core logs each failed retry there, one line a second
        th.start()
        th.join(timeout)
    if th.is_alive():
        raise SweepError(f"--address {address}: no Ray cluster answered within {timeout:g} s (--connect-timeout)")
    if "error" in box:
        why = (str(box["error"]).strip().splitlines() or [type(box["error"]).__name__])[0][:200]
        raise SweepError(f"--address {address}: cannot connect to Ray ({why})")


def run_ray(
    chunks: list[Chunk],
    workers: int,
    address: str | None,
    fn=_batched,
    connect_timeout: float = CONNECT_TIMEOUT_S,
    note: Callable[[str], None] | None = None,
) -> Iterator[tuple[int, dict[str, list]]]:
    """The chunks through ``fn`` as Ray tasks, on the cluster at ``address`` or a local instance of ``workers`` CPUs.

    On a cluster, ``note`` is told when ``workers`` is more than the cluster's CPUs (Ray runs at most that many
    chunks at once)."""
    try:
        import ray
    except ImportError as exc:
        raise SweepError("--backend ray needs Ray: pip install 'vservo-sim[ray]' (or make setup-ray)") from exc
    started = not ray.is_initialized()
    if started and address:
        connect(ray, address, connect_timeout)
    elif started:
        ray.init(include_dashboard=False, log_to_driver=False, num_cpus=max(workers, 1))
    refs: dict = {}
    try:
        if address and note is not None:
            cpus = int(ray.cluster_resources().get("CPU", 0))
            if workers > cpus:
                note(f"--workers {workers}: the cluster at {address} has {cpus} CPUs: at most {cpus} chunks run "
                     "at once")
        task = ray.remote(fn)
        refs = {task.remote(*args): cid for cid, args in chunks}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                yield refs.pop(ref), ray.get(ref)
    finally:
        for ref in refs:
            with contextlib.suppress(Exception):  # a task that ended meanwhile
                ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
