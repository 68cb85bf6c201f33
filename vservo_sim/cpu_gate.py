"""A process-wide gate that lets background work give the CPU to rendering.

On a 2-core machine without a GPU, MuJoCo renders with llvmpipe on both cores: a background thread that
computes during a render (the recorder's JPEG encoding, say) slows the render down by more than its own cost.
The renderer marks its critical section with :func:`foreground`; background work calls :func:`yield_to_foreground`
before each chunk of work, and so runs in the gaps between renders (extraction, control, physics).

Measured (``benchmarks/bench_loop.py``, 640x480, 3 alternations): with the recorder's worker gated, the
in-loop render is 0.9-1.25 x the back-to-back render-only time instead of 0.95-1.8 x, and a period of the
rendered UR5 loop 11.7-15.9 ms instead of 13.5-18.3 ms.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["foreground", "yield_to_foreground"]

_idle = threading.Event()
_idle.set()

#: Longest a background chunk waits for a render to end (s): a stuck foreground never blocks it for good.
MAX_WAIT = 0.1


@contextmanager
def foreground() -> Iterator[None]:
    """Mark a CPU-bound section (a render) that background work should not compete with."""
    _idle.clear()
    try:
        yield
    finally:
        _idle.set()


def yield_to_foreground() -> None:
    """Wait (at most :data:`MAX_WAIT`) until no foreground section is running."""
    _idle.wait(MAX_WAIT)
