"""The report figure reads at a glance: a view chosen from the path, the room and a plan view where there is a
floor, the robot between start and end, series apart by style, the noise floor as a band, a joint move's twist
marked, joint velocities named with their units, phase names and legends clear of each other and of the data,
and vector formats for papers. Drawn from RunData made here (no run, no recording): fast."""

from __future__ import annotations

import io
import itertools

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from vservo_sim.app import cli
from vservo_sim.report import ImageView, RunData, draw_figure, write_run_report
from vservo_sim.report.data import no_drawing
from vservo_sim.report.figure import ROBOT, noise_floor, qdot_labels

N = 200
#: The line of sight of matplotlib's default 3D view (elev 30, azim -60 degrees): a path along it is a dot there.
SIGHT = np.array([np.cos(np.pi / 6) * np.cos(-np.pi / 3), np.cos(np.pi / 6) * np.sin(-np.pi / 3), 0.5])
ROOM = [
    {"name": "floor", "kind": "plane", "centre": [-4, -4, 0], "half_sizes": [6, 6, 0], "R": np.eye(3).ravel().tolist()},
    {"name": "wall_a", "kind": "box", "centre": [-4, 0.05, 0.8], "half_sizes": [4, 0.05, 0.8],
     "R": np.eye(3).ravel().tolist()},
]  # fmt: skip


def run_data(*, rendered: bool = False, robot: bool = False, room: bool = False, **kw) -> RunData:
    """A run of N rows whose camera travels 1.6 m along SIGHT, its error decaying to a noisy floor of 1e-3."""
    t = np.arange(N) * 0.04
    wMc = np.tile(np.eye(4), (N, 1, 1))
    wMc[:, :3, 3] = np.array([-1.0, -0.5, 0.2]) + np.linspace(0, 1.6, N)[:, None] * SIGHT
    rng = np.random.default_rng(0)
    en = np.maximum(0.5 * np.exp(-t / 0.5), 1e-3 * (1 + 0.5 * rng.standard_normal(N)) ** 2)
    error = np.column_stack([en, en * 1.001, -en, en * 0.999])  # two pairs of overlapping series
    image = np.zeros((48, 64, 3), np.uint8) if rendered else None
    links = [np.array([[0, 0, 0], [0.1, 0, 0.3], p]) for p in wMc[::20, :3, 3]]
    data = RunData(
        name="synthetic", t=t, iterations=np.arange(N), labels=["line0.rho", "line0.theta", "line1.rho", "line1.theta"],
        error=error, error_norm=en, T_S=np.zeros((N, 6)), wMc=wMc, K=np.array([[50, 0, 32], [0, 50, 24], [0, 0, 1.0]]),
        width=64, height=48, targets=[np.array([[0.0, 0, 0], [1.0, 0, 0]])],
        start=ImageView(0, image, no_drawing(), no_drawing()), end=ImageView(N - 1, image, no_drawing(), no_drawing()),
        summary={"status": "max_iterations", "converged_at": None},
    )  # fmt: skip
    if robot:
        data.qdot, data.cond_J = np.zeros((N, 5)), np.full(N, 10.0)
        data.qdot_names = ["v (m/s)", "omega (rad/s)", "q1dot (rad/s)", "q2dot (rad/s)", "q3dot (rad/s)"]
        data.robot_start, data.robot_end = links[0], links[-1]
        data.robot_poses = [(20 * k, p) for k, p in enumerate(links)]
    if room:
        data.room = ROOM
    for k, v in kw.items():
        setattr(data, k, v)
    return data


def drawn(data: RunData):
    fig = draw_figure(data)
    fig.canvas.draw()
    return fig


#: The full run's summary: a visual phase, a joint move, a visual phase.
PHASES = {"status": "completed", "converged_at": None, "phases": [
    {"name": "wall", "type": "visual", "start_iteration": 0, "periods": 180},
    {"name": "half_turn", "type": "joints", "start_iteration": 180, "periods": 6},
    {"name": "corner", "type": "visual", "start_iteration": 186, "periods": 13},
]}  # fmt: skip
TRANSITIONS = [(0, "wall"), (180, "half_turn"), (186, "corner")]  # the last two names side by side


@pytest.fixture(scope="module")
def full():
    """A rendered robot run in a room with three phases, the middle one a short joint move: data, figure."""
    data = run_data(rendered=True, robot=True, room=True, summary=PHASES, transitions=TRANSITIONS)
    return data, drawn(data)


@pytest.fixture(scope="module")
def bare():
    """An ideal run of the free camera: data, figure."""
    data = run_data()
    return data, drawn(data)


def axes_titled(fig, title: str):
    (ax,) = [a for a in fig.axes if a.get_title() == title]
    return ax


def test_the_3d_view_is_chosen_across_the_path(bare):
    """A camera path along the default line of sight (a dot there): the start and the end are drawn at least
    a quarter of the panel's width apart (18 px in the figures of the fixed view)."""
    data, fig = bare
    ax = fig.axes[0]
    p0, p1 = data.wMc[[0, -1], :3, 3]
    xy = [ax.transData.transform(proj3d.proj_transform(*p, ax.get_proj())[:2]) for p in (p0, p1)]
    assert np.linalg.norm(xy[1] - xy[0]) > 0.25 * ax.get_window_extent().width


def test_a_scene_with_a_floor_gets_its_walls_drawn_and_a_plan_view(full, bare):
    """With the room's floor and a wall: both 3D panels draw them, and a plan view from above is added, with
    the wall's footprint; without a room, neither."""
    with_room, without = full[1], bare[1]
    (plan,) = [a for a in with_room.axes if a.get_title().startswith("plan view")]
    assert len(plan.patches) == 1  # the wall
    assert not any(a.get_title().startswith("plan view") for a in without.axes)
    for ax in with_room.axes[:2]:
        assert sum(isinstance(c, Poly3DCollection) for c in ax.collections) == 2  # floor, wall
    assert not any(isinstance(c, Poly3DCollection) for c in without.axes[0].collections)


def test_the_robot_is_drawn_between_the_start_and_the_end_too(full):
    """Besides the bold robot of its panel, each 3D panel draws it faint at the recorded steps between."""
    for ax in full[1].axes[:2]:
        robots = [ln for ln in ax.get_lines() if ln.get_color() == ROBOT]
        assert len(robots) >= 5 and sum(ln.get_label() == "robot" for ln in robots) == 1


def test_overlapping_series_differ_in_line_style_as_well_as_colour(bare):
    lines = axes_titled(bare[1], "$s - s_d$").get_lines()
    series = [ln for ln in lines if len(ln.get_xdata()) == N]
    looks = [(ln.get_color(), ln.get_linestyle()) for ln in series]
    assert len(series) == 4 and len(set(looks)) == 4 and len({ls for _, ls in looks}) == 4


def test_a_rendered_runs_noise_floor_is_a_band_with_its_median(full, bare):
    """Rendered, one phase: after the decay, ||s - s_d|| is a 10-90 % band and a median line (about the
    floor, 1e-3), named in the legend; an ideal run, or one of phases, draws its series alone."""
    data = run_data(rendered=True)
    row, med, p10, p90 = noise_floor(data)
    assert 0 < row < N // 2 and p10 < med < p90 and 5e-4 < med < 2e-3
    ax = axes_titled(drawn(data), r"$\|s - s_d\|$")
    assert any(isinstance(c, PolyCollection) for c in ax.collections)
    assert any("median" in t.get_text() for t in ax.get_legend().get_texts())
    assert noise_floor(bare[0]) is None and noise_floor(full[0]) is None
    ideal = axes_titled(bare[1], r"$\|s - s_d\|$")
    assert not ideal.collections and ideal.get_legend() is None


def test_a_joint_moves_twist_is_marked_as_the_arms(full):
    """A joint-space phase in the summary: its span on the T_S plot is shaded and named as the arm's twist."""
    data, fig = full
    ax = axes_titled(fig, r"$T_S$ (solid: v, dashed: $\omega$)")
    spans = [p for p in ax.patches if "arm" in p.get_label()]
    assert len(spans) == 1
    x0, width = spans[0].get_x(), spans[0].get_width()
    assert np.isclose(x0, data.t[180]) and np.isclose(x0 + width, data.t[186])


def test_joint_velocities_are_named_with_their_units(full):
    """The cart on wheels: v (m/s), omega (rad/s), q1dot..q3dot (rad/s) in the legend; no "prismatic". A
    recording without names (an arm before them): q1dot.. in rad/s."""
    ax = axes_titled(full[1], "joint velocities")
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert names == ["v (m/s)", "omega (rad/s)", "q1dot (rad/s)", "q2dot (rad/s)", "q3dot (rad/s)"]
    assert "prismatic" not in ax.get_ylabel() and "m/s" in ax.get_ylabel() and "rad/s" in ax.get_ylabel()
    names, ylabel = qdot_labels(run_data(robot=True, qdot_names=None))
    assert names[0] == "q1dot (rad/s)" and len(names) == 5 and ylabel == "joint rate (rad/s)"


def overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_phase_names_do_not_overlap_and_legends_cover_no_data(full):
    """Three phases, the last two short: on every time plot the names' boxes are apart; no legend of a 2D plot
    overlaps its axes."""
    fig = full[1]
    r = fig.canvas.get_renderer()
    time_axes = [a for a in fig.axes if a.get_xlabel() == "t (s)"]
    assert len(time_axes) == 5
    for ax in time_axes:
        names = [t for t in ax.texts if t.get_text() in ("wall", "half_turn", "corner")]
        assert len(names) == 3
        for a, b in itertools.combinations([t.get_window_extent(r) for t in names], 2):
            assert not overlap(a, b), ax.get_title()
    for ax in [a for a in fig.axes if a.name != "3d" and a.get_legend() is not None]:
        assert not overlap(ax.get_legend().get_window_extent(r), ax.get_window_extent(r)), ax.get_title()


def test_the_figure_is_written_as_pdf(tmp_path):
    path = write_run_report(run_data(), tmp_path, fmt="pdf")
    assert path == tmp_path / "figure.pdf" and path.read_bytes().startswith(b"%PDF")
    assert not (tmp_path / "figure.png").exists()


@pytest.mark.slow
def test_run_and_sweep_take_the_figures_format(tmp_path):
    """run --report DIR --format svg writes figure.svg; sweep --format pdf writes domain.pdf."""
    rep = tmp_path / "rep"
    args = ["run", "cylinder", "--ideal", "--max-iter", "10", "--quiet", "--report", str(rep), "--format", "svg"]
    assert cli.main(args) == 0
    assert (rep / "figure.svg").read_bytes().startswith(b"<?xml") and not (rep / "figure.png").exists()
    out = tmp_path / "sweep"
    args = ["sweep", "rigid", "--samples", "azimuth_deg=-20:20", "--count", "4", "--quiet", "--out", str(out),
            "--workers", "1", "--format", "pdf"]  # fmt: skip
    assert cli.main(args) == 0
    assert (out / "domain.pdf").read_bytes().startswith(b"%PDF") and not (out / "domain.png").exists()


def test_progress_lines_show_count_rate_elapsed_and_eta_per_phase():
    """A phased run's display: a line per phase, named with its index among the phases, with its own count
    against its budget, a rate, the elapsed time and the time left; the ended phase shows what it ran."""
    from rich.console import Console

    from vservo_sim.app.progress import RunProgress

    prog = RunProgress("wc", 3, None, console=Console(file=io.StringIO(), force_terminal=True, width=200))
    prog.phase(0, "wall", 0, 137)
    for row in (0, 25, 50, 75):
        prog.tick(row, 1e-3)
    prog.phase(1, "half_turn", 90, 200)
    prog.tick(100, float("nan"))
    out = Console(file=io.StringIO(), width=200)
    out.print(prog.progress.get_renderable())
    prog.close()
    wall, turn = out.file.getvalue().strip().splitlines()
    assert "wc wall (1/3)" in wall and "90/90" in wall and "||s - s_d|| = 1.00e-03" in wall
    assert "wc half_turn (2/3)" in turn and "10/200" in turn and "joint move" in turn
    for line in (wall, turn):
        assert "it/s" in line and "ETA" in line and "0:00:0" in line


@pytest.mark.parametrize("argv", [
    ["sweep", "rigid", "--grid", "no_such_parameter=1:2:3"],
    ["sweep", "rigid", "--samples", "azimuth_deg=-20:20", "--count", "0"],
    ["run", "cylinder", "--ideal", "--max-iter", "0"],
    ["run", "no_such_scenario"],
])  # fmt: skip
def test_nothing_is_printed_before_an_argument_error(argv, tmp_path, capsys):
    """A refused command prints its one error line on stderr, and nothing else: no progress display."""
    assert cli.main([*argv, "--out", str(tmp_path / "o")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and err.startswith("vservo-sim")
