"""Study: image-based (desired, current, mean L), position-based and 2½-D servoing side by side, on the same four
points, the same desired pose and the same start poses, rotated about the optical axis up to pi.

Run: ``make studies`` or ``.venv/bin/python studies/schemes.py [--out docs/studies]``. Batched ideal runs
(:func:`vservo_sim.sim.batch.run_batch`) of ``rigid`` (IBVS), ``pbvs`` and ``twohalf_d`` with a 640 x 480 camera
whose field of view is checked (a point leaving the image ends the run as ``lost``); a few CPU-seconds.
Writes docs/studies/schemes.md (the tables), schemes.json, schemes.png (the camera paths from one start) and
schemes_ur5.png (the three schemes on the rendered UR5, about half a CPU-minute).

Whether a run reached the desired pose is judged on the ground truth, here, by :func:`pose_error` of the final
``cMo`` against the desired one (until the summaries carry their own ground-truth verdict).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vservo_sim.geometry import pose
from vservo_sim.linkage.pose_error import PoseTolerance, pose_verdicts
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import run_batch

CAMERA = {"camera.width": 640, "camera.height": 480, "camera.fovy_deg": 60.0, "camera.check_fov": True}
SCHEMES = (  # (label, scenario, interaction)
    ("IBVS, desired L", "rigid", "desired"),
    ("IBVS, current L", "rigid", "current"),
    ("IBVS, mean L", "rigid", "mean"),
    ("PBVS (c*tc, theta u)", "pbvs", "current"),
    ("2½-D", "twohalf_d", "current"),
)
ROLLS_DEG = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 170.0, 180.0)
#: Start offsets combined with each roll: (t, thetau_deg of the remaining tilt).
OFFSETS = (
    ((0.0, 0.0, 1.0), (0.0, 0.0)),
    ((0.1, -0.05, 1.3), (8.0, -6.0)),
    ((-0.12, 0.08, 0.8), (-10.0, 12.0)),
    ((0.3, 0.2, 1.0), (0.0, 0.0)),
    ((0.0, 0.0, 1.2), (0.0, 60.0)),
    ((0.0, 0.0, 1.2), (0.0, 75.0)),
)
#: Reached the desired pose: within 1 mm and 0.1 degree outside ker L(s_d) (the runs' pose verdict, ground truth;
#: the four points are a rigid linkage, so that is the whole pose error).
TOL_M, TOL_DEG = 1e-3, 0.1
TOLERANCE = PoseTolerance(translation_m=TOL_M, rotation_deg=TOL_DEG)
MAX_ITERATIONS = 1500
FIGURE_START = (1, 150.0)  # (offset, roll) whose camera paths the figure draws


def at_desired_pose(cMos: np.ndarray, sc) -> np.ndarray:
    """Whether each pose of ``cMos`` (N x 4 x 4) is the desired one: the pose verdict of a run that ended there
    (:func:`vservo_sim.linkage.pose_error.pose_verdicts`, the one home of the verdict)."""
    verdicts = pose_verdicts(cMos, sc.desired_cMo, sc.L_desired(), TOLERANCE)
    return np.array([bool(v["reached_desired_pose"]) for v in verdicts])


def pose_error(cMo: np.ndarray, sc) -> tuple[float, float]:
    """Ground truth: the camera's distance to its desired position (m) and the angle between them (degrees), the
    verdict's total error."""
    e = pose_verdicts(cMo, sc.desired_cMo, sc.L_desired(), TOLERANCE)[0]["pose_error"]
    return e["translation_m"], e["rotation_deg"]


def _starts() -> tuple[np.ndarray, list[tuple[int, float]]]:
    starts, keys = [], []
    for k, (t, (a, b)) in enumerate(OFFSETS):
        for roll in ROLLS_DEG:
            # the roll about the optical axis after the tilt: cMo = Rz(roll) * tilt
            tilt = pose(t, (a, b, 0.0), degrees=True)
            rz = pose((0.0, 0.0, 0.0), (0.0, 0.0, roll), degrees=True)
            M = rz @ tilt
            starts.append(M)
            keys.append((k, roll))
    return np.array(starts), keys


def _path_ratio(P: np.ndarray) -> float:
    """Length of the polyline ``P`` (T x d) over the straight line from its first to its last point."""
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    chord = float(np.linalg.norm(P[-1] - P[0]))
    return length / chord if chord > 1e-9 else float("nan")


def _camera_centres(cMos: np.ndarray) -> np.ndarray:
    """The optical centre in the object frame, ``oTc = -cRo^T ctO``, for T poses (T x 3)."""
    return -np.einsum("tji,tj->ti", cMos[:, :3, :3], cMos[:, :3, 3])


def _image_points(cMos: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """The four points' images (T x n x 2) along the poses."""
    c = np.einsum("tij,nj->tni", cMos[:, :3, :3], xyz) + cMos[:, None, :3, 3]
    return c[..., :2] / c[..., 2:3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/studies")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    starts, keys = _starts()
    xyz = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
    rows, numbers, paths = [], {"starts": len(keys), "rolls_deg": ROLLS_DEG, "tolerance": [TOL_M, TOL_DEG]}, {}
    fig_i = keys.index(FIGURE_START)
    for label, name, mode in SCHEMES:
        sc = load_scenario(name, CAMERA)
        res = run_batch(sc, start_cMo=starts, interaction=mode, task=make_task(sc), max_iterations=MAX_ITERATIONS,
                        trace=True)
        reached, lost, cam, img, times, max_dist, reached_pi = [], [], [], [], [], [], []
        for i in range(len(keys)):
            cMos = np.concatenate([res.traces[i]["cMo"], res.final_cMo[i][None]])
            at_desired = at_desired_pose(cMos, sc)
            ok = bool(at_desired[-1])
            reached.append(ok)
            lost.append(res.status[i] == "lost")
            max_dist.append(float(res.max_distance[i]))
            if keys[i][1] == 180.0:
                reached_pi.append(ok)
            if ok:
                cam.append(_path_ratio(_camera_centres(cMos)))
                ip = _image_points(cMos, xyz)
                img.append(float(np.mean([_path_ratio(ip[:, j]) for j in range(len(xyz))])))
                near = np.flatnonzero(at_desired)
                times.append(float(near[0] * sc.dt))
            if i == fig_i:
                paths[label] = _camera_centres(cMos).tolist()
        med = lambda v: float(np.nanmedian(v)) if v else float("nan")  # noqa: E731
        entry = {
            "reached_desired_pose": float(np.mean(reached)),
            "reached_at_pi": float(np.mean(reached_pi)),
            "lost_features": float(np.mean(lost)),
            "camera_path_over_straight_median": med(cam),
            "image_path_over_straight_median": med(img),
            "convergence_time_s_median": med(times),
            "max_distance_m_max": float(np.max(max_dist)),
            "status": {s: res.status.count(s) for s in sorted(set(res.status))},
        }
        numbers[label] = entry
        rows.append((label, entry))
    (out / "schemes.json").write_text(json.dumps(numbers, indent=2) + "\n")
    _figure(paths, out / "schemes.png", keys[fig_i])
    rendered = _rendered()
    numbers["rendered_ur5"] = {k: v for k, v in rendered.items() if k != "paths"}
    (out / "schemes.json").write_text(json.dumps(numbers, indent=2) + "\n")
    _figure_rendered(rendered["paths"], out / "schemes_ur5.png")
    _markdown(rows, out / "schemes.md", len(keys), rendered)


#: The rendered runs: the UR5 above the four dots of ur5_points, from rigid's start turned to a roll of 90 degrees,
#: 320 x 240 images.
RENDERED = (("IBVS, current L", "rigid"), ("PBVS (c*tc, theta u)", "pbvs_ur5"), ("2½-D", "twohalf_d_ur5"))
#: ``arm.cond_stop`` lifted from its 1e3: IBVS's retreat under the roll takes the UR5 past cond(J) = 3.8e3 on the
#: way (its default stops the run there, status singular); the study compares the schemes, not the arm.
RENDERED_OVERRIDES = {"robot": "ur5", "arm.scene": "ur5_points", "task.interaction": "current", "arm.cond_stop": 1e5,
                      "camera.width": 320, "camera.height": 240, "task.stop.max_iterations": 150,
                      "start.cMo": {"t": [0.05, -0.04, 1.3], "thetau_deg": [8.0, -6.0, 90.0]}}


def _rendered() -> dict:
    """The three schemes on the rendered UR5 (features from the image, the pose estimated from the tracked dots):
    each run's status, final pose error (ground truth) and camera path."""
    from vservo_sim.loop.runner import run

    out: dict = {"paths": {}}
    for label, name in RENDERED:
        sc = load_scenario(name, RENDERED_OVERRIDES)
        res = run(sc)
        dist, angle = pose_error(res.cMo[-1], sc)
        out[label] = {"status": res.status, "periods": int(len(res.cMo)), "final_error_mm": 1e3 * dist,
                      "final_error_deg": angle, "camera_path_over_straight": _path_ratio(_camera_centres(res.cMo))}
        out["paths"][label] = _camera_centres(res.cMo).tolist()
    return out


def _figure_rendered(paths: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 5), dpi=110)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    for label, P in paths.items():
        P = np.array(P)
        ax.plot(P[:, 0], P[:, 1], P[:, 2], label=label)
    P = np.array(next(iter(paths.values())))
    ax.scatter(*P[0], color="k", marker="o")
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    ax.set_title("rendered UR5, ur5_points: camera centre in the object frame")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def _figure(paths: dict, path: Path, key) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 4.6), dpi=110)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    for label, P in paths.items():
        P = np.array(P)
        ax3.plot(P[:, 0], P[:, 1], P[:, 2], label=label)
        ax2.plot(P[:, 0], P[:, 2], label=label)
    for ax in (ax3, ax2):
        P = np.array(next(iter(paths.values())))
        ax.scatter(*(P[0, [0, 1, 2]] if ax is ax3 else P[0, [0, 2]]), color="k", marker="o")
    ax3.set_xlabel("x (m)"), ax3.set_ylabel("y (m)"), ax3.set_zlabel("z (m)")
    ax3.set_title("camera centre in the object frame")
    ax2.set_xlabel("x (m)"), ax2.set_ylabel("z (m), toward the target")
    ax2.set_title(f"side view (start: offset {key[0]}, roll {key[1]:.0f} deg)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def _markdown(rows, path: Path, n: int, rendered: dict) -> None:
    head = (
        "# Study: IBVS, PBVS and 2½-D servoing side by side\n\n"
        "Generated by `studies/schemes.py` (`make studies`); do not edit. The same four points (`rigid`), the same "
        f"desired pose (1 m in front), the same {n} start poses: rolls about the optical axis of "
        f"{', '.join(f'{r:g}' for r in ROLLS_DEG)} degrees, each after six offsets (none; 0.1 m aside, 1.3 m away and "
        "tilted 10 degrees; 0.8 m away, tilted the other way; the target off-centre, 0.36 m aside; the target "
        "centred 1.2 m away, seen 60 and 75 degrees off its normal). "
        "Batched ideal runs, 640 x 480 camera, 60 degree field "
        "of view, a point leaving the image ends the run (`lost`); no velocity limits; at most "
        f"{MAX_ITERATIONS} periods of 0.04 s. PBVS: `scenarios/pbvs.toml` (c*tc, theta u of c*Rc); 2½-D: "
        "`scenarios/twohalf_d.toml` (point 0, log Z/Z*, theta u).\n\n"
        f"*Reached*: the final pose within {TOL_M * 1e3:g} mm and {TOL_DEG:g} degree of the desired pose, on the "
        "ground truth (`pose_error` in the study). *Camera path*, *image path*: length over the straight line "
        "(1 = straight), median over the runs that reached the pose; the image path is the mean over the four "
        "points. *Time*: first period within the tolerance, median over those runs.\n\n"
        "| scheme | reached | reached at roll pi | lost features | camera path / straight | "
        "image path / straight | time (s) | largest camera-target distance (m) |\n|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {label} | {e['reached_desired_pose']:.0%} | {e['reached_at_pi']:.0%} | {e['lost_features']:.0%} | "
        f"{e['camera_path_over_straight_median']:.3f} | {e['image_path_over_straight_median']:.3f} | "
        f"{e['convergence_time_s_median']:.2f} | {e['max_distance_m_max']:.2f} |"
        for label, e in rows
    ]
    tail = (
        "\n\n![camera paths of the schemes from one start](schemes.png)\n\n"
        "The known trade-offs, as measured: PBVS with c*tc moves the camera on a straight line (ratio 1) but its "
        "image points curve and may leave the image; IBVS with the current L moves the points on nearly straight "
        "image lines but the camera retreats under large rolls (and at a roll of pi it cannot turn: the points pass "
        "through the optical axis); 2½-D keeps the reference point on a straight image line and turns the camera "
        "apart from its translation. Status counts per scheme are in schemes.json.\n"
    )
    rend = (
        "\n## On the rendered UR5\n\nThe four dots of `models/scenes/ur5_points.xml` from `rigid`'s start with a "
        "roll of 90 degrees, 320 x 240 images, 150 periods: IBVS with the current L (`rigid` on the UR5), "
        "`scenarios/pbvs_ur5.toml` and "
        "`scenarios/twohalf_d_ur5.toml` (the pose estimated from the tracked dots). Final pose error on the ground "
        "truth. The arm's singular stop (`arm.cond_stop`, default 1e3) is lifted to 1e5 here: IBVS's retreat "
        "takes the UR5 past cond(J) = 3.8e3 on the way, where the default stops it (status `singular`, 0.43 m "
        "from the desired pose).\n\n"
        "| scheme | status | final error (mm) | final error (deg) | camera path / straight |\n"
        "|---|---|---|---|---|\n"
        + "\n".join(
            f"| {label} | {e['status']} | {e['final_error_mm']:.2f} | {e['final_error_deg']:.3f} | "
            f"{e['camera_path_over_straight']:.3f} |"
            for label, e in rendered.items() if label != "paths"
        )
        + "\n\n![camera paths on the rendered UR5](schemes_ur5.png)\n"
    )
    path.write_text(head + "\n".join(lines) + tail + rend)


if __name__ == "__main__":
    main()
