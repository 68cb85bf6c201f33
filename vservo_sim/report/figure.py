"""The report figure, in the layout of the paper's Figures 6 and 7 (matplotlib, Agg: no display needed).

Top: the camera (a pyramid) and the target in 3D at the start (left) and at the end (right), with the camera's
path, seen across it (the view is chosen from the path: :func:`view_angles`); the robot bold where the panel is,
faint at the recorded view steps between; the scene's floor and walls where it has them, and then a plan view
beside. Middle: the camera image at the start and at the end, with the current (green) and desired (red)
features (dashed). Bottom: ``s - s_d`` per component, ``||s - s_d||`` on a log scale (after convergence, for a
rendered run, its noise floor as a band with its median) and the six components of T_S (Eq. 3; a joint move's
span is shaded: the twist the arm produces there, not a servo command); for a robot, a further row with each
joint velocity, named with its unit, and cond(J). Series are told apart by line style as well as colour; phase
or task transitions are dotted vertical lines on every time plot, each phase named above its span; legends
sit below their plots.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec
from matplotlib.patches import Rectangle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from .data import ImageView, RunData

CURRENT, DESIRED, TARGET, PATH, CAMERA = "#1a9e3a", "#d62728", "#e08a00", "#1f77b4", "#333333"
ROBOT, BASE_PATH, ROOM, FLOOR = "#7f7f7f", "#c2409b", "#9a9aa8", "#d8d2c4"
TWIST_NAMES = ("$v_x$", "$v_y$", "$v_z$", r"$\omega_x$", r"$\omega_y$", r"$\omega_z$")
#: Line styles cycled with the colours: two series that overlap stay apart.
STYLES = ("-", "--", "-.", ":")
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
          "#17becf")  # fmt: skip
#: How many faint robot figures the 3D panels show between the start and the end.
GHOSTS = 6


def series_style(j: int) -> dict:
    """Colour and line style of series ``j`` of a panel: colours cycle every 10, styles every 4 (and shift by
    one each colour round), so that no two of a panel's first 40 series look alike."""
    return {"color": COLORS[j % len(COLORS)], "ls": STYLES[(j + j // len(COLORS)) % len(STYLES)]}


def view_angles(points: np.ndarray, max_elev: float = 60.0) -> tuple[float, float]:
    """``(elev, azim)`` (degrees) of a 3D view that shows ``points`` (a path, in order) at their widest: the
    view that maximises the spread of their projection and the distance between the first and the last, at an
    elevation between 10 degrees and ``max_elev`` (looking down)."""
    pts = np.asarray(points, dtype=float)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) < 2:
        return 30.0, -60.0
    pts = pts[np.unique(np.linspace(0, len(pts) - 1, min(len(pts), 400)).round().astype(int))]
    C = np.cov((pts - pts.mean(axis=0)).T)  # the path's spread, 3 x 3
    ends = pts[-1] - pts[0]
    grid = np.deg2rad(np.arange(10.0, max_elev + 1.0, 5.0)), np.deg2rad(np.arange(-180.0, 180.0, 5.0))
    elev, azim = np.meshgrid(*grid)
    e, a = elev.ravel(), azim.ravel()
    u = np.stack([-np.sin(a), np.cos(a), np.zeros_like(a)], axis=1)  # the page's axes, per view
    v = np.stack([-np.sin(e) * np.cos(a), -np.sin(e) * np.sin(a), np.cos(e)], axis=1)
    cuu, cvv, cuv = (np.einsum("ni,ij,nj->n", p, C, q) for p, q in ((u, u), (v, v), (u, v)))
    score = np.sqrt(np.maximum(cuu * cvv - cuv**2, 0.0)) + cuu + cvv + (u @ ends) ** 2 + (v @ ends) ** 2
    k = int(np.argmax(score))
    return float(np.rad2deg(e[k])), float(np.rad2deg(a[k]))


def _frustum(wMc: np.ndarray, K: np.ndarray, width: int, height: int, depth: float) -> list[np.ndarray]:
    """The camera pyramid in the world: four edges from the centre and the image rectangle at ``depth``."""
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    rays = (np.linalg.inv(K) @ corners.T).T * depth  # camera frame, z forward
    pts = (wMc[:3, :3] @ rays.T).T + wMc[:3, 3]
    c = wMc[:3, 3]
    return [np.array([c, q]) for q in pts] + [np.vstack([pts, pts[:1]])]


def _path(data: RunData) -> np.ndarray:
    return data.wMc[np.isfinite(data.wMc[:, 0, 3]), :3, 3]


def _scene_bounds(data: RunData) -> tuple[np.ndarray, float]:
    """Centre and span of what the 3D panels show: the camera path, the targets, the robot (not the room, which
    is cut to this)."""
    pts = [_path(data), data.target_points] + list(data.targets)
    pts += [p for p in (data.robot_start, data.robot_end, data.base_path) if p is not None]
    pts += [strip for _, strip in data.robot_poses]
    allp = np.vstack([p for p in pts if len(p)]) if any(len(p) for p in pts) else np.zeros((1, 3))
    lo, hi = allp.min(0), allp.max(0)
    return (lo + hi) / 2, max(float((hi - lo).max()), 1e-3)


def _box_faces(box: dict, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The faces (4 x 3 each) of a room box, cut to the axis-aligned region ``[lo, hi]`` (a box of the room is
    axis-aligned here; a rotated one is drawn whole); none when it lies outside."""
    c, h = np.asarray(box["centre"], float), np.asarray(box["half_sizes"], float)
    R = np.asarray(box["R"], float).reshape(3, 3)
    if np.allclose(np.abs(R), np.eye(3), atol=1e-9):
        a, b = np.maximum(c - h, lo), np.minimum(c + h, hi)
        if np.any(a > b):
            return []
        c, h, R = (a + b) / 2, (b - a) / 2, np.eye(3)
    faces = []
    for axis in range(3):
        if h[axis] == 0.0 and box.get("kind") == "plane" and axis != 2:
            continue
        i, j = [k for k in range(3) if k != axis]
        for sign in ((1.0,) if h[axis] == 0.0 else (-1.0, 1.0)):
            quad = []
            for di, dj in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                q = np.zeros(3)
                q[axis], q[i], q[j] = sign * h[axis], di * h[i], dj * h[j]
                quad.append(c + R @ q)
            faces.append(np.array(quad))
    return faces


def _room_region(data: RunData) -> tuple[np.ndarray, np.ndarray]:
    centre, span = _scene_bounds(data)
    half = 0.6 * span
    return centre - half, centre + half


def _draw_room(ax, data: RunData) -> None:
    lo, hi = _room_region(data)
    for box in data.room:
        faces = _box_faces(box, lo, hi)
        if not faces:
            continue
        floor = box.get("kind") == "plane"
        ax.add_collection3d(Poly3DCollection(
            faces, facecolors=FLOOR if floor else ROOM, edgecolors="#6f6f7a", linewidths=0.3,
            alpha=0.25 if floor else 0.18,
        ))  # fmt: skip


def _ghosts(data: RunData) -> list[np.ndarray]:
    """The robot at up to :data:`GHOSTS` recorded view steps spread between the start and the end."""
    poses = data.robot_poses[1:-1]
    if not poses:
        return []
    idx = np.unique(np.linspace(0, len(poses) - 1, min(GHOSTS, len(poses))).round().astype(int))
    return [poses[i][1] for i in idx]


def _scene(ax, data: RunData, k: int, title: str, robot: np.ndarray | None, view: tuple[float, float]) -> None:
    """The targets, the room, the whole camera path (and the robot base's), the camera at row ``k``, the robot
    there (bold) and at the view steps between (faint)."""
    centre, span = _scene_bounds(data)
    _draw_room(ax, data)
    for s in data.targets:
        ax.plot(s[:, 0], s[:, 1], s[:, 2], color=TARGET, lw=1.4)
    if len(data.target_points):
        p = data.target_points
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], color=TARGET, s=14, depthshade=False)
    path = _path(data)
    if len(path):
        ax.plot(path[:, 0], path[:, 1], path[:, 2], color=PATH, lw=1.2, label="camera path")
        ax.scatter(*path[0], color=PATH, marker="o", s=16, depthshade=False)
        ax.scatter(*path[-1], color=PATH, marker="s", s=16, depthshade=False)
    if data.base_path is not None and len(data.base_path) > 1:
        b = data.base_path
        ax.plot(b[:, 0], b[:, 1], b[:, 2], color=BASE_PATH, lw=1.0, ls="--", label="base path")
    for g in _ghosts(data):
        ax.plot(g[:, 0], g[:, 1], g[:, 2], color=ROBOT, lw=1.2, alpha=0.55)
    if robot is not None and len(robot):
        ax.plot(robot[:, 0], robot[:, 1], robot[:, 2], color=ROBOT, lw=2.2, label="robot")
        ax.scatter(robot[:, 0], robot[:, 1], robot[:, 2], color=ROBOT, s=10, depthshade=False)
    if 0 <= k < len(data.wMc) and np.isfinite(data.wMc[k]).all():  # a run without a period has no camera
        for e in _frustum(data.wMc[k], data.K, data.width, data.height, 0.15 * span):
            ax.plot(e[:, 0], e[:, 1], e[:, 2], color=CAMERA, lw=1.0)
    half = 0.6 * span
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.1)
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_xlabel("x (m)", labelpad=-4)
    ax.set_ylabel("y (m)", labelpad=-4)
    ax.set_zlabel("z (m)", labelpad=-4)
    ax.tick_params(labelsize=7, pad=-1)
    ax.set_title(title, fontsize=10)


def has_floor(data: RunData) -> bool:
    """Whether the scene has a floor and walls to draw a plan view of (the cart's room)."""
    return any(b.get("kind") == "box" for b in data.room) and any(b.get("kind") == "plane" for b in data.room)


def _plan(ax, data: RunData) -> None:
    """The plan view (x-y, seen from above): the walls' footprints, the targets, the camera's and the base's
    paths from start (circle) to end (square), and the robot at the start, the view steps between and the end."""
    lo, hi = _room_region(data)
    for box in data.room:
        if box.get("kind") != "box":
            continue
        for face in _box_faces(box, lo, hi):
            if np.ptp(face[:, 2]) > 0:  # the top face is the footprint
                continue
            x0, y0 = face[:, 0].min(), face[:, 1].min()
            ax.add_patch(Rectangle((x0, y0), np.ptp(face[:, 0]), np.ptp(face[:, 1]), facecolor=ROOM,
                                   edgecolor="#6f6f7a", lw=0.5, alpha=0.6))  # fmt: skip
            break
    for s in data.targets:
        ax.plot(s[:, 0], s[:, 1], color=TARGET, lw=1.4)
    for g in _ghosts(data):
        ax.plot(g[:, 0], g[:, 1], color=ROBOT, lw=1.2, alpha=0.55)
    for robot, name in ((data.robot_start, "robot, start"), (data.robot_end, "robot, end")):
        if robot is not None and len(robot):
            ax.plot(robot[:, 0], robot[:, 1], color=ROBOT, lw=2.0, ls="-" if name.endswith("start") else "--",
                    label=name, marker="o", ms=2.5)  # fmt: skip
    if data.base_path is not None and len(data.base_path) > 1:
        b = data.base_path
        ax.plot(b[:, 0], b[:, 1], color=BASE_PATH, lw=1.2, ls="--", label="base path")
    path = _path(data)
    if len(path):
        ax.plot(path[:, 0], path[:, 1], color=PATH, lw=1.2, label="camera path")
        ax.plot(*path[0, :2], "o", color=PATH, ms=4)
        ax.plot(*path[-1, :2], "s", color=PATH, ms=4)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("plan view (from above; start o, end s)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)
    _legend_below(ax, ncol=2)


def _legend_below(ax, ncol: int = 1, fontsize: float = 7) -> None:
    """The axes' legend under it, outside the data."""
    handles, names = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=fontsize, ncol=ncol, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False,
                  handlelength=2.6, columnspacing=1.2)  # fmt: skip


def _image(ax, data: RunData, view: ImageView | None, title: str) -> None:
    """The camera image (or a blank image plane) with the current and desired features."""
    if view is not None and view.image is not None:
        ax.imshow(view.image, extent=(-0.5, data.width - 0.5, data.height - 0.5, -0.5), interpolation="nearest")
    else:
        ax.set_facecolor("#f4f4f4")
    if view is not None:
        drawings = ((view.current, CURRENT, "current", "-", "o"), (view.desired, DESIRED, "desired", "--", "x"))
        for (strips, pts), color, name, ls, marker in drawings:  # desired dashed on top: both seen at the goal
            for k, st in enumerate(strips):
                ax.plot(st[:, 0], st[:, 1], color=color, lw=1.4, ls=ls, label=name if k == 0 else None)
            if len(pts):
                ax.scatter(pts[:, 0], pts[:, 1], s=30, color=color, marker=marker, label=None if strips else name,
                           zorder=3)  # fmt: skip
    ax.set_xlim(-0.5, data.width - 0.5)
    ax.set_ylim(data.height - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)", labelpad=1)
    ax.set_ylabel("v (px)")
    it = "" if view is None else f" (iteration {view.iteration})"
    ax.set_title(title + it, fontsize=10)
    ax.tick_params(labelsize=7)
    handles, _ = ax.get_legend_handles_labels()
    if handles:  # beside the image, over none of it
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def _spans(data: RunData) -> list[tuple[float, float, str]]:
    """``(start, end, name)`` time span of each phase or task (the last ends at the run's end)."""
    end = float(data.t[-1]) if len(data.t) else 0.0
    times = [(data.time_of(it), name) for it, name in data.transitions]
    return [(t0, times[k + 1][0] if k + 1 < len(times) else end, name) for k, (t0, name) in enumerate(times)]


def _transitions(ax, data: RunData, *, label: bool) -> None:
    """The dotted line at each transition; each phase's name above the middle of its span (outside the data),
    on a second row when it would run into the previous one's."""
    spans = _spans(data)
    for t0, _, _ in spans:
        ax.axvline(t0, color="0.4", ls=":", lw=1.0)
    if not label or not spans:
        return
    lo, hi = ax.get_xlim()
    width_pt = ax.get_window_extent().width * 72.0 / ax.figure.dpi if ax.figure.dpi else 300.0
    last_right, row = -np.inf, 0
    for t0, t1, name in spans:
        mid = 0.5 * (max(t0, lo) + min(t1, hi))
        x = (mid - lo) / (hi - lo) if hi > lo else 0.5
        half = 0.5 * len(name) * 4.2 / max(width_pt, 1.0)  # about 4.2 pt per character at 7 pt
        row = 1 - row if x - half < last_right else 0
        last_right = x + half
        ax.annotate(name, (x, 1.0), xycoords="axes fraction", xytext=(0, 2 + 8 * row), textcoords="offset points",
                    ha="center", va="bottom", fontsize=7, color="0.3")  # fmt: skip


def _series(ax, data: RunData, values: np.ndarray, names, ylabel: str, title: str, *, styles=None) -> None:
    for j in range(values.shape[1]):
        kw = styles[j] if styles else series_style(j)
        ax.plot(data.t, values[:, j], lw=1.1, label=names[j] if j < len(names) else None, **kw)
    _time_axes(ax, data, ylabel, title)
    if 1 < values.shape[1] <= 12:
        longest = max((len(str(n)) for n in names), default=0)
        _legend_below(ax, ncol=min(values.shape[1], 2 if longest > 12 or styles else 3))


def _time_axes(ax, data: RunData, ylabel: str, title: str) -> None:
    ax.set_xlabel("t (s)", labelpad=1)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10, pad=20 if data.transitions else 6)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)
    if len(data.t):
        ax.set_xlim(float(data.t[0]), float(data.t[-1]) if data.t[-1] > data.t[0] else float(data.t[0]) + 1.0)
    _transitions(ax, data, label=True)


def noise_floor(data: RunData) -> tuple[int, float, float, float] | None:
    """For a rendered run whose error decayed to a floor: ``(row, median, p10, p90)`` of ``||s - s_d||`` from
    the row where it reached the floor on (the error the image noise leaves), or None (an ideal run, a run
    without a floor, too few rows).

    The floor is the median ``m`` of the run's second half; it is reached at the first row within ``3 m``
    (after a convergence, at the latest at ``converged_at``), and only a run that started above ``10 m`` has one.
    """
    rendered = data.start is not None and data.start.image is not None
    en = data.error_norm
    ok = np.isfinite(en) & (en > 0)
    if not rendered or data.transitions[1:] or ok.sum() < 40:
        return None
    half = en[len(en) // 2 :]
    m = float(np.median(half[np.isfinite(half) & (half > 0)]))
    first = en[ok][0]
    if not first > 10.0 * m:
        return None
    row = int(np.flatnonzero(ok & (en <= 3.0 * m))[0])
    at = (data.summary or {}).get("converged_at")
    if at is not None:
        row = min(row, int(np.searchsorted(data.iterations, int(at))))
    tail = en[row:][ok[row:]]
    if tail.size < 20:
        return None
    p10, med, p90 = np.percentile(tail, [10, 50, 90])
    return row, float(med), float(p10), float(p90)


def _error_norm(ax, data: RunData) -> None:
    """``||s - s_d||`` on a log scale; after a rendered run's convergence its noise floor: the 10-90 %
    band of each stretch of the run, and their median, instead of every noisy value."""
    en = np.where(data.error_norm > 0, data.error_norm, np.nan)
    floor = noise_floor(data)
    if floor is None:
        ax.semilogy(data.t, en, color="k", lw=1.2)
    else:
        row, med, p10, p90 = floor
        ax.semilogy(data.t[: row + 1], en[: row + 1], color="k", lw=1.2, label="until the floor")
        t, e = data.t[row:], en[row:]
        bins = np.array_split(np.arange(len(t)), max(1, min(60, len(t) // 20)))
        tb = np.array([t[b].mean() for b in bins])
        q = np.array([np.nanpercentile(e[b], [10, 50, 90]) for b in bins])
        ax.fill_between(tb, q[:, 0], q[:, 2], color="0.55", alpha=0.45, lw=0, label="noise floor: 10-90 %")
        ax.semilogy(tb, q[:, 1], color="k", lw=1.0, ls="--", label=f"its median ({med:.1e} overall)")
        _legend_below(ax, ncol=2)
    _time_axes(ax, data, r"$\|s - s_d\|$ (normalized)", r"$\|s - s_d\|$")
    ax.grid(alpha=0.3, which="both")


def _twist(ax, data: RunData) -> None:
    """T_S (Eq. 3): v solid, omega dashed; a joint move's span shaded: there the row is the twist the arm's
    motion gives the camera, not a command of the servo."""
    styles = [{"ls": "-", "color": COLORS[j]} for j in range(3)] + [{"ls": "--", "color": COLORS[j]} for j in range(3)]
    for k, (a, b) in enumerate(data.joint_moves()):
        ax.axvspan(data.time_of(a), data.time_of(b), color="#f2e3b3", alpha=0.7, lw=0,
                   label="joint move: the twist the arm produces" if k == 0 else None)  # fmt: skip
    _series(ax, data, data.T_S, TWIST_NAMES, r"v (m/s), $\omega$ (rad/s)", r"$T_S$ (solid: v, dashed: $\omega$)",
            styles=styles)  # fmt: skip


def qdot_labels(data: RunData) -> tuple[list[str], str]:
    """The joint velocity series' names (each with its unit) and the axis label: the recorded names, else
    ``q1dot``, ... of an arm of revolute joints."""
    n = 0 if data.qdot is None else data.qdot.shape[1]
    if data.qdot_names is not None and len(data.qdot_names) == n:
        units = {name.rsplit("(", 1)[-1].rstrip(")") for name in data.qdot_names if "(" in name}
        return list(data.qdot_names), "rate (" + ", ".join(sorted(units)) + ")" if units else "rate"
    return [f"q{j + 1}dot (rad/s)" for j in range(n)], "joint rate (rad/s)"


def draw_figure(data: RunData) -> Figure:
    """The report figure of ``data`` (a matplotlib Figure on the Agg canvas; no global pyplot state)."""
    robot = data.qdot is not None or data.cond_J is not None
    rows = [3.6, 3.0, 2.9] + ([2.6] if robot else [])
    fig = Figure(figsize=(12, sum(rows) + 0.6), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    gs = GridSpec(len(rows), 6, figure=fig, height_ratios=rows)
    status = (data.summary or {}).get("status")
    fig.suptitle(f"{data.name}" + (f" ({status})" if status else ""), fontsize=13)
    n = len(data.t)
    plan = has_floor(data)
    view = view_angles(_path(data), 35.0 if plan else 60.0)  # with a plan view beside, a side view
    cols = ((0, 2), (2, 4)) if plan else ((0, 3), (3, 6))
    _scene(fig.add_subplot(gs[0, cols[0][0]:cols[0][1]], projection="3d"), data, 0, "start", data.robot_start, view)
    _scene(fig.add_subplot(gs[0, cols[1][0]:cols[1][1]], projection="3d"), data, n - 1, "end", data.robot_end, view)
    if plan:
        _plan(fig.add_subplot(gs[0, 4:6]), data)
    _image(fig.add_subplot(gs[1, 0:3]), data, data.start, "image at the start")
    _image(fig.add_subplot(gs[1, 3:6]), data, data.end, "image at the end")
    _series(fig.add_subplot(gs[2, 0:2]), data, data.error, data.labels,
            "$s_i - s_{d,i}$ (normalized; angles rad)", "$s - s_d$")  # fmt: skip
    _error_norm(fig.add_subplot(gs[2, 2:4]), data)
    _twist(fig.add_subplot(gs[2, 4:6]), data)
    if robot:
        if data.qdot is not None:
            names, ylabel = qdot_labels(data)
            _series(fig.add_subplot(gs[3, 0:3]), data, data.qdot, names, ylabel, "joint velocities")
        if data.cond_J is not None:
            _series(fig.add_subplot(gs[3, 3:6]), data, data.cond_J[:, None], ["cond(J)"], "cond(J) (-)",
                    "condition number of the robot Jacobian")  # fmt: skip
    return fig


def save_figure(data: RunData, path, fmt: str = "png") -> None:
    """Draw ``data`` and write it at ``path`` as ``fmt``: ``png``, or ``pdf`` / ``svg`` (vector, for papers)."""
    fig = draw_figure(data)
    fig.savefig(path, format=fmt)
