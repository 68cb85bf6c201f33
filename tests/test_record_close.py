"""Closing a recording: the run summary inside it, and a finished file however the run ended."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from helpers import read_line, wait_until
from record_support import has_footer, iterations, kill_recording_process, recorder, static_json, step
from vservo_sim.record import RecordingError
from vservo_sim.record import sinks as record_sinks
from vservo_sim.record import writer as record_writer
from vservo_sim.record.metadata import FORMAT


def within(seconds: float, fn) -> None:
    """Run ``fn`` on a daemon thread; fail (rather than hang the suite) when it takes longer than ``seconds``.
    Its exception, if any, is raised here."""
    out: list[BaseException] = []

    def target() -> None:
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            out.append(exc)

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still blocked after {seconds} s"
    if out:
        raise out[0]


def test_close_logs_the_summary_as_strict_json_and_finishes_the_file(tmp_path):
    """close(summary) stores the summary at `summary`; NaN and infinities become null; the file has a footer."""
    path = tmp_path / "s.rrd"
    rec = recorder(path)
    for i in range(3):
        rec.log_step(**step(i))
    rec.close({"status": "converged", "iterations": np.int64(3), "final_error_norm": float("nan"),
               "limits": {"max": np.array([0.5, np.inf])}, "path": Path("a/b.toml")})  # fmt: skip
    assert has_footer(path)
    assert static_json(path, "summary") == {
        "status": "converged", "iterations": 3, "final_error_norm": None, "limits": {"max": [0.5, None]},
        "path": "a/b.toml",
    }  # fmt: skip
    assert iterations(path) == [0, 1, 2]


def test_the_recording_names_the_versions_that_wrote_it(tmp_path):
    """The static `writer` document gives the recording format and the vservo-sim and rerun-sdk versions."""
    import vservo_sim

    path = tmp_path / "w.rrd"
    recorder(path).close()
    info = static_json(path, "writer")
    assert info["vservo_sim"] == vservo_sim.__version__ and info["rerun_sdk"] == rr.__version__
    assert info["format"] == FORMAT


def test_a_recording_closed_without_a_summary_holds_none(tmp_path):
    """Without a summary, close still finishes the file, and no `summary` entity exists."""
    path = tmp_path / "n.rrd"
    recorder(path).close()
    assert has_footer(path) and static_json(path, "summary") is None


def test_a_second_close_does_nothing(tmp_path):
    """close twice: the second call neither raises nor replaces the summary."""
    path = tmp_path / "twice.rrd"
    rec = recorder(path)
    rec.log_step(**step(0))
    rec.close({"status": "max_iterations"})
    rec.close({"status": "other"})
    assert static_json(path, "summary") == {"status": "max_iterations"}


def test_a_summary_without_a_json_form_is_an_error_and_the_file_is_still_finished(tmp_path):
    """A value that JSON cannot hold raises RecordingError naming its key, after the file was finished."""
    path = tmp_path / "bad.rrd"
    rec = recorder(path)
    rec.log_step(**step(0))
    with pytest.raises(RecordingError, match=r"summary\.plant\.obj is a object"):
        rec.close({"plant": {"obj": object()}})
    assert has_footer(path) and iterations(path) == [0]


@pytest.mark.parametrize("worker", ["thread", "process"])
@pytest.mark.parametrize("queued", [True, False], ids=["after-the-put", "before-the-put"])
def test_close_after_an_interruption_inside_log_step_keeps_every_whole_step(tmp_path, queued, worker):
    """A KeyboardInterrupt raised in the middle of log_step's hand-over to the worker (as a signal handler
    raises it), then close(summary): the file is finished, its summary says interrupted, and it holds every
    step once, the interrupted one included (its batch was built: close hands it over again, and a batch the
    worker already had is not written twice)."""
    path = tmp_path / "int.rrd"
    rec = recorder(path, worker=worker)
    for i in range(8):
        rec.log_step(**step(i))
    put = rec._sink._queue.put

    def interrupted(item, **kw):
        if queued:
            put(item, **kw)
        raise KeyboardInterrupt

    rec._sink._queue.put = interrupted
    with pytest.raises(KeyboardInterrupt):
        rec.log_step(**step(8))  # a view step (view_every = 4): the batch of steps 5-8 is handed over
    rec._sink._queue.put = put
    rec.close({"status": "interrupted", "iterations": 8})
    assert has_footer(path)
    assert static_json(path, "summary")["status"] == "interrupted"
    assert rows(path, "/plots/error_norm") == list(range(9))


def rows(path: Path, entity: str) -> list[int]:
    """The iteration of each row of ``entity``, repeats kept, sorted."""
    out: list[int] = []
    for ch in rr.chunk.RrdReader(path).stream().collect().stream():
        if ch.entity_path == entity and not ch.is_static:
            out += ch.to_record_batch().column("iteration").to_pylist()
    return sorted(out)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_dead_worker_blocks_neither_log_step_nor_close(tmp_path, monkeypatch):
    """When the worker thread dies (not through an Exception), a caller on a full queue gets a RecordingError
    instead of waiting for ever, and close finishes the file with the summary."""
    monkeypatch.setattr(record_sinks, "QUEUE_BATCHES", 2)

    def die(self, item):
        raise SystemExit  # ends the thread without the worker's own error handling

    monkeypatch.setattr(record_writer._Writer, "handle", die)
    path = tmp_path / "dead.rrd"
    rec = recorder(path, worker="thread")

    def log_ten() -> None:  # a batch per view step (4 steps): the queue of 2 is full by the 4th batch
        for i in range(40):
            rec.log_step(**step(i))

    with pytest.raises(RecordingError, match="worker .* has stopped"):
        within(10.0, log_ten)
    with pytest.raises(RecordingError, match="stopped before writing every step"):
        within(10.0, lambda: rec.close({"status": "error"}))
    assert has_footer(path) and static_json(path, "summary") == {"status": "error"}


def test_a_hung_worker_delays_close_by_at_most_close_timeout(tmp_path, monkeypatch):
    """A worker stuck in a step: close gives up after CLOSE_TIMEOUT, says so, and still finishes the file."""
    monkeypatch.setattr(record_sinks, "CLOSE_TIMEOUT", 0.3)
    release = threading.Event()
    monkeypatch.setattr(record_writer._Writer, "handle", lambda self, item: release.wait(30))
    path = tmp_path / "hung.rrd"
    rec = recorder(path, worker="thread")
    rec.log_step(**step(0))
    try:
        with pytest.raises(RecordingError, match="did not finish within 0.3 s"):
            within(5.0, lambda: rec.close({"status": "interrupted"}))
    finally:
        release.set()
    assert has_footer(path) and static_json(path, "summary") == {"status": "interrupted"}


DRIVER = textwrap.dedent(
    """
    import signal, sys, threading
    sys.path.insert(0, {tests!r})
    from record_support import recorder, step
    from vservo_sim.record import child

    class Stop(Exception):
        pass

    def stop(signum, frame):
        raise Stop(signum)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    rec = recorder({path!r}, worker={worker!r})
    # count the batches handed over and, with the recording process, the frames its sender has written whole
    sent = threading.Condition()
    count = dict(handed=0, steps=0, written=0)
    submit, write_all = rec._sink.submit, child._write_all

    def counted_submit(batch, **kw):
        handed = submit(batch, **kw)
        with sent:
            count["handed"] += 1
            items = getattr(batch, "items", [])  # a _Batch; close submits its own end markers too
            count["steps"] = max([count["steps"]] + [it.iteration + 1 for it in items if hasattr(it, "n")])
        return handed

    def counted_write_all(fd, buffers):
        write_all(fd, buffers)
        with sent:
            count["written"] += 1
            sent.notify_all()

    rec._sink.submit, child._write_all = counted_submit, counted_write_all
    i = 0
    try:
        while True:
            rec.log_step(**step(i))
            i += 1
            if i == 20:
                if {worker!r} == "process":  # the sender has written every batch handed over to the pipe
                    with sent:
                        if not sent.wait_for(lambda: count["written"] == count["handed"], timeout=60):
                            print("timeout", count, flush=True)
                            sys.exit(3)
                print("ready", getattr(rec._sink, "pid", 0), count["steps"], flush=True)
    except Stop as exc:
        rec.close({{"status": "interrupted", "signal": exc.args[0], "iterations": i}})
        sys.exit(128 + exc.args[0])
    """
)


def start_driver(path: Path, worker: str, **popen) -> tuple[subprocess.Popen, int, int]:
    """The DRIVER logging steps to ``path`` until a signal, once 20 steps are logged: it, its recording
    process's pid (0 with a thread) and the number of steps handed over (with the recording process: and
    written whole to its pipe)."""
    code = DRIVER.format(tests=str(Path(__file__).parent), path=str(path), worker=worker)

    def default_signals() -> None:  # a shell's background job may have SIGINT ignored
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=dict(os.environ, CI="true"),
                            text=True, preexec_fn=default_signals, **popen)  # fmt: skip
    word, pid, handed = read_line(proc, 120).split()
    assert word == "ready"
    return proc, int(pid), int(handed)


def rerun_verifies(path: Path) -> None:
    rerun = Path(sys.executable).with_name("rerun")
    env = dict(os.environ, CI="true")
    verify = subprocess.run([str(rerun), "rrd", "verify", str(path)], env=env, capture_output=True, text=True)
    assert verify.returncode == 0, verify.stdout + verify.stderr


@pytest.mark.parametrize(
    "worker, group", [("thread", False), ("process", False), ("process", True)], ids=["thread", "process", "group"]
)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_run_leaves_a_finished_recording_that_rerun_verifies(tmp_path, sig, worker, group):
    """A process that logs steps until a signal, whose handler raises, then closes with an interrupted summary:
    `rerun rrd verify` accepts the file, and the summary holds the signal and the step count. With ``group``
    the signal goes to the whole process group, as a terminal's Ctrl-C does: the recording process too."""
    path = tmp_path / "sig.rrd"
    proc, _, _ = start_driver(path, worker, start_new_session=group)
    try:
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        assert proc.wait(60) == 128 + sig
    finally:
        proc.kill()
    summary = static_json(path, "summary")
    assert summary["status"] == "interrupted" and summary["signal"] == sig
    assert iterations(path)[-1] in (summary["iterations"] - 1, summary["iterations"])
    rerun_verifies(path)


def test_a_caller_killed_outright_still_leaves_a_finished_file_without_a_summary(tmp_path):
    """SIGKILL of the caller (no handler runs): the recording process reads the end of its pipe and finishes
    the file with the steps it got (the first ones, in order); it holds no summary, so replay calls it
    incomplete."""
    path = tmp_path / "killed.rrd"
    proc, _, handed = start_driver(path, "process")
    proc.kill()
    proc.wait(30)
    wait_until(lambda: has_footer(path), 60, "finished by the recording process")
    assert static_json(path, "summary") is None
    its = iterations(path)  # the steps written to the pipe before "ready", and maybe more, in order
    assert handed > 0 and its == list(range(len(its))) and len(its) >= handed
    rerun_verifies(path)


def test_a_killed_recording_process_is_an_error_that_names_it_and_close_does_not_wait(tmp_path):
    """The recording process killed mid-run: the next log_* calls raise RecordingError saying how it ended,
    and close returns at once, saying that the file ends where the process stopped."""
    path = tmp_path / "dead-child.rrd"
    rec = recorder(path)
    for i in range(5):
        rec.log_step(**step(i))
    kill_recording_process(rec)

    def log_more() -> None:
        for i in range(5, 500):
            rec.log_step(**step(i))

    with pytest.raises(RecordingError, match=r"has stopped \(it was killed by signal 9\)"):
        within(20.0, log_more)
    t0 = time.monotonic()
    with pytest.raises(RecordingError, match="stopped .*killed by signal 9.* before writing every step"):
        rec.close({"status": "error"})
    assert time.monotonic() - t0 < 5.0


def test_two_recorders_in_one_process_are_independent(tmp_path):
    """Two runs recorded at once from two threads: each file holds its own steps and summary only."""
    paths = [tmp_path / "a.rrd", tmp_path / "b.rrd"]
    errors: list[BaseException] = []

    def run(path: Path, offset: int) -> None:
        try:
            rec = recorder(path)
            for i in range(30):
                rec.log_step(**(step(i) | {"error_norm": float(offset + i)}))
            rec.close({"status": "converged", "offset": offset})
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(p, 1000 * k)) for k, p in enumerate(paths)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors
    for k, path in enumerate(paths):
        assert static_json(path, "summary") == {"status": "converged", "offset": 1000 * k}
        norms = [
            v[0]
            for ch in rr.chunk.RrdReader(path).stream().collect().stream()
            if ch.entity_path == "/plots/error_norm" and not ch.is_static
            for v in ch.to_record_batch().column("Scalars:scalars").to_pylist()
        ]
        assert sorted(norms) == [1000.0 * k + i for i in range(30)]
