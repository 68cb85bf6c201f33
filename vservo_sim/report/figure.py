"""The report figure, in the layout of the paper's Figures 6 and 7 (matplotlib, Agg: no display needed).

Top: the camera (a pyramid) and the target in 3D at the start (left) and at the end (right), with the camera's
path. Middle: the camera image at the start and at the end, with the current (green) and desired (red)
features (dashed). Bottom: ``s - s_d`` per component, ``||s - s_d||`` on a log scale and the six components of T_S
(Eq. 3); for a robot, a further row with the joint velocities and cond(J). Phase or task transitions are
dotted vertical lines on every time plot.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec

from .data import ImageView, RunData

CURRENT, DESIRED, TARGET, PATH, CAMERA = "#1a9e3a", "#d62728", "#e08a00", "#1f77b4", "#333333"
ROBOT, BASE_PATH = "#7f7f7f", "#c2409b"
TWIST_NAMES = ("$v_x$", "$v_y$", "$v_z$", r"$\omega_x$", r"$\omega_y$", r"$\omega_z$")


def _frustum(wMc: np.ndarray, K: np.ndarray, width: int, height: int, depth: float) -> list[np.ndarray]:
    """The camera pyramid in the world: four edges from the centre and the image rectangle at ``depth``."""
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    rays = (np.linalg.inv(K) @ corners.T).T * depth  # camera frame, z forward
    pts = (wMc[:3, :3] @ rays.T).T + wMc[:3, 3]
    c = wMc[:3, 3]
    return [np.array([c, q]) for q in pts] + [np.vstack([pts, pts[:1]])]


def _scene_bounds(data: RunData) -> tuple[np.ndarray, float]:
    pts = [data.wMc[np.isfinite(data.wMc[:, 0, 3]), :3, 3], data.target_points] + list(data.targets)
    pts += [p for p in (data.robot_start, data.robot_end, data.base_path) if p is not None]
    allp = np.vstack([p for p in pts if len(p)]) if any(len(p) for p in pts) else np.zeros((1, 3))
    lo, hi = allp.min(0), allp.max(0)
    return (lo + hi) / 2, max(float((hi - lo).max()), 1e-3)


def _scene(ax, data: RunData, k: int, title: str, robot: np.ndarray | None = None) -> None:
    """The targets, the whole camera path (and the robot base's), the camera at row ``k``, and ``robot``: the
    stick figure through the link origins there."""
    centre, span = _scene_bounds(data)
    for s in data.targets:
        ax.plot(s[:, 0], s[:, 1], s[:, 2], color=TARGET, lw=1.2)
    if len(data.target_points):
        p = data.target_points
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], color=TARGET, s=14, depthshade=False)
    path = data.wMc[np.isfinite(data.wMc[:, 0, 3]), :3, 3]
    if len(path):
        ax.plot(path[:, 0], path[:, 1], path[:, 2], color=PATH, lw=1.0, label="camera path")
    if data.base_path is not None and len(data.base_path) > 1:
        b = data.base_path
        ax.plot(b[:, 0], b[:, 1], b[:, 2], color=BASE_PATH, lw=1.0, label="base path")
    if robot is not None and len(robot):
        ax.plot(robot[:, 0], robot[:, 1], robot[:, 2], color=ROBOT, lw=2.0, label="robot")
        ax.scatter(robot[:, 0], robot[:, 1], robot[:, 2], color=ROBOT, s=10, depthshade=False)
    if 0 <= k < len(data.wMc) and np.isfinite(data.wMc[k]).all():  # a run without a period has no camera
        for e in _frustum(data.wMc[k], data.K, data.width, data.height, 0.18 * span):
            ax.plot(e[:, 0], e[:, 1], e[:, 2], color=CAMERA, lw=1.0)
    half = 0.6 * span
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.15)
    ax.set_xlabel("x (m)", labelpad=-4)
    ax.set_ylabel("y (m)", labelpad=-4)
    ax.set_zlabel("z (m)", labelpad=-4)
    ax.tick_params(labelsize=7, pad=-1)
    ax.set_title(title, fontsize=10)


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
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    it = "" if view is None else f" (iteration {view.iteration})"
    ax.set_title(title + it, fontsize=10)
    ax.tick_params(labelsize=7)
    handles, names = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=7, loc="upper right", framealpha=0.7)


def _transitions(ax, data: RunData, *, label: bool) -> None:
    for it, name in data.transitions:
        x = data.time_of(it)
        ax.axvline(x, color="0.4", ls=":", lw=1.0)
        if label:
            ax.annotate(name, (x, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -10),
                        textcoords="offset points", fontsize=7, color="0.3")  # fmt: skip


def _series(ax, data: RunData, values: np.ndarray, names, ylabel: str, title: str, *, styles=None) -> None:
    for j in range(values.shape[1]):
        kw = styles[j] if styles else {}
        ax.plot(data.t, values[:, j], lw=1.0, label=names[j] if j < len(names) else None, **kw)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)
    if 1 < values.shape[1] <= 12:
        ax.legend(fontsize=6, ncol=2 if values.shape[1] > 4 else 1, loc="best", framealpha=0.7)
    _transitions(ax, data, label=True)


def draw_figure(data: RunData) -> Figure:
    """The report figure of ``data`` (a matplotlib Figure on the Agg canvas; no global pyplot state)."""
    robot = data.qdot is not None or data.cond_J is not None
    rows = [3.4, 3.0, 2.4] + ([2.2] if robot else [])
    fig = Figure(figsize=(12, sum(rows) + 0.6), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    gs = GridSpec(len(rows), 6, figure=fig, height_ratios=rows)
    status = (data.summary or {}).get("status")
    fig.suptitle(f"{data.name}" + (f" ({status})" if status else ""), fontsize=13)
    n = len(data.t)
    _scene(fig.add_subplot(gs[0, 0:3], projection="3d"), data, 0, "start", data.robot_start)
    _scene(fig.add_subplot(gs[0, 3:6], projection="3d"), data, n - 1, "end", data.robot_end)
    _image(fig.add_subplot(gs[1, 0:3]), data, data.start, "image at the start")
    _image(fig.add_subplot(gs[1, 3:6]), data, data.end, "image at the end")
    _series(fig.add_subplot(gs[2, 0:2]), data, data.error, data.labels,
            "$s_i - s_{d,i}$ (normalized; angles rad)", "$s - s_d$")  # fmt: skip
    ax = fig.add_subplot(gs[2, 2:4])
    en = np.where(data.error_norm > 0, data.error_norm, np.nan)
    ax.semilogy(data.t, en, color="k", lw=1.2)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\|s - s_d\|$ (normalized)")
    ax.set_title(r"$\|s - s_d\|$", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.tick_params(labelsize=7)
    _transitions(ax, data, label=True)
    styles = [{"ls": "-"}] * 3 + [{"ls": "--"}] * 3
    _series(fig.add_subplot(gs[2, 4:6]), data, data.T_S, TWIST_NAMES, "v (m/s), $\\omega$ (rad/s)",
            "$T_S$ (solid: v, dashed: $\\omega$)", styles=styles)  # fmt: skip
    if robot:
        if data.qdot is not None:
            names = [f"$\\dot q_{j + 1}$" for j in range(data.qdot.shape[1])]
            _series(fig.add_subplot(gs[3, 0:3]), data, data.qdot, names, "$\\dot q$ (rad/s; m/s if prismatic)",
                    "joint velocities")  # fmt: skip
        if data.cond_J is not None:
            _series(fig.add_subplot(gs[3, 3:6]), data, data.cond_J[:, None], ["cond(J)"], "cond(J) (-)",
                    "condition number of the robot Jacobian")  # fmt: skip
    return fig


def save_figure(data: RunData, path, fmt: str = "png") -> None:
    """Draw ``data`` and write it at ``path`` as ``fmt``: ``png``, or ``pdf`` / ``svg`` (vector, for papers)."""
    fig = draw_figure(data)
    fig.savefig(path, format=fmt)
