"""Hostile scenario files and arguments, as a shell sees them: each is refused with exit status 2 and one line
on stderr that names the file and the key (at most a few hundred characters), never a traceback or a hang."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import edited
from vservo_sim.app.cli import MAX_MESSAGE

ENV = {**os.environ, "CI": "true", "MUJOCO_GL": "egl", "PYTHONWARNINGS": "ignore"}
MODELS = Path(__file__).resolve().parents[1] / "models"


def vservo(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "vservo_sim.app.cli", *args], capture_output=True, text=True, env=ENV, cwd=cwd,
        timeout=timeout, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def refused(r: subprocess.CompletedProcess, *needles: str) -> str:
    """The one line of a refusal: exit 2, one line on stderr holding every needle, no traceback."""
    err = r.stderr
    assert "Traceback" not in err, err
    assert r.returncode == 2, f"exit {r.returncode}: {err!r}"
    lines = err.splitlines()
    assert len(lines) == 1, f"{len(lines)} lines: {err!r}"
    assert len(lines[0]) <= MAX_MESSAGE, f"{len(lines[0])} characters: {lines[0][:200]!r}"
    for n in needles:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"
    return lines[0]


RIGID_DESIRED = "desired = { cMo = { t = [0.0, 0.0, 1.0], thetau_deg = [0.0, 0.0, 0.0] } }"


# -- files that are no scenario file --------------------------------------------------------------------------


@pytest.mark.parametrize("opener", ["[", "{a = "])
def test_tables_or_arrays_nested_500_deep_are_one_line(tmp_path, opener):
    """500 nested arrays (a RecursionError in tomllib) or inline tables: refused, naming the file."""
    closer = "]" if opener == "[" else "}"
    (tmp_path / "deep.toml").write_text("a = " + opener * 500 + "1" + closer * 500 + "\n")
    refused(vservo("run", "deep.toml", "--ideal", cwd=tmp_path), "deep.toml", "nested")


def test_nesting_that_tomllib_parses_is_refused_past_the_limit(tmp_path):
    """60 nested arrays parse, and are still refused (a scenario nests a few levels)."""
    (tmp_path / "deep.toml").write_text("a = " + "[" * 60 + "]" * 60 + "\n")
    refused(vservo("run", "deep.toml", "--ideal", cwd=tmp_path), "deep.toml", "nested deeper than 32")


def test_a_symlink_loop_as_the_scenario_is_one_line(tmp_path):
    """a.toml -> b.toml -> a.toml: refused, naming the loop."""
    (tmp_path / "a.toml").symlink_to("b.toml")
    (tmp_path / "b.toml").symlink_to("a.toml")
    for cmd in ("run", "linkage"):
        refused(vservo(cmd, "a.toml", cwd=tmp_path), "a.toml", "symbolic links")


@pytest.mark.parametrize("cmd", ["run", "linkage", "sweep"])
def test_a_fifo_as_the_scenario_is_refused_without_blocking(tmp_path, cmd):
    """A FIFO no one writes to: refused from its stat at once (a read would block for ever)."""
    os.mkfifo(tmp_path / "pipe.toml")
    args = [cmd, "pipe.toml"] + (["--grid", "roll_deg=0:1:2", "--out", "o"] if cmd == "sweep" else [])
    refused(vservo(*args, cwd=tmp_path, timeout=60), "pipe.toml", "is a FIFO")


@pytest.mark.parametrize(("path", "kind"), [("/dev/zero", "a character device"), (".", "a folder")])
def test_a_device_or_a_folder_as_the_scenario_is_refused(tmp_path, path, kind):
    """/dev/zero is never read (it has no end), a folder is named as one."""
    refused(vservo("run", path, "--ideal", cwd=tmp_path, timeout=60), f"is {kind}")


# -- values the schema must refuse ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("gains", "needle"),
    [("alpha = 1, beta = 2, gamma = 2", "0 < alpha < 1"), ("alpha = 0.5, beta = 0.5, gamma = 1.5", "unstable")],
)
def test_filter_gains_the_filter_refuses_are_refused_by_the_schema(tmp_path, gains, needle):
    """The schema applies the alpha-beta-gamma filter's own stability rule, naming task.feedforward."""
    p = edited(tmp_path, "rigid", "dt = 0.04", f'dt = 0.04\nfeedforward = {{ filter = "abg", {gains} }}')
    refused(vservo("run", str(p), "--ideal"), "rigid.toml", "task.feedforward", needle)


def test_a_component_named_twice_is_refused_naming_the_key(tmp_path):
    """features = ["Xc", "Xc", "Yc"]: refused at targets[0].features."""
    p = edited(tmp_path, "rigid", 'type = "points"\n', 'type = "points"\nfeatures = ["Xc", "Xc", "Yc"]\n')
    refused(vservo("run", str(p), "--ideal"), "targets[0].features", "names a component twice (Xc)")


def test_a_1001_point_target_is_a_short_line_naming_the_key(tmp_path):
    """A list longer than the schema allows: the line names the key and cuts the list (not a 24 KB dump)."""
    pts = ", ".join(f"[{0.001 * i:.3f}, 0.0, 0.0]" for i in range(1001))
    old = "points = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]"
    p = edited(tmp_path, "rigid", old, f"points = [{pts}]")
    line = refused(vservo("run", str(p), "--ideal"), "targets[0].points", "at most 1000", "(1001 items)")
    assert len(line) < 300


@pytest.mark.parametrize("s", ["[1e300, 1e300, 1e300, 0, 0, 0, 0, 0]", "[1e200, 1e200, 1, 0, 0, 0, 0, 0]"])
def test_a_too_large_desired_s_blames_task_desired_s(tmp_path, s):
    """L at a huge s_d is not finite: the blame is on task.desired.s, not on the sound start.cMo."""
    p = edited(tmp_path, "rigid", RIGID_DESIRED, f"desired = {{ s = {s} }}")
    line = refused(vservo("run", str(p), "--ideal"), "task.desired.s")
    assert "start.cMo" not in line


def test_schema_update_docs_refuses_markers_in_reverse_order(tmp_path):
    """End marker before the begin marker: refused, and the file is left as it was."""
    doc = tmp_path / "doc.md"
    text = "a\n<!-- schema:end -->\nb\n<!-- schema:begin -->\n"
    doc.write_text(text)
    refused(vservo("schema", "--update-docs", str(doc)), "--update-docs", "reverse order")
    assert doc.read_text() == text


# -- arguments ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [((), "vservo-sim: error: "), (("run",), "vservo-sim run: error: "),
     (("run", "x", "--max-iter", "q"), "--max-iter"), (("bogus",), "invalid choice"), (("linkage",), "--examples")],
)  # fmt: skip
def test_argument_errors_are_one_line_with_status_2(args, needle):
    """argparse's usage and error (2-4 lines) become one line that points at --help."""
    refused(vservo(*args), needle, "--help")


# -- the plants' sections (the UR5's world is built, nothing is run) -----------------------------------------


def test_arm_q0_outside_the_joint_limits_is_one_line(tmp_path):
    """q0 with a wrist beyond +-2 pi: refused at arm.q0, naming the joint and its limits."""
    p = edited(tmp_path, "sphere", 'scene = "ur5_sphere"', 'scene = "ur5_sphere"\nq0 = [0, 0, 0, 0, 0, 9]')
    refused(vservo("run", str(p), "--quiet"), "arm.q0", "wrist_3_joint", "[-6.2832, 6.2832]")


def test_a_camera_larger_than_the_offscreen_buffer_is_one_line(tmp_path):
    """2000x1500 on a 1280x960 buffer: refused at camera, saying how to enlarge the buffer."""
    p = edited(tmp_path, "sphere", "width = 640\nheight = 480", "width = 2000\nheight = 1500")
    refused(vservo("run", str(p), "--quiet"), "camera", "offscreen buffer 1280x960")


def _own_scene(folder: Path, include: str | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    text = (MODELS / "scenes" / "ur5_sphere.xml").read_text()
    head = '<mujoco model="ur5_sphere">'
    assert head in text
    target = include or str(MODELS / "ur5" / "ur5.xml")  # a scene that includes its arm itself
    (folder / "mine.xml").write_text(text.replace(head, f'{head}\n  <include file="{target}"/>'))


def test_a_mujoco_include_error_is_one_line(tmp_path):
    """A scene whose include is missing: MuJoCo's multi-line error as one line at arm.scene."""
    _own_scene(tmp_path / "scn", include="nowhere.xml")
    edited(tmp_path, "sphere", 'scene = "ur5_sphere"', 'scene = "scn/mine.xml"')
    refused(vservo("run", "sphere.toml", "--quiet", cwd=tmp_path), "arm.scene", "nowhere.xml")


def test_a_relative_arm_scene_is_taken_from_the_scenario_files_folder(tmp_path):
    """arm.scene = "scn/mine.xml" beside the scenario, run from another folder: the scene loads (the run then
    stops at the next check, a q0 beyond the limits), where the current folder would have no such scene."""
    _own_scene(tmp_path / "case" / "scn")
    new = 'scene = "scn/mine.xml"\nq0 = [0, 0, 0, 0, 0, 9]'
    edited(tmp_path / "case", "sphere", 'scene = "ur5_sphere"', new)
    refused(vservo("run", str(Path("case") / "sphere.toml"), "--quiet", cwd=tmp_path), "arm.q0", "wrist_3_joint")


@pytest.mark.slow
def test_a_scenario_with_a_relative_arm_scene_runs_from_any_folder(tmp_path):
    """The same scene, run for two periods from the scenario's parent folder: exit 0."""
    _own_scene(tmp_path / "case" / "scn")
    edited(tmp_path / "case", "sphere", 'scene = "ur5_sphere"', 'scene = "scn/mine.xml"')
    r = vservo("run", str(Path("case") / "sphere.toml"), "--quiet", "--max-iter", "2", cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr


def test_a_reader_that_goes_away_ends_the_command_quietly():
    """``vservo-sim list | head -1``: the pipe closed by its reader ends the command with 141 (128 + SIGPIPE), and
    no traceback."""
    r = subprocess.run(
        ["bash", "-c", f"'{sys.executable}' -c 'import sys; from vservo_sim.app.cli import main; "
         "sys.exit(main(sys.argv[1:]))' list | head -c 1 >/dev/null; echo \"${PIPESTATUS[0]}\" >&2"],
        capture_output=True, text=True, env=ENV, timeout=120,
    )
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines()[-1] in ("0", "141"), r.stderr
