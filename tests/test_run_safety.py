"""Runs off the happy path: what a user who edits, interrupts or doubles a run gets (exit statuses, messages,
outputs that are whole or absent). Exit-status classes are checked in subprocesses, as a shell sees them."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from helpers import edited, read_line
from record_support import iterations, kill_recording_process
from vservo_sim.app import cli
from vservo_sim.app.commands import run as commands

ENV = {**os.environ, "CI": "true", "MUJOCO_GL": "egl", "PYTHONWARNINGS": "ignore"}
RERUN = Path(sys.executable).with_name("rerun")


def vservo(*args: str, cwd: Path | None = None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "vservo_sim.app.cli", *args], capture_output=True, text=True, env=ENV, cwd=cwd,
        timeout=300, **kw,
    )


def strict(path: Path) -> dict:
    """The JSON file, read by a reader that refuses NaN and Infinity."""

    def refuse(token):
        raise ValueError(f"non-strict JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=refuse)


# -- misspelled and unknown keys ------------------------------------------------------------------------------

MISSPELT = [
    ("cylinder", "\nlambda = 0.1", "\nlamda = 0.1", "task.lamda: unknown key (did you mean task.lambda?)"),
    ("cylinder", "max_iterations = 5000", "max_iteration = 5000", "did you mean task.stop.max_iterations?"),
    ("cylinder", 'interaction = "desired"', 'interacton = "desired"', "did you mean task.interaction?"),
    ("cylinder", "fovy_deg = 45.0", "fovy = 45.0", "camera.fovy: unknown key (did you mean camera.fovy_deg?)"),
    ("cylinder", "fovy_deg = 45.0", "fovy_deg = 45.0\nchek_fov = true", "did you mean camera.check_fov?"),
    ("rigid", "[start]", "[perturbations]\nnoise_pix = 0.5\n\n[start]", "did you mean perturbations.noise_px?"),
    ("cylinder", "velocity = [", "velocty = [", "task.secondary.velocty: unknown key (did you mean"),
    ("cylinder", 'scene = "ur5_cylinder"', 'scnee = "ur5_cylinder"', "arm.scnee: unknown key (did you mean arm.scene"),
    ("corner", "q0 = [", "q00 = [", "cart.q00: unknown key (did you mean cart.q0?)"),
    ("cylinder", "[arm]", "[arm]\nq0 = [0.0, 0.0, 0.0]", "arm.q0: expected 6 joint angles"),
    ("cylinder", "max_iterations = 5000", "max_iterations = 1e11", "task.stop.max_iterations: expected an integer"),
    ("cylinder", "max_iterations = 5000", "max_iterations = 100000000000", "task.stop.max_iterations: expected"),
    ("tracking", "desired = { s = [0.0, 0.0] }", "desired = { s = [0.0, 0.0], terms_cMo = { t = [0.0, 0.0, -1.0] } }",
     "task.desired.terms_cMo: point depth"),
    ("rigid", 'robot = "ideal"', 'robot = "kuka"', 'robot: expected one of ideal, ur5, arm, cart, got "kuka"'),
    ("rigid", "[start]", "[vision]\nthreshold = 3\n\n[start]", "vision: unknown key (valid keys here:"),
    ("rigid", "lambda = 1.0", "lambda = nan", "task.lambda: expected a positive number"),
    ("rigid", "dt = 0.04", "dt = inf", "task.dt: expected a period in (0, 10] s, got"),
]


@pytest.mark.parametrize(("name", "old", "new", "message"), MISSPELT, ids=[m[2][:24] for m in MISSPELT])
def test_a_misspelt_or_bad_key_exits_2_naming_the_file_and_the_key(tmp_path, capsys, name, old, new, message):
    """Each edit is refused before anything runs: one line, the file, the key path, the closest valid key."""
    p = edited(tmp_path, name, old, new, "edited.toml")
    assert cli.main(["run", str(p), "--quiet", "--max-iter", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("vservo-sim: ") and "edited.toml: " in err
    assert message in err


def test_an_unknown_scene_exits_2_listing_the_scenes(tmp_path, capsys):
    """arm.scene naming no file is refused by the UR5 plant, before any render, naming the key."""
    p = edited(tmp_path, "cylinder", 'scene = "ur5_cylinder"', 'scene = "ur5_nowhere"')
    assert cli.main(["run", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "arm.scene" in err and "ur5_cylinder" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\xff\xfe\x00robot", "not UTF-8 text (byte 0xff at offset 0)"),
        (b"robot = \"ideal\"\x00\x00", "holds NUL bytes"),
        ("robot = 'é'".encode("latin-1"), "not UTF-8 text (byte 0xe9 at offset 9)"),
    ],
)
def test_binary_and_non_utf8_files_exit_2(tmp_path, capsys, content, message):
    """A file that is not UTF-8 text is one line naming the file and what is wrong with it."""
    p = tmp_path / "bin.toml"
    p.write_bytes(content)
    assert cli.main(["run", str(p), "--quiet"]) == 2
    assert f"bin.toml: {message}" in capsys.readouterr().err


def test_a_folder_named_like_a_scenario_does_not_shadow_it(tmp_path, monkeypatch):
    """`run rigid --out rigid`, then `run rigid`: the name still means the shipped scenario."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "rigid", "--quiet", "--out", "rigid"]) == 0
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "2"]) == 0
    assert strict(tmp_path / "rigid" / "summary.json")["scenario"] == "rigid"


# -- output paths, checked before the run ---------------------------------------------------------------------

@pytest.mark.parametrize(
    ("flag", "make", "message"),
    [
        ("--out", lambda d: (d / "f").write_text("x") and d / "f", "exists and is not a folder"),
        ("--out", lambda d: (d / "f").write_text("x") and d / "f" / "sub", "cannot create the folder"),
        ("--out", lambda d: Path("/proc/vservo-sim-test"), "cannot create the folder"),
        ("--out", lambda d: "", "empty path"),
        ("--rrd", lambda d: d, "is a folder"),
        ("--rrd", lambda d: d / "x.txt", "expected a .rrd file"),
        ("--rrd", lambda d: Path("/proc/vservo-sim-test.rrd"), "not writable"),
        ("--rrd", lambda d: "", "empty path"),
    ],
)
def test_bad_output_paths_are_refused_before_the_plant_is_built(tmp_path, capsys, monkeypatch, flag, make, message):
    """A bad --out or --rrd exits 2 at once: no plant is built, nothing runs, nothing is written."""

    def no_plant(*a, **k):
        raise AssertionError("the plant was built before the output paths were checked")

    monkeypatch.setattr(commands, "make_plant", no_plant)
    assert cli.main(["run", "rigid", "--quiet", flag, str(make(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert flag in err and message in err


def test_max_iter_out_of_range_exits_2(capsys):
    """--max-iter is bounded like task.stop.max_iterations."""
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "0"]) == 2
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", str(10**12)]) == 2
    assert capsys.readouterr().err.count("--max-iter: expected an integer in [1, 1000000]") == 2


@pytest.mark.parametrize(("flag", "views"), [([], [0, 8, 9]), (["--view-every", "3"], [0, 3, 6, 9])])
def test_view_every_sets_the_recorded_views_and_the_series_stay_at_every_period(tmp_path, flag, views):
    """`run --rrd F --view-every K`: the view (drawn features, paths) at periods 0, K, 2K... and the last one
    (by default K = 8); the error series at every period and at the last observation (9 twists, 10 steps)."""
    f = tmp_path / "r.rrd"
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "9", "--rrd", str(f), *flag]) == 0
    assert iterations(f, "/world/camera/image/features/current/points") == views
    assert iterations(f) == list(range(10))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--view-every", "0", "--rrd", "r.rrd"], "--view-every: expected an integer in [1, 1000000], got 0"),
        (["--view-every", "2"], "--view-every: nothing is recorded (add --rrd FILE or --report DIR)"),
    ],
)
def test_a_bad_view_every_exits_2_before_the_run(tmp_path, capsys, monkeypatch, args, message):
    """A --view-every below 1, or without a recording to apply to, is one line and exit 2; nothing is written."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "rigid", "--quiet", *args]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_a_refused_run_keeps_the_previous_runs_outputs(tmp_path, capsys):
    """A run refused before it starts (a bad scene) leaves the folder's previous summary and trace as they were."""
    out = tmp_path / "o"
    assert cli.main(["run", "rigid", "--quiet", "--out", str(out)]) == 0
    before = (out / "summary.json").read_text()
    p = edited(tmp_path, "cylinder", 'scene = "ur5_cylinder"', 'scene = "ur5_nowhere"')
    assert cli.main(["run", str(p), "--quiet", "--out", str(out), "--overwrite"]) == 2
    assert (out / "summary.json").read_text() == before and (out / "trace.csv").is_file()


def test_a_failed_run_replaces_both_files(tmp_path):
    """A run that ends lost writes its own summary and trace: never the previous run's summary beside its trace."""
    out = tmp_path / "o"
    assert cli.main(["run", "rigid", "--quiet", "--out", str(out)]) == 0
    lost = edited(tmp_path, "camera_retreat", '"current"', '"desired"')
    assert cli.main(["run", str(lost), "--quiet", "--out", str(out), "--overwrite"]) == 1
    s = strict(out / "summary.json")
    rows = (out / "trace.csv").read_text().strip().splitlines()
    assert s["scenario"] == "camera_retreat" and s["status"] == "lost" and len(rows) == s["iterations"] + 2
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_summary_json_is_strict_and_says_why_a_number_is_missing(tmp_path):
    """A non-finite number in a summary is written null, and summary.missing names it and why."""
    from vservo_sim.app.outputs import write_json

    p = write_json({"a": 1.0, "plant": {"cond_max": float("nan"), "ratios": [1.0, float("inf")]}}, tmp_path / "s.json")
    s = strict(p)
    assert s["plant"]["cond_max"] is None and s["plant"]["ratios"] == [1.0, None] and s["a"] == 1.0
    assert set(s["missing"]) == {"plant.cond_max", "plant.ratios[1]"} and "nan" in s["missing"]["plant.cond_max"]


def test_a_full_disk_is_one_line_exit_1_and_never_leaves_the_previous_summary_beside_the_new_trace(
    tmp_path, monkeypatch, capsys
):
    """When the summary cannot be written after the trace was (a full disk): exit 1 (the run ran), one line
    naming the file and the reason, and the folder holds no summary of an older run."""
    from vservo_sim import files

    out = tmp_path / "o"
    assert cli.main(["run", "rigid", "--quiet", "--out", str(out)]) == 0
    temporary = files.temporary_beside

    def full_disk(path, *args):
        if path.name == "summary.json":
            raise OSError(28, "No space left on device")
        return temporary(path, *args)

    monkeypatch.setattr(files, "temporary_beside", full_disk)
    capsys.readouterr()
    assert cli.main(["run", "prismatic", "--quiet", "--out", str(out), "--overwrite"]) == 1
    assert capsys.readouterr().err.splitlines() == [
        f"vservo-sim: cannot write {out / 'summary.json'}: No space left on device"
    ]
    assert not (out / "summary.json").exists()
    assert "line2.theta" in (out / "trace.csv").read_text().splitlines()[0]  # the new run's trace (three lines)


def test_a_recorder_that_fails_mid_run_ends_the_run_with_status_error_naming_it(tmp_path):
    """The recording process killed during a run: the run stops with status error, its message says the
    recording failed and how, and the run's result up to there is whole."""
    from vservo_sim.loop.runner import run
    from vservo_sim.record import Recorder
    from vservo_sim.scenario.plants import make_plant
    from vservo_sim.scenario.scenario import load_scenario

    sc = load_scenario("rigid", {"task.stop.at_convergence": False, "task.stop.max_iterations": 3000})
    plant = make_plant(sc, ideal=True)
    rec = Recorder(tmp_path / "r.rrd", scenario_name=sc.name, features=sc.features, targets=sc.targets,
                   intrinsics=plant.intrinsics, wMo=plant.wMo)  # fmt: skip

    def kill_at_100(i: int, en: float) -> None:
        if i == 100:
            kill_recording_process(rec)

    result = run(sc, plant=plant, recorder=rec, progress=kill_at_100)
    assert result.status == "error"
    assert "RecordingError" in result.summary["message"] and "killed by signal 9" in result.summary["message"]
    assert 100 < len(result.iters) < 3000 and np.all(np.isfinite(result.error_norm[:-1]))  # the end state


def test_a_run_lost_at_the_start_writes_strict_json_with_the_reason(tmp_path):
    """No observation at all: final_error_norm is null, and summary.missing says why."""
    p = edited(tmp_path, "rigid", "t = [0.05, -0.04, 1.3]", "t = [0.05, -0.04, -1.3]")
    out = tmp_path / "o"
    assert cli.main(["run", str(p), "--quiet", "--out", str(out)]) == 1
    s = strict(out / "summary.json")
    assert s["status"] == "lost" and s["final_error_norm"] is None
    assert "no observation" in s["missing"]["final_error_norm"]


def test_a_bug_shows_its_traceback_in_a_subprocess(tmp_path):
    """As a shell sees it: an unexpected exception exits 1 with Python's traceback (not a one-line user error),
    after the run so far is written."""
    code = (
        "import sys; from vservo_sim.control import task; step = task.TaskFunction.step; n = [0]\n"
        "def broken(self, *a, **k):\n"
        "    n[0] += 1\n"
        "    if n[0] == 3: raise ZeroDivisionError('a bug')\n"
        "    return step(self, *a, **k)\n"
        "task.TaskFunction.step = broken\n"
        "from vservo_sim.app.cli import main; sys.exit(main(sys.argv[1:]))\n"
    )
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-c", code, "run", "rigid", "--quiet", "--out", str(out)],
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert r.returncode == 1 and "Traceback" in r.stderr and "ZeroDivisionError: a bug" in r.stderr
    assert strict(out / "summary.json")["status"] == "error"


#: ``vservo-sim`` that says ``ready`` on its stdout once its loop has computed READY twists.
STARTED = textwrap.dedent(
    """
    import sys
    from vservo_sim.control import task

    calls, step = [0], task.TaskFunction.step

    def counted(self, *a, **k):
        calls[0] += 1
        if calls[0] == {ready}:
            print("ready", flush=True)
        return step(self, *a, **k)

    task.TaskFunction.step = counted
    from vservo_sim.app.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def _start(out: Path, args: list[str], ready: int = 20) -> subprocess.Popen:
    """``vservo-sim run ARGS --quiet --out OUT --rrd OUT/run.rrd`` with the default signal dispositions, returned
    once its loop has computed ``ready`` twists (it says so on its stdout)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", STARTED.format(ready=ready), "run", *args, "--quiet", "--out", str(out), "--rrd",
         str(out / "run.rrd")],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: [signal.signal(s, signal.SIG_DFL) for s in (signal.SIGINT, signal.SIGTERM)],
    )  # fmt: skip
    assert read_line(proc, 300) == "ready"
    return proc


def test_two_runs_into_one_folder_the_second_refuses(tmp_path, capsys):
    """While a run holds --out DIR, a second run given DIR exits 2 naming the first one's pid; the first's
    files are whole."""
    out = tmp_path / "o"
    first = _start(out, ["cylinder", "--ideal", "--max-iter", "300000"])
    try:
        assert first.poll() is None, first.communicate()
        assert cli.main(["run", "rigid", "--quiet", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "in use by another vservo-sim run" in err and str(first.pid) in err
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    s = strict(out / "summary.json")
    assert s["scenario"] == "cylinder" and s["status"] == "interrupted"


def test_a_bug_shows_its_traceback_after_writing_the_run_so_far(tmp_path, monkeypatch):
    """An unexpected exception is not a user error: it propagates, and the outputs up to it are written."""
    from vservo_sim.control.task import TaskFunction

    calls = {"n": 0}
    step = TaskFunction.step

    def broken(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 5:
            raise RuntimeError("a bug in the control law")
        return step(self, *a, **k)

    monkeypatch.setattr(TaskFunction, "step", broken)
    out = tmp_path / "o"
    with pytest.raises(RuntimeError, match="a bug in the control law"):
        cli.main(["run", "rigid", "--quiet", "--out", str(out)])
    s = strict(out / "summary.json")
    assert s["status"] == "error" and "internal error: RuntimeError" in s["message"] and s["iterations"] == 4


# -- exit statuses, as a shell sees them ----------------------------------------------------------------------

def test_exit_0_for_a_run_that_converges(tmp_path):
    r = vservo("run", "rigid", "--quiet", "--out", str(tmp_path / "o"))
    assert r.returncode == 0 and r.stderr == ""


def test_exit_1_for_a_run_that_fails_and_says_why(tmp_path):
    p = edited(tmp_path, "camera_retreat", '"current"', '"desired"')
    r = vservo("run", str(p), "--out", str(tmp_path / "o"))
    assert r.returncode == 1 and "lost" in r.stdout


def test_exit_2_for_bad_input_in_one_line_without_traceback(tmp_path):
    p = edited(tmp_path, "rigid", "lambda = 1.0", "lamda = 1.0")
    r = vservo("run", str(p))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [f"vservo-sim: {p}: task.lamda: unknown key (did you mean task.lambda?)"]


def _interrupt(tmp_path: Path, sig: signal.Signals, args: list[str], ready: int) -> tuple[int, str, Path]:
    """Start a recorded run, send ``sig`` once its loop has computed ``ready`` twists; its exit status, stderr
    and folder."""
    out = tmp_path / "o"
    proc = _start(out, args, ready)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, out


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_ideal_run_keeps_everything(tmp_path, sig, status):
    """SIGINT / SIGTERM mid-run: exit 130 / 143, status interrupted, the trace of every whole period, and a
    recording that `rerun rrd verify` accepts."""
    code, err, out = _interrupt(tmp_path, sig, ["cylinder", "--ideal", "--max-iter", "300000"], ready=20)
    assert code == status, err
    assert "Traceback" not in err and f"{sig.name} after" in err
    s = strict(out / "summary.json")
    rows = (out / "trace.csv").read_text().strip().splitlines()
    assert s["status"] == "interrupted" and s["iterations"] > 10 and len(rows) == s["iterations"] + 2
    assert (out / "run.rrd").is_file() and not list(out.glob("*.part"))
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(out / "run.rrd")], capture_output=True, env=ENV)
    assert verify.returncode == 0, verify.stderr
    replay = vservo("replay", str(out / "run.rrd"))
    assert replay.returncode == 0 and "complete: yes" in replay.stdout and "status: interrupted" in replay.stdout


def test_an_interrupted_rendered_run_keeps_everything(tmp_path):
    """The same on the rendered UR5 (320x240): the plant is closed, the outputs are whole."""
    sc = edited(tmp_path, "cylinder", "width = 640\nheight = 480", "width = 320\nheight = 240")
    code, err, out = _interrupt(tmp_path, signal.SIGINT, [str(sc), "--max-iter", "5000"], ready=3)
    assert code == 130, err
    s = strict(out / "summary.json")
    assert s["status"] == "interrupted" and s["robot"] == "ur5" and s["iterations"] > 0
    assert len((out / "trace.csv").read_text().strip().splitlines()) == s["iterations"] + 2  # header, end
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(out / "run.rrd")], capture_output=True, env=ENV)
    assert verify.returncode == 0, verify.stderr


def test_a_recording_that_fails_at_close_is_one_line_exit_1_and_the_other_outputs_are_written(
    tmp_path, monkeypatch, capsys
):
    """The recording process gone when the run closes its recording: exit 1 (the run ran), one line naming
    --rrd, how the recording ended and that it is lost; the summary and trace are written, and the cut
    recording is not put in place."""

    from vservo_sim.app.commands import run as commands

    make = commands._recorder

    def recorder(*args):
        rec = make(*args)
        close = rec.close

        def killed_then_closed(summary=None) -> None:
            kill_recording_process(rec)
            close(summary)

        rec.close = killed_then_closed
        return rec

    monkeypatch.setattr(commands, "_recorder", recorder)
    out, rrd = tmp_path / "o", tmp_path / "run.rrd"
    capsys.readouterr()
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "20", "--out", str(out), "--rrd", str(rrd)]) == 1
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"vservo-sim: --rrd: {rrd}: the recording of this run is lost (recording failed at close")
    assert "signal 9" in line and line.endswith("; no recording was written")
    assert strict(out / "summary.json")["status"] == "max_iterations" and (out / "trace.csv").exists()
    assert not rrd.exists() and not list(tmp_path.glob(".run.*.rrd.part"))
