"""A sweep's processes: SIGTERM ends the sweep as Ctrl-C does, and no worker, forkserver or resource tracker
outlives it, whether it ends by a signal or is killed outright; ``--workers`` is capped at the CPUs there are;
a Ray address that does not answer is one line and exit 2 within ``--connect-timeout``."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import psutil
import pytest

from vservo_sim.app.cli import main
from vservo_sim.sweep import SweepError, backends
from vservo_sim.sweep.run import sweep

ROOT = Path(__file__).resolve().parents[1]
LONG = ["--grid", "roll_deg=0:160:1000", "--grid", "interaction=desired,current,mean", "--chunk", "1500"]


def _started_sweep(tmp_path: Path) -> tuple[subprocess.Popen, list[psutil.Process]]:
    """A sweep on 2 workers in a child process (its stderr in ``tmp_path/err.txt``: a pipe would be held open by
    the descendants), once a worker is into its chunk (2 s of CPU time, of the 10 s or more that its 1,500 runs
    take); with its descendants."""
    cmd = [sys.executable, "-m", "vservo_sim.app.cli", "sweep", "rigid", *LONG, "--workers", "2", "--quiet",
           "--out", str(tmp_path / "out")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with open(tmp_path / "err.txt", "w") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + 180
    kids: list[psutil.Process] = []
    while not any(_cpu_s(k) >= 2.0 for k in kids):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the sweep did not start its workers: {(tmp_path / 'err.txt').read_text()}")
        time.sleep(0.05)
        kids = psutil.Process(proc.pid).children(recursive=True)
    assert len(kids) >= 3, kids  # the forkserver and two workers (and the resource tracker)
    return proc, kids


def _cpu_s(p: psutil.Process) -> float:
    try:
        return p.cpu_times().user
    except psutil.Error:
        return 0.0


def test_sigterm_ends_the_sweep_and_every_process_it_started(tmp_path):
    """SIGTERM: exit 143, one line saying the finished chunks are kept; no descendant left."""
    proc, kids = _started_sweep(tmp_path)
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=30)
    err = (tmp_path / "err.txt").read_text()
    assert rc == 143, err
    assert "SIGTERM" in err and "--resume" in err
    _, alive = psutil.wait_procs(kids, timeout=5)
    assert not alive, alive


def test_the_workers_die_with_a_killed_sweep(tmp_path):
    """SIGKILL of the sweep's process (no handler runs): its workers and helpers exit by themselves, long before
    the workers' chunks would end."""
    proc, kids = _started_sweep(tmp_path)
    proc.kill()
    proc.wait(timeout=30)
    _, alive = psutil.wait_procs(kids, timeout=5)
    assert not alive, alive


def test_workers_are_capped_at_the_cpus_this_process_may_use(tmp_path, monkeypatch):
    """--workers 1000 with 1 CPU: one worker, a note saying so, and the summary's workers is 1."""
    monkeypatch.setattr(backends, "available_cpus", lambda: 1)
    notes: list[str] = []
    summary = sweep("rigid", grid=["roll_deg=0:10:2"], out=tmp_path, workers=1000, note=notes.append)
    assert notes == ["--workers 1000: capped at 1, the CPUs this process may use"]
    assert summary["workers"] == 1


def test_the_cli_says_in_one_line_that_it_capped_the_workers(tmp_path, capsys):
    """More workers than CPUs: the run goes on, and stderr says how many it used."""
    n = backends.available_cpus()
    rc = main(["sweep", "rigid", "--grid", "roll_deg=0:10:2", "--workers", str(n + 1), "--quiet",
               "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 0 and err == f"vservo-sim sweep: --workers {n + 1}: capped at {n}, the CPUs this process may use"


@pytest.fixture
def hanging_ray(monkeypatch):
    """A stand-in for Ray whose ``init`` never returns (a cluster that accepts and never answers)."""
    release = threading.Event()
    fake = types.SimpleNamespace(is_initialized=lambda: False, init=lambda **kw: release.wait())
    monkeypatch.setitem(sys.modules, "ray", fake)
    yield fake
    release.set()


class _Ref:
    def __init__(self, value) -> None:
        self.value = value


class _FakeRay:
    """A stand-in for a Ray cluster of 3 CPUs that runs each task at once, in this process."""

    def __init__(self) -> None:
        self.up = False

    def is_initialized(self) -> bool:
        return self.up

    def init(self, **kw) -> None:
        self.up = True

    def shutdown(self) -> None:
        self.up = False

    def cluster_resources(self) -> dict:
        return {"CPU": 3.0}

    def remote(self, fn):
        return types.SimpleNamespace(remote=lambda *args: _Ref(fn(*args)))

    def wait(self, refs, num_returns=1):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        return ref.value

    def cancel(self, ref, force=False) -> None:
        pass


def test_workers_beyond_the_clusters_cpus_are_noted(listening, tmp_path, monkeypatch):
    """On a cluster of 3 CPUs, --workers 8 runs and says that at most 3 chunks run at once."""
    monkeypatch.setitem(sys.modules, "ray", _FakeRay())
    notes: list[str] = []
    summary = sweep("rigid", grid=["roll_deg=0:10:2"], out=tmp_path, backend="ray", address=listening, workers=8,
                    note=notes.append)
    assert summary["runs"] == 2
    assert notes == [f"--workers 8: the cluster at {listening} has 3 CPUs: at most 3 chunks run at once"]


@pytest.fixture
def listening():
    """An address that accepts connections (into the backlog) and never answers."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(8)
        yield f"127.0.0.1:{s.getsockname()[1]}"


def test_a_ray_address_that_never_answers_is_an_error_within_the_connect_timeout(hanging_ray, listening, tmp_path):
    """ray.init hangs: a SweepError naming the address after --connect-timeout seconds, not a wait."""
    t0 = time.monotonic()
    with pytest.raises(SweepError, match=f"--address {listening}: no Ray cluster answered within 0.5 s"):
        sweep("rigid", grid=["roll_deg=0:10:2"], out=tmp_path, backend="ray", address=listening, connect_timeout=0.5)
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize("address, why", [("127.0.0.1:1", "no Ray cluster there"), ("nohost", "HOST:PORT"),
                                          ("127.0.0.1:99999", "HOST:PORT")])
def test_a_ray_address_that_refuses_or_is_malformed_is_one_line_and_exit_2(hanging_ray, tmp_path, address, why,
                                                                            capsys):
    """A closed port, a missing port, a port out of range: one line naming --address, exit 2."""
    rc = main(["sweep", "rigid", "--grid", "roll_deg=0:10:2", "--backend", "ray", "--address", address,
               "--connect-timeout", "5", "--quiet", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and f"--address {address}" in err and why in err, err


def test_a_closed_port_is_refused_by_the_real_ray_backend(tmp_path, capsys):
    """With Ray installed, ``--address 127.0.0.1:1`` exits 2 in one line, long before Ray's own retries end."""
    pytest.importorskip("ray", reason="Ray is the optional extra vservo-sim[ray]; not installed")
    t0 = time.monotonic()
    rc = main(["sweep", "rigid", "--grid", "roll_deg=0:10:2", "--backend", "ray", "--address", "127.0.0.1:1",
               "--quiet", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("vservo-sim: --address 127.0.0.1:1: no Ray cluster there"), err
    assert time.monotonic() - t0 < 60
