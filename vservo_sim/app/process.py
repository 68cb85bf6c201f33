"""Process-wide settings, made once at an entry point (the ``vservo-sim`` command, a benchmark, the tests),
never as a side effect of importing a module or building an object (docs/design.md).

- ``MUJOCO_GL``: MuJoCo reads it when it is first imported; offscreen rendering without a display needs
  ``egl`` (Mesa's llvmpipe on the CPU). An explicit value in the environment is kept.
- OpenCV's thread count: the extraction works on small image regions, where OpenCV's own thread pool costs
  more than it gains and competes with the renderer for the two cores (``benchmarks/bench_vision.py
  --threads 1 2`` compares); one thread by default.
"""

from __future__ import annotations

import os

__all__ = ["configure", "OPENCV_THREADS"]

#: OpenCV threads for the extraction (see the module docstring).
OPENCV_THREADS = 1


def configure(*, opencv_threads: int | None = OPENCV_THREADS) -> None:
    """Set the process-wide defaults; call it before MuJoCo is imported (MuJoCo reads ``MUJOCO_GL`` then)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    if opencv_threads is not None:
        import cv2

        cv2.setNumThreads(int(opencv_threads))
