"""The CPU gate: background work waits while a render runs, and never for good."""

import threading
import time

from vservo_sim import cpu_gate


def test_background_work_waits_for_the_foreground_section_to_end():
    """yield_to_foreground returns only once the foreground section has ended."""
    ended = threading.Event()
    returned_after_end = []

    def background():
        time.sleep(0.01)  # start inside the foreground section
        cpu_gate.yield_to_foreground()
        returned_after_end.append(ended.is_set())

    t = threading.Thread(target=background)
    with cpu_gate.foreground():
        t.start()
        time.sleep(0.05)
        ended.set()
    t.join(1.0)
    assert returned_after_end == [True]


def test_background_work_is_not_blocked_by_a_stuck_foreground(monkeypatch):
    """A foreground section that never ends delays background work by at most MAX_WAIT."""
    monkeypatch.setattr(cpu_gate, "MAX_WAIT", 0.02)
    with cpu_gate.foreground():
        t0 = time.perf_counter()
        cpu_gate.yield_to_foreground()
        assert time.perf_counter() - t0 < 0.5


def test_without_foreground_work_background_work_does_not_wait(monkeypatch):
    """Outside any foreground section, yield_to_foreground returns without waiting out MAX_WAIT."""
    monkeypatch.setattr(cpu_gate, "MAX_WAIT", 5.0)
    t0 = time.perf_counter()
    cpu_gate.yield_to_foreground()
    assert time.perf_counter() - t0 < 1.0
