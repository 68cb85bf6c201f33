"""Reports from a recording alone: the run read back, summary.json, and the paper-style figure."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from record_support import SQUARE, STEPS, K, frame, links_at, record, record_run, recorder, step
from vservo_sim.errors import InputError
from vservo_sim.features import FeatureSet
from vservo_sim.geometry import pose
from vservo_sim.pinhole.draw import Drawing2D, draw_feature
from vservo_sim.report import draw_figure, read_run, write_report

VSERVO = str(Path(sys.executable).with_name("vservo-sim"))
ENV = dict(os.environ, CI="true")


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    """A recorded robot run of four points (images on even steps), and what was logged."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    path = tmp_path_factory.mktemp("report") / "robot.rrd"
    return path, fs, record_run(path, fs, SQUARE, images=True, robot=True)


def drawn(fs: FeatureSet, s: np.ndarray) -> Drawing2D:
    out = Drawing2D()
    for f, sl in zip(fs.features, fs.slices):
        out.extend(draw_feature(f, s[sl], K))
    return out


def test_the_series_read_back_are_the_logged_ones(robot_run):
    """read_run gives the logged errors (in the order of s), norms, T_S, times, poses, qdot and cond(J)."""
    path, fs, logged = robot_run
    data = read_run(path)
    assert data.labels == list(fs.labels)
    np.testing.assert_array_equal(data.iterations, np.arange(STEPS))
    np.testing.assert_allclose(data.t, [st["t"] for st in logged], atol=1e-9)
    np.testing.assert_allclose(data.error, [st["error"] for st in logged], atol=1e-6)
    np.testing.assert_allclose(data.error_norm, [st["error_norm"] for st in logged], atol=1e-6)
    np.testing.assert_allclose(data.T_S, [st["T_S"] for st in logged], atol=1e-6)
    np.testing.assert_allclose(data.wMc, [st["wMc"] for st in logged], atol=1e-6)
    np.testing.assert_allclose(data.qdot, [[st["scalars"][f"qdot/{j}"] for j in range(6)] for st in logged], atol=1e-6)
    np.testing.assert_allclose(data.cond_J, [st["scalars"]["cond_J"] for st in logged], atol=1e-6)
    np.testing.assert_allclose(data.K, K.K, rtol=1e-6)
    assert (data.width, data.height) == (K.width, K.height)
    assert len(data.target_points) == len(SQUARE) and data.name == "four-points"


def test_the_start_and_end_views_hold_the_image_and_features_of_those_iterations(robot_run):
    """The start view is iteration 0 with frame 0; the end view is the last iteration with the latest frame
    logged at or before it (frame 10: odd steps have none), and the features drawn at those iterations."""
    path, fs, logged = robot_run
    data = read_run(path)
    assert (data.start.iteration, data.end.iteration) == (0, STEPS - 1)
    assert np.abs(data.start.image.astype(float) - frame(0)).mean() < 3.0
    assert np.abs(data.end.image.astype(float) - frame(STEPS - 2)).mean() < 3.0
    np.testing.assert_allclose(data.end.current[1], np.reshape(drawn(fs, logged[-1]["s"]).points, (-1, 2)), atol=1e-3)
    np.testing.assert_allclose(data.start.desired[1], np.reshape(drawn(fs, fs.s_d).points, (-1, 2)), atol=1e-3)


def test_write_report_writes_the_recorded_summary_and_a_png_figure(robot_run, tmp_path):
    """summary.json is the summary given to close (strict JSON); figure.png is a PNG image."""
    path, _, _ = robot_run
    figure = write_report(path, tmp_path / "out")
    assert figure == tmp_path / "out" / "figure.png"
    assert json.loads((tmp_path / "out" / "summary.json").read_text()) == {
        "status": "max_iterations",
        "iterations": STEPS,
    }
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_time_plot_has_units_and_the_error_norm_a_log_scale(robot_run):
    """Each 2D axis has x and y labels with units in parentheses; ||s - s_d|| is on a log y axis; a robot
    adds the joint velocities and cond(J)."""
    data = read_run(robot_run[0])
    fig = draw_figure(data)
    axes = [a for a in fig.axes if a.name != "3d"]
    titles = {a.get_title() for a in axes}
    assert {"joint velocities", "condition number of the robot Jacobian", r"$\|s - s_d\|$"} <= titles
    for a in axes:
        assert "(" in a.get_xlabel() and "(" in a.get_ylabel(), a.get_title()
    (norm,) = [a for a in axes if a.get_title() == r"$\|s - s_d\|$"]
    assert norm.get_yscale() == "log"
    for a in [a for a in fig.axes if a.name == "3d"]:
        assert all("(m)" in lab for lab in (a.get_xlabel(), a.get_ylabel(), a.get_zlabel()))


def test_a_free_camera_has_no_robot_row_and_a_blank_image_plane(tmp_path):
    """Without qdot and cond(J) there is no robot row; without images, the views hold no image."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    path = tmp_path / "ideal.rrd"
    record_run(path, fs, SQUARE, images=False, scalars=False)
    data = read_run(path)
    assert data.qdot is None and data.cond_J is None and data.start.image is None
    titles = {a.get_title() for a in draw_figure(data).axes}
    assert "joint velocities" not in titles and "image at the start (iteration 0)" in titles


def test_transitions_are_marked_on_every_time_plot(robot_run):
    """Each (iteration, name) transition is a vertical line at its time on each time plot, named there."""
    data = read_run(robot_run[0], transitions=[(4, "phase 2")])
    t4 = data.t[4]
    time_axes = [a for a in draw_figure(data).axes if a.get_xlabel() == "t (s)"]
    assert len(time_axes) == 5
    for a in time_axes:
        marks = [ln for ln in a.get_lines() if len(ln.get_xdata()) == 2 and np.allclose(ln.get_xdata(), t4)]
        assert marks, a.get_title()
        assert "phase 2" in [t.get_text() for t in a.texts]


def test_a_report_of_a_file_that_is_not_a_recording_is_a_user_error(tmp_path):
    bad = tmp_path / "x.rrd"
    bad.write_bytes(b"hello world")
    with pytest.raises(InputError, match="not a Rerun recording"):
        write_report(bad, tmp_path / "out")


def test_a_report_into_a_path_that_is_a_file_is_a_user_error(robot_run, tmp_path):
    (tmp_path / "taken").write_text("")
    with pytest.raises(InputError, match="is not a folder"):
        write_report(robot_run[0], tmp_path / "taken")


@pytest.mark.slow
def test_replay_report_writes_both_files_and_exits_0(robot_run, tmp_path):
    """`vservo-sim replay FILE --report DIR`, run as a user runs it."""
    r = subprocess.run([VSERVO, "replay", str(robot_run[0]), "--report", str(tmp_path / "rep")], env=ENV,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "rep" / "figure.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "rep" / "summary.json").read_text())["status"] == "max_iterations"


@pytest.mark.slow
def test_the_report_of_a_cut_recording_says_incomplete_and_replay_exits_1(tmp_path):
    """A recording cut to half its size still gets its figure; summary.json says status null and why; exit 1."""
    whole, cut = tmp_path / "whole.rrd", tmp_path / "cut.rrd"
    record(whole, {"status": "converged"})
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = subprocess.run([VSERVO, "replay", str(cut), "--report", str(tmp_path / "rep")], env=ENV,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 1
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert summary["status"] is None and any("no footer" in p for p in summary["incomplete"])
    assert (tmp_path / "rep" / "figure.png").exists()


def test_phases_logged_by_the_recorder_are_the_figures_transitions(tmp_path):
    """Recorder.log_phase after the step of iteration 4 gives the transition (4, name) read back."""

    path = tmp_path / "phases.rrd"
    rec = recorder(path)
    for i in range(8):
        rec.log_step(**step(i))
        if i == 0:
            rec.log_phase("approach")
        if i == 4:
            rec.log_phase("align")
    rec.close({"status": "converged"})
    assert read_run(path).transitions == [(0, "approach"), (4, "align")]


def test_the_robot_is_drawn_at_the_start_and_the_end_with_its_base_path(robot_run):
    """read_run gives the robot's stick figure (its link origins in order) at the first and the last iteration
    and the path of its first link; the figure's two 3D panels draw them."""

    path, _, _ = robot_run
    data = read_run(path)
    for strip, i in ((data.robot_start, 0), (data.robot_end, STEPS - 1)):
        np.testing.assert_allclose(strip, [M[:3, 3] for M in links_at(i).values()], atol=1e-6)
    np.testing.assert_allclose(data.base_path, [links_at(i)["base"][:3, 3] for i in range(STEPS)], atol=1e-6)
    fig = draw_figure(data)
    start, end = fig.axes[0], fig.axes[1]
    for ax, strip in ((start, data.robot_start), (end, data.robot_end)):
        lines = [ln for ln in ax.get_lines() if ln.get_label() == "robot"]
        assert len(lines) == 1
        np.testing.assert_allclose(np.array(lines[0].get_data_3d()).T, strip)
        (base,) = [ln for ln in ax.get_lines() if ln.get_label() == "base path"]
        np.testing.assert_allclose(np.array(base.get_data_3d()).T, data.base_path)
