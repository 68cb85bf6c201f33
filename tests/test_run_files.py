"""The files of `run` and `replay --report` on a hostile or full file system: nothing written through a link,
nothing changed by a refused run, nothing lost without the user asking, a cut file never put in place."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rerun as rr

from vservo_sim.app import cli
from vservo_sim.scenario.scenario import SCENARIO_DIR

ENV = {**os.environ, "CI": "true", "MUJOCO_GL": "egl", "PYTHONWARNINGS": "ignore"}
FILES = (".vservo-sim.lock", "summary.json", "trace.csv")


def vservo(*args: str, fsize: int | None = None) -> subprocess.CompletedProcess:
    """``vservo-sim ARGS`` in a subprocess, its files limited to ``fsize`` bytes (a full disk) when given."""

    def limit() -> None:
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.run([sys.executable, "-m", "vservo_sim.app.cli", *args], capture_output=True, text=True,
                          env=ENV, timeout=300, preexec_fn=limit)  # fmt: skip


def tree(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, a link's target, a folder or FIFO's kind."""
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        if p.is_symlink():
            out[key] = "-> " + os.readlink(p)
        elif p.is_fifo():
            out[key] = "fifo"
        elif p.is_dir():
            out[key] = "dir"
        else:
            out[key] = p.read_bytes()
    return out


def lost_at_start(tmp_path: Path) -> Path:
    """rigid with the target behind the camera: lost before its first period."""
    text = (SCENARIO_DIR / "rigid.toml").read_text()
    assert "t = [0.05, -0.04, 1.3]" in text
    p = tmp_path / "behind.toml"
    p.write_text(text.replace("t = [0.05, -0.04, 1.3]", "t = [0.05, -0.04, -1.3]", 1))
    return p


PLANTED = {
    "a symbolic link": lambda p, victim: p.symlink_to(victim),
    "a folder": lambda p, victim: p.mkdir(),
    "a FIFO": lambda p, victim: os.mkfifo(p),
}


@pytest.mark.parametrize("name", FILES)
@pytest.mark.parametrize("kind", list(PLANTED))
def test_a_link_folder_or_fifo_where_a_run_file_goes_is_refused_and_the_victim_untouched(
    tmp_path, capsys, name, kind
):
    """`ln -s victim out/<file>` (or a folder, a FIFO there), then `run --out out`: one line naming the path
    and what is there, exit 2; the victim and the folder are as they were, even with --overwrite."""
    out, victim = tmp_path / "out", tmp_path / "victim.txt"
    out.mkdir()
    victim.write_text("precious\n")
    PLANTED[kind](out / name, victim)
    before = tree(tmp_path)
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "2", "--out", str(out), "--overwrite"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("vservo-sim: --out: ") and str(out / name) in line and f"is {kind}" in line
    assert tree(tmp_path) == before


@pytest.mark.parametrize("kind", list(PLANTED))
def test_a_link_folder_or_fifo_at_rrd_is_refused_and_the_victim_untouched(tmp_path, capsys, kind):
    """A link (or a FIFO) given as --rrd is refused before the run; a folder is refused as a folder."""
    rrd, victim = tmp_path / "r.rrd", tmp_path / "victim.txt"
    victim.write_text("precious\n")
    PLANTED[kind](rrd, victim)
    before = tree(tmp_path)
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "2", "--rrd", str(rrd)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("vservo-sim: --rrd: ") and str(rrd) in line
    assert tree(tmp_path) == before


@pytest.mark.parametrize("name", ["summary.json", "figure.png"])
def test_a_link_where_a_report_file_goes_is_refused_before_the_run(tmp_path, capsys, name):
    """`run --report DIR` with a link at DIR/summary.json or DIR/figure.png: exit 2, nothing written."""
    rep, victim = tmp_path / "rep", tmp_path / "victim.txt"
    rep.mkdir()
    victim.write_text("precious\n")
    (rep / name).symlink_to(victim)
    before = tree(tmp_path)
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "2", "--report", str(rep)]) == 2
    assert "is a symbolic link" in capsys.readouterr().err
    assert tree(tmp_path) == before


def test_a_refused_run_changes_nothing_on_disk(tmp_path, capsys):
    """A run refused after its paths were checked (an unknown scene) creates no --out, no lock, no --rrd
    folder and no --report folder."""
    text = (SCENARIO_DIR / "cylinder.toml").read_text().replace('scene = "ur5_cylinder"', 'scene = "ur5_nowhere"')
    (tmp_path / "bad.toml").write_text(text)
    before = tree(tmp_path)
    args = ["--out", str(tmp_path / "a" / "out"), "--rrd", str(tmp_path / "b" / "r.rrd"), "--report",
            str(tmp_path / "c" / "rep")]  # fmt: skip
    assert cli.main(["run", str(tmp_path / "bad.toml"), "--quiet", *args]) == 2
    assert "ur5_nowhere" in capsys.readouterr().err
    assert tree(tmp_path) == before


def test_a_second_run_into_the_same_out_refuses_unless_overwrite(tmp_path, capsys):
    """A second run into an --out that holds a run's outputs: exit 2, one line saying --overwrite, the first
    run's files byte for byte; with --overwrite, the second run's files."""
    out = tmp_path / "o"
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "3", "--out", str(out)]) == 0
    first = tree(out)
    capsys.readouterr()
    assert cli.main(["run", "prismatic", "--quiet", "--max-iter", "3", "--out", str(out)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert "holds the outputs of an earlier run" in line and "--overwrite" in line
    assert tree(out) == first
    assert cli.main(["run", "prismatic", "--quiet", "--max-iter", "3", "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "summary.json").read_text())["scenario"] == "prismatic"


def test_a_full_disk_on_out_writes_the_summary_and_exits_1_naming_the_trace(tmp_path):
    """Files limited to 20 kB (the trace of rigid is ~145 kB, its summary ~1 kB): the run ran, so exit 1 (not
    2); summary.json is written and whole, trace.csv is absent (no half file), and one line names it."""
    out = tmp_path / "o"
    r = vservo("run", "rigid", "--quiet", "--out", str(out), fsize=20_000)
    assert r.returncode == 1, r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith(f"vservo-sim: cannot write {out / 'trace.csv'}: ") and "File too large" in line
    assert json.loads((out / "summary.json").read_text())["status"] == "converged"
    assert sorted(p.name for p in out.iterdir()) == [".vservo-sim.lock", "summary.json"]


def test_a_full_disk_on_rrd_keeps_the_previous_recording_and_says_what_was_lost(tmp_path):
    """A good r.rrd, then a run whose recording outgrows the 300 kB files allow (2 periods take ~220 kB, the
    whole run ~390 kB): the cut recording is never renamed into place (r.rrd is the previous file, byte for
    byte), no temporary file is left, exit 1, and one line says this run's recording is lost, the previous kept."""
    rrd = tmp_path / "r.rrd"
    assert vservo("run", "rigid", "--quiet", "--max-iter", "2", "--rrd", str(rrd)).returncode == 0
    before = rrd.read_bytes()
    assert len(before) < 300_000
    r = vservo("run", "rigid", "--quiet", "--rrd", str(rrd), fsize=300_000)
    assert r.returncode == 1, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith(f"vservo-sim: --rrd: {rrd}: the recording of this run is lost (")
    assert line.endswith("the previous file is kept")
    assert rrd.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["r.rrd"]


def test_report_of_a_run_lost_at_its_first_frame_exits_1_and_draws_what_there_is(tmp_path, capsys):
    """`run --report` of a run that ends at iteration 0: exit 1 (the run's own status), the summary with the
    run's reason, and a figure of what the recording holds (the scene)."""
    rep = tmp_path / "rep"
    assert cli.main(["run", str(lost_at_start(tmp_path)), "--quiet", "--report", str(rep)]) == 1
    assert "not a recording" not in capsys.readouterr().err
    s = json.loads((rep / "summary.json").read_text())
    assert s["status"] == "lost" and s["iterations"] == 0 and s["message"]
    assert (rep / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sigint_during_replay_report_leaves_no_part_of_the_report(tmp_path, monkeypatch, capsys):
    """SIGINT while the figure is drawn: exit 130, one line, and the report folder holds neither summary.json
    nor figure.png nor a temporary file (a report is whole or absent)."""
    from vservo_sim.report import write as report_write

    rrd, rep = tmp_path / "r.rrd", tmp_path / "rep"
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "3", "--rrd", str(rrd)]) == 0

    def interrupted(data, path, *_format) -> None:
        Path(path).write_bytes(b"half a png")
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(report_write, "save_figure", interrupted)
    capsys.readouterr()
    assert cli.main(["replay", str(rrd), "--report", str(rep)]) == 130
    err = capsys.readouterr().err.splitlines()
    assert err == ["vservo-sim: SIGINT while drawing the report: no report was written"]
    assert not rep.exists() or list(rep.iterdir()) == []


def _foreign(path: Path) -> Path:
    rec = rr.RecordingStream("another_program")
    rec.save(str(path))
    rec.log("points", rr.Points3D([[0.0, 0.0, 0.0]]))
    rec.flush()
    rec.disconnect()
    return path


@pytest.mark.parametrize("report", [False, True])
def test_a_foreign_rrd_is_one_message_with_or_without_report(tmp_path, capsys, report):
    """Another program's Rerun file: the same one line, exit 2, whether it is summarised or drawn."""
    f = _foreign(tmp_path / "other.rrd")
    args = ["replay", str(f)] + (["--report", str(tmp_path / "rep")] if report else [])
    assert cli.main(args) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line == (
        f"vservo-sim: {f}: a Rerun file that holds nothing of a vservo-sim run (no writer document, scenario or "
        "||s - s_d|| series): another program's recording, or one cut before it began"
    )
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize(("path", "what"), [("/dev/zero", "a device"), ("/tmp", "a folder")])
def test_a_recording_path_that_is_not_a_file_says_what_it_is(capsys, path, what):
    """`replay /dev/zero` is one line saying it is a device (not "not found"), exit 2, without reading it."""
    assert cli.main(["replay", path]) == 2
    assert capsys.readouterr().err.splitlines() == [f"vservo-sim: {path} is {what}, not a recording file"]


def test_a_fifo_as_a_recording_is_refused_without_blocking(tmp_path, capsys):
    """A FIFO given to replay is refused at once (it is never opened)."""
    fifo = tmp_path / "r.rrd"
    os.mkfifo(fifo)
    assert cli.main(["replay", str(fifo)]) == 2
    assert capsys.readouterr().err.splitlines() == [f"vservo-sim: {fifo} is a FIFO, not a recording file"]


def test_atomic_write_refuses_a_link_planted_after_the_checks_and_leaves_the_victim(tmp_path):
    """A link planted at a file's place after the run's checks (a race): the write refuses it, one line naming
    the path; the victim is untouched and no temporary file is left."""
    from vservo_sim.errors import OutputWriteError
    from vservo_sim.files import write_text

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / "summary.json").symlink_to(victim)
    with pytest.raises(OutputWriteError, match="summary.json is a symbolic link"):
        write_text(tmp_path / "summary.json", "{}\n")
    assert victim.read_text() == "precious\n" and sorted(p.name for p in tmp_path.iterdir()) == [
        "summary.json", "victim.txt"]


def test_a_group_of_files_is_written_whole_or_not_at_all(tmp_path):
    """atomic_write_all: when the second file's fill fails, the first is not left in place and no temporary
    file remains."""
    from vservo_sim.errors import OutputWriteError
    from vservo_sim.files import atomic_write_all

    def full(tmp: Path) -> None:
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputWriteError, match="cannot write .*b.png: No space left on device"):
        atomic_write_all({tmp_path / "a.json": lambda t: t.write_text("{}"), tmp_path / "b.png": full})
    assert list(tmp_path.iterdir()) == []
