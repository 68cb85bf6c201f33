"""Where a sweep's chunks run: a local process pool (default) or Ray tasks (the optional ``ray`` extra).

Both call the same chunk function (:func:`~vservo_sim.sweep.chunk.run_chunk`, batched, or
:func:`~vservo_sim.sweep.chunk.run_rendered`, one rendered run at a time) on the same chunks and yield
``(chunk_id, columns)`` as chunks finish, in whatever order; the table is sorted by run afterwards, so both
give the same table.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from .chunk import run_chunk as _batched
from .spec import SweepError

__all__ = ["run_local", "run_ray"]

Chunk = tuple[int, tuple]  # (chunk id, run_chunk arguments)


def run_local(chunks: list[Chunk], workers: int, fn=_batched) -> Iterator[tuple[int, dict[str, list]]]:
    """The chunks through ``fn`` (a chunk function of :mod:`.chunk`) on a pool of ``workers`` processes (in this
    process when ``workers == 1``)."""
    if workers <= 1:
        for cid, args in chunks:
            yield cid, fn(*args)
        return
    # workers start from a fresh server process, not forked from this one: a process that already holds a
    # renderer (EGL) or other threads can deadlock its forked children
    ctx = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(fn, *args): cid for cid, args in chunks}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield pending.pop(fut), fut.result()
        finally:
            for fut in pending:
                fut.cancel()


def run_ray(
    chunks: list[Chunk], workers: int, address: str | None, fn=_batched
) -> Iterator[tuple[int, dict[str, list]]]:
    """The chunks through ``fn`` as Ray tasks, on the cluster at ``address`` or a local instance of ``workers`` CPUs."""
    try:
        import ray
    except ImportError as exc:
        raise SweepError("--backend ray needs Ray: pip install 'vservo-sim[ray]' (or make setup-ray)") from exc
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": max(workers, 1)}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
    try:
        task = ray.remote(fn)
        refs = {task.remote(*args): cid for cid, args in chunks}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                yield refs.pop(ref), ray.get(ref)
    finally:
        if started:
            ray.shutdown()
