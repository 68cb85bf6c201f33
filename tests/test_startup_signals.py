"""A Ctrl-C at any moment of ``vservo-sim run``'s start-up ends the command with the interrupted status (130)
and one line on stderr: never a traceback, never a run that goes on to its end (a signal lost in an import)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vservo_sim.scenario.scenario import SCENARIO_DIR

ENV = {**os.environ, "CI": "true", "MUJOCO_GL": "egl", "PYTHONWARNINGS": "ignore"}
#: Delays (s) after the command starts holding signals: from its first import to well into the run.
DELAYS = (0.0, 0.03, 0.1, 0.25, 0.5, 0.8, 1.2)


def _catches(pid: int, signum: int) -> bool:
    """Whether the process has a handler for ``signum`` (its ``SigCgt`` mask in /proc)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(int(line.split()[1], 16) for line in text.splitlines() if line.startswith("SigCgt:"))
    return bool(mask >> (signum - 1) & 1)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a background job's SIGINT may be ignored: a shell's Ctrl-C


@pytest.fixture(scope="module")
def long_run(tmp_path_factory) -> Path:
    """rigid, run for 100000 periods (about 10 s): a lost SIGINT shows as a run that ends with status 0."""
    text = (SCENARIO_DIR / "rigid.toml").read_text()
    old = "stop = { error_sq_below = 1e-12, max_iterations = 2000 }"
    assert old in text
    p = tmp_path_factory.mktemp("long") / "long.toml"
    p.write_text(text.replace(old, "stop = { at_convergence = false, max_iterations = 100000 }"))
    return p


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads the signal masks in /proc")
@pytest.mark.parametrize("delay", DELAYS)
def test_sigint_at_any_moment_of_start_up_is_one_line_and_status_130(long_run, delay):
    """SIGINT sent ``delay`` s after the command took its signals over: exit 130, one line, no traceback."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "vservo_sim.app.cli", "run", str(long_run), "--quiet"],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not _catches(proc.pid, signal.SIGTERM):  # Python alone leaves SIGTERM alone: main() has started
            assert proc.poll() is None, f"the command ended before it took its signals over: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "the command never took SIGTERM over"
            time.sleep(0.002)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert proc.returncode == 130, f"exit {proc.returncode} after SIGINT at +{delay} s: {err!r}"
    assert len(lines) == 1 and lines[0].startswith("vservo-sim: ") and "SIGINT" in lines[0], err
    assert out == ""
