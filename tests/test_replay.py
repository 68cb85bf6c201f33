"""`vservo-sim replay`: complete, interrupted, cut and foreign recordings, run as a user runs it."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from helpers import read_line, wait_until
from record_support import FLUSHED_STEPS, has_footer, iterations, record
from vservo_sim.record import metadata

VSERVO = str(Path(sys.executable).with_name("vservo-sim"))
ENV = dict(os.environ, CI="true")
STEPS = FLUSHED_STEPS


def replay(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([VSERVO, "replay", str(path)], env=ENV, capture_output=True, text=True, timeout=120)


def stderr_lines(r: subprocess.CompletedProcess) -> list[str]:
    """stderr without Rerun's own log lines (its reader warns about a truncated file)."""
    return [ln for ln in r.stderr.splitlines() if ln.strip() and not re.search(r"WARN.*re_log", ln)]


@pytest.fixture(scope="module")
def complete(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "complete.rrd"
    record(path, {"status": "converged", "iterations": STEPS})
    return path


def test_a_complete_recording_replays_with_its_status_and_exit_0(complete):
    """A finished recording with its summary: `complete: yes`, the run's status, the last iteration, exit 0."""
    r = replay(complete)
    assert r.returncode == 0, r.stderr
    assert "complete: yes" in r.stdout and "status: converged" in r.stdout
    assert f"data up to iteration {STEPS - 1}" in r.stdout


@pytest.mark.slow
def test_an_interrupted_run_closed_with_its_summary_replays_as_complete(tmp_path):
    """A run stopped by a signal and closed with status interrupted is complete: exit 0, status shown."""
    path = tmp_path / "interrupted.rrd"
    record(path, {"status": "interrupted", "iterations": 120}, steps=120)
    r = replay(path)
    assert r.returncode == 0, r.stderr
    assert "complete: yes" in r.stdout and "status: interrupted" in r.stdout


def test_a_recording_cut_to_half_its_size_is_incomplete_up_to_the_iteration_it_holds(complete, tmp_path):
    """The first half of a recording: exit 1, one line saying it is incomplete (no footer, no summary) and
    the last iteration whose data survived, which is before the end of the run."""
    cut = tmp_path / "half.rrd"
    data = complete.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = replay(cut)
    assert r.returncode == 1
    (line,) = stderr_lines(r)
    assert "incomplete recording" in line and "no footer" in line and "no run summary" in line
    held = int(re.search(r"data up to iteration (\d+)", line).group(1))
    assert held == max(iterations(cut, entity=None)) and held < STEPS - 1


def test_a_recording_closed_without_a_summary_is_incomplete(tmp_path):
    """A finished file without the run summary: exit 1, the message says the summary is missing."""
    path = tmp_path / "nosummary.rrd"
    record(path, None, steps=10)
    r = replay(path)
    assert r.returncode == 1
    (line,) = stderr_lines(r)
    assert "no run summary" in line and "no footer" not in line and "data up to iteration 9" in line


KILLED = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {tests!r})
    from record_support import recorder, step
    rec = recorder({path!r}, worker={worker!r})
    i = 0
    while True:
        rec.log_step(**step(i))
        i += 1
        if i == {steps}:
            print("ready", flush=True)
    """
)


@pytest.mark.slow
@pytest.mark.parametrize("worker", ["thread", "process"])
def test_the_recording_of_a_killed_process_is_incomplete(tmp_path, worker):
    """SIGKILL mid-run (no close): replay exits 1 and says why in one line. With a writer thread the file has no
    footer; the recording process outlives its caller and finishes the file, which then lacks the summary."""
    path = tmp_path / "killed.rrd"
    code = KILLED.format(tests=str(Path(__file__).parent), path=str(path), steps=STEPS, worker=worker)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=ENV, text=True)
    try:
        assert read_line(proc, 120) == "ready"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    if worker == "process":  # the recording process finishes the file once it reads the end of its pipe
        wait_until(lambda: has_footer(path), 60, "finished by the recording process")
    r = replay(path)
    assert r.returncode == 1, r.stdout + r.stderr
    (line,) = stderr_lines(r)
    assert ("no footer" if worker == "thread" else "no run summary") in line and "it holds" in line


def test_a_file_that_is_not_a_recording_is_one_line_and_exit_2(tmp_path):
    """A text file: exit 2, one line naming the file, no traceback."""
    path = tmp_path / "notes.rrd"
    path.write_text("not a recording\n")
    r = replay(path)
    assert r.returncode == 2
    assert stderr_lines(r) == [
        f"vservo-sim: not a Rerun recording: {path} (it does not start with Rerun's file header)"
    ]


def test_a_missing_file_is_one_line_and_exit_2(tmp_path):
    """A path that does not exist: exit 2, one line naming it."""
    r = replay(tmp_path / "nope.rrd")
    assert r.returncode == 2
    assert stderr_lines(r) == [f"vservo-sim: recording not found: {tmp_path / 'nope.rrd'}"]


def test_a_recording_of_a_newer_vservo_sim_format_is_refused_with_exit_2(tmp_path, monkeypatch):
    """A recording whose writer document has a newer format: exit 2, the message names both versions."""
    monkeypatch.setattr(metadata, "FORMAT", metadata.FORMAT + 1)
    path = tmp_path / "future.rrd"
    record(path, {"status": "converged"}, steps=3, worker="inline")  # the patched FORMAT is this process's
    r = replay(path)
    assert r.returncode == 2
    (line,) = stderr_lines(r)
    assert f"recording format {metadata.FORMAT}" in line and "upgrade vservo-sim" in line


def test_a_recording_of_a_newer_rerun_is_refused_with_exit_2(complete, tmp_path):
    """A file whose header says a newer Rerun wrote it: exit 2, the message names that version."""
    data = bytearray(complete.read_bytes())
    data[5] = 99  # the minor version byte after the RRF2 magic
    path = tmp_path / "newer.rrd"
    path.write_bytes(bytes(data))
    r = replay(path)
    assert r.returncode == 2
    (line,) = stderr_lines(r)
    assert "written by Rerun 0.99" in line and "newer than the installed rerun-sdk" in line
