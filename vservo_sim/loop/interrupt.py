"""SIGINT and SIGTERM during a run become a status, not a lost run.

:func:`interruptible` installs handlers (in the main thread) that raise :class:`RunInterrupted` once, at
the next Python instruction of the loop; the loop ends with status ``interrupted`` and the caller still writes
the summary, the trace and the recording. A signal while the outputs are being written (after ``shield()``)
is ignored (with a message on stderr), so the outputs stay whole. The previous handlers are restored on exit.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["RunInterrupted", "interruptible", "EXIT_ON_SIGNAL"]

#: Exit status after a signal: 128 + its number (130 for SIGINT, 143 for SIGTERM).
EXIT_ON_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


class RunInterrupted(BaseException):
    """A run was interrupted by a signal (a BaseException, so that ``except Exception`` does not swallow it)."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.signal_name = signal.Signals(signum).name
        super().__init__(f"interrupted by {self.signal_name}")

    @property
    def exit_status(self) -> int:
        return EXIT_ON_SIGNAL.get(self.signum, 128 + self.signum)


class _State:
    """What :func:`interruptible` saw: the first signal (``signum``); ``shield()`` makes later signals wait."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.armed = True

    def shield(self) -> None:
        """From now on a signal is remembered (exit status) but raises nothing: the outputs are being written."""
        self.armed = False

    @property
    def exit_status(self) -> int | None:
        return None if self.signum is None else EXIT_ON_SIGNAL.get(self.signum, 128 + self.signum)


@contextmanager
def interruptible() -> Iterator[_State]:
    """Within the block, SIGINT/SIGTERM raise :class:`RunInterrupted` once; ``state.signum`` remembers it.

    Outside the main thread (where Python cannot install handlers) this does nothing."""
    state = _State()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def handler(signum, frame):  # noqa: ARG001
        first = state.signum is None
        if first:
            state.signum = signum
        if first and state.armed:
            raise RunInterrupted(signum)
        sys.stderr.write(f"vservo-sim: {signal.Signals(signum).name} again: still writing the outputs\n")

    previous = {s: signal.signal(s, handler) for s in EXIT_ON_SIGNAL}
    try:
        yield state
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
