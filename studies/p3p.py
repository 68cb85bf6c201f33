"""Study: the P3P ambiguity of three points (paper §3.3): which of the poses with the desired image a run reaches.

Run: ``make studies`` or ``.venv/bin/python studies/p3p.py [--out docs/studies]``; writes ``p3p.md``,
``p3p.png`` and ``p3p.json`` there (the page is generated: edit this script, not the page).

1. The poses: every camera pose from which the three points of ``three_points`` give its desired image, from
   OpenCV's P3P solvers (:func:`vservo_sim.vision.p3p.p3p_poses`), each checked by projecting it; the four
   coplanar points of ``rigid`` through OpenCV's planar PnP (IPPE), likewise checked.
2. The basins: batched ideal runs (:func:`vservo_sim.sim.batch.run_batch`, the scenario's own control law,
   current L) from a grid of starts on the sphere of the desired pose about the object origin (azimuth x
   elevation, :func:`vservo_sim.sweep.spec.start_pose`), and from random starts that also roll and move
   nearer or further. Each run is classified by the pose it converged to (the nearest of the poses above,
   within ``SAME_POSE``), or lost, or not converged (the singular cylinder stops it); the trace says whether
   its optical centre crossed the singular cylinder. The same starts with four coplanar points (``rigid``,
   current L) for contrast.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from vservo_sim.geometry import inverse, thetau
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import run_batch
from vservo_sim.sweep.spec import start_pose
from vservo_sim.vision.p3p import p3p_poses, project

GRID = 31  #: starts per side of the azimuth x elevation grid
HALF_DEG = 45.0  #: the grid spans +-HALF_DEG in azimuth and elevation
RANDOM = 800  #: random starts (azimuth, elevation, roll, distance)
SAME_POSE = 1e-4  #: a final pose within this (max |cMo - cMo_k|) of a pose of the image is that pose
BLOCK = 300  #: runs per batch (the traces of a block are held at once)
LABELS = "ABCD"
COLORS = {"A": "#2ca02c", "B": "#1f77b4", "C": "#ff7f0e", "D": "#9467bd", "other": "#8c564b", "lost": "#d62728",
          "not converged": "#000000"}


def pnp_poses(points_o: np.ndarray, xy: np.ndarray, tol: float = 1e-9) -> list[np.ndarray]:
    """The poses of four coplanar points' image (OpenCV's IPPE gives two candidates), each checked by
    projecting it; those that do not give ``xy`` back to ``tol`` are dropped, and a repeated one counts once."""
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(points_o.reshape(-1, 1, 3), xy.reshape(-1, 1, 2), np.eye(3), None,
                                             flags=cv2.SOLVEPNP_IPPE)
    out = []
    for r, t in zip(rvecs, tvecs):
        R, _ = cv2.Rodrigues(r)
        M = np.eye(4)
        M[:3, :3], M[:3, 3] = R, np.ravel(t)
        if np.abs(project(M, points_o) - xy).max() <= tol and not any(np.abs(M - F).max() < 1e-6 for F in out):
            out.append(M)
    return out


def centre(cMo: np.ndarray) -> np.ndarray:
    """The optical centre in the object frame."""
    return -cMo[:3, :3].T @ cMo[:3, 3]


def grid_starts(cdMo: np.ndarray) -> np.ndarray:
    a = np.linspace(-HALF_DEG, HALF_DEG, GRID)
    A, E = np.meshgrid(a, a)
    return np.stack([start_pose(cdMo, x, y) for x, y in zip(A.ravel(), E.ravel())])


def random_starts(cdMo: np.ndarray, seed: int = 0) -> tuple[np.ndarray, dict[str, list]]:
    rng = np.random.default_rng(seed)
    p = {"azimuth_deg": rng.uniform(-60, 60, RANDOM), "elevation_deg": rng.uniform(-60, 60, RANDOM),
         "roll_deg": rng.uniform(-90, 90, RANDOM), "distance": rng.uniform(0.7, 1.6, RANDOM)}
    S = np.stack([start_pose(cdMo, *(p[k][i] for k in ("azimuth_deg", "elevation_deg")), distance=p["distance"][i],
                             roll_deg=p["roll_deg"][i]) for i in range(RANDOM)])
    return S, {k: v.tolist() for k, v in p.items()}


def sweep(sc, starts: np.ndarray, poses: list[np.ndarray], radius: float) -> dict[str, list]:
    """Each start's class (a pose's label, other, lost, not converged), whether its optical centre crossed the
    singular cylinder (axis: the object's z through the circumcentre, here the origin; radius ``radius``), and
    the least distance of its optical centre from the cylinder."""
    task = make_task(sc)
    rows: dict[str, list] = {"class": [], "status": [], "crossings": [], "closest_m": [], "cond_max": []}
    for lo in range(0, len(starts), BLOCK):
        b = run_batch(sc, start_cMo=starts[lo : lo + BLOCK], task=task, trace=True)
        for st, M, tr, cond in zip(b.status, b.final_cMo, b.traces, b.cond_max):
            if st == "converged":
                d = [np.abs(M - Q).max() for Q in poses]
                k = int(np.argmin(d))
                rows["class"].append(LABELS[k] if d[k] < SAME_POSE else "other")
            else:
                rows["class"].append("lost" if st == "lost" else "not converged")
            C = tr["cMo"]
            c = -np.einsum("nji,nj->ni", C[:, :3, :3], C[:, :3, 3])
            rho = np.hypot(c[:, 0], c[:, 1]) - radius
            rows["status"].append(st)
            rows["crossings"].append(int(np.count_nonzero(np.diff(np.sign(rho)))))
            rows["closest_m"].append(float(np.abs(rho).min()))
            rows["cond_max"].append(float(cond))
    return rows


def sides(rows: dict[str, list], inside: list[bool]) -> dict[str, dict[str, int]]:
    """Starts inside and outside the singular cylinder: how many, how many reached the desired pose (A), how
    many crossed the cylinder."""
    out = {}
    for side, want in (("inside", True), ("outside", False)):
        idx = [i for i, x in enumerate(inside) if x == want]
        out[side] = {
            "starts": len(idx),
            "reached_A": sum(rows["class"][i] == "A" for i in idx),
            "crossed": sum(rows["crossings"][i] > 0 for i in idx),
        }
    return out


def shares(classes: list[str]) -> dict[str, float]:
    n = len(classes)
    return {k: v / n for k, v in sorted(Counter(classes).items())}


def pose_rows(poses: list[np.ndarray], cdMo: np.ndarray, radius: float, P: np.ndarray, xy: np.ndarray) -> list[dict]:
    out = []
    for lab, M in zip(LABELS, poses):
        c = centre(M)
        cdMc = cdMo @ inverse(M)
        out.append({
            "label": lab, "t": M[:3, 3].tolist(), "thetau_deg": np.rad2deg(thetau(M)).tolist(),
            "optical_centre_o": c.tolist(), "axis_distance_m": float(np.hypot(c[0], c[1])),
            "inside_cylinder": bool(np.hypot(c[0], c[1]) < radius),
            "from_desired_m": float(np.linalg.norm(cdMc[:3, 3])),
            "from_desired_deg": float(np.rad2deg(np.linalg.norm(thetau(cdMc)))),
            "reprojection_max": float(np.abs(project(M, P) - xy).max()),
        })
    return out


def figure(path: Path, panels: list[tuple[str, np.ndarray, list[str], list[np.ndarray]]], radius: float,
           pts: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(12, 5.6), dpi=110, sharey=True)
    a = np.linspace(0, 2 * np.pi, 361)
    for ax, (title, starts, classes, poses) in zip(axes, panels):
        xy = np.array([centre(S)[:2] for S in starts])
        for cls, color in COLORS.items():
            idx = [i for i, c in enumerate(classes) if c == cls]
            if idx:
                name = f"reached {cls}" if len(cls) == 1 else cls
                ax.scatter(xy[idx, 0], xy[idx, 1], s=14, c=color, marker="s", linewidths=0,
                           label=f"{name} ({100 * len(idx) / len(classes):.1f} %)")
        ax.plot(radius * np.cos(a), radius * np.sin(a), "k--", lw=1.0, label="singular cylinder (3 points)")
        ax.plot(pts[:, 0], pts[:, 1], "r^", ms=7, label="the 3 points" if len(poses) > 1 else "3 of the 4 points")
        for lab, M in zip(LABELS, poses):
            c = centre(M)
            ax.plot(c[0], c[1], "*", ms=16, mfc=COLORS[lab], mec="k")
            ax.annotate(f"pose {lab}", (c[0], c[1]), xytext=(6, 6), textcoords="offset points", fontsize=9)
        ax.set_title(title)
        ax.set_xlabel("start optical centre x (object frame, m)")
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=7)
    axes[0].set_ylabel("start optical centre y (object frame, m)")
    fig.suptitle("Which pose with the desired image each start reaches (current L; stars: the poses' optical centres)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def page(n: dict) -> str:
    def vec(a, digits: int) -> str:
        return "(" + ", ".join(f"{v:.{digits}f}" for v in a) + ")"

    rows = "\n".join(
        f"| {p['label']} | {vec(p['t'], 4)} | {vec(p['thetau_deg'], 2)} | {vec(p['optical_centre_o'], 3)}"
        f" | {p['axis_distance_m']:.4f} ({'inside' if p['inside_cylinder'] else 'outside'})"
        f" | {p['from_desired_m']:.4f} m, {p['from_desired_deg']:.2f} deg | {p['reprojection_max']:.1e} |"
        for p in n["three_points"]["poses"]
    )

    def share_table(key: str) -> str:
        classes = sorted(set(n["three_points"][key]) | set(n["rigid"][key]))
        head = "| | " + " | ".join(classes) + " |\n|---|" + "---|" * len(classes) + "\n"
        return head + "\n".join(
            f"| {name} | " + " | ".join(_pct(n[sc][key].get(c, 0.0)) for c in classes) + " |"
            for sc, name in (("three_points", "three points"), ("rigid", "four coplanar points"))
        )

    t, r = n["three_points"], n["rigid"]
    side_rows = [
        f"  | {sweep_name} | {side} | {c['starts']} | {c['reached_A']} | {c['crossed']} |"
        for sweep_name in ("grid", "random") for side, c in t["sides"][sweep_name].items()
    ]
    side_table = ("  | starts | side of the cylinder | runs | reached A | crossed the cylinder |\n"
                  "  |---|---|---|---|---|\n" + "\n".join(side_rows))
    g = f"{GRID} x {GRID} grid of azimuth and elevation in +-{HALF_DEG:g} deg, at the desired distance"
    return f"""# Three points: four poses with one image; which one a run reaches (paper §3.3)

Generated by `make studies` (`studies/p3p.py`; numbers in `p3p.json` beside the figure): do not edit by hand.

The paper warns (§3.3) that three points do not fix the camera: up to four poses give the same image (the
perspective-3-point problem), so an image-based task can converge, `s = s_d`, at a pose that is not the
desired one. The `three_points` scenario does exactly that (its summary says `reached_desired_pose: false`,
vservo_sim/linkage/pose_error.py). This study finds every pose with its desired image and sweeps start poses
to see which one each run reaches.

## The poses with the desired image

The desired pose of `three_points` is `t = (0, 0, 1)`, no rotation; the points are three corners of the
square of `rigid`, `(-0.1, -0.1)`, `(0.1, -0.1)`, `(0.1, 0.1)` in the plane `z = 0`. OpenCV's P3P solvers
(`cv2.solveP3P`, P3P and AP3P, merged; vservo_sim/vision/p3p.py) give {len(t['poses'])} poses, each checked by
projecting the points through it (the last column: the largest difference from `s_d`, normalised
coordinates). The singular cylinder of the three points (docs/studies/singularity.md) has its axis along the
object's z through the circumcentre, the origin here, and radius `0.1 sqrt 2 = {n['radius_m']:.4f} m`.

| pose | cMo t (m) | cMo theta-u (deg) | optical centre (object frame, m) | from the axis (m) | from pose A | reproj. |
|---|---|---|---|---|---|---|
{rows}

Pose A is the desired one, the only one inside the cylinder. B turns the camera about the diagonal through
the first and third points (which stay where they are) until the second point slides along its own viewing
ray; C and D are mirror images of each other in the triangle's symmetry plane (the anti-diagonal `x = -y`,
which holds the desired optical centre). The shipped run of `three_points` ends at pose
{t['shipped_reaches']}.

Four coplanar points (`rigid`): OpenCV's planar PnP (`cv2.solvePnPGeneric`, IPPE) returns
{r['ippe_candidates']} candidates, which here are one and the same pose, the desired one (the desired view is
fronto-parallel): {len(r['poses'])} pose, one basin.

## The basins

Batched ideal runs of each scenario's own control law with current L (`three_points` as shipped; `rigid`
with `task.interaction = "current"`, the same law), from a {g} (each start on the sphere of the desired pose
about the object origin, `vservo_sim/sweep/spec.py`), plotted at the start's optical centre and coloured by
the pose the run converged to (a final pose within {SAME_POSE:g} of it, largest entry of `cMo`):

![basins of the four poses](p3p.png)

Shares of the grid ({t['grid_runs']} starts):

{share_table('grid_shares')}

Shares of {RANDOM} random starts (azimuth and elevation in +-60 deg, roll in +-90 deg about the optical axis,
distance 0.7-1.6 m; seed 0):

{share_table('random_shares')}

- With three points, {_pct(t['grid_shares'].get('A', 0.0))} of the grid and {_pct(t['random_shares'].get('A', 0.0))}
  of the random starts reach the desired pose; the rest converge in the image just as well, at B, C or D.
- The singular cylinder is, all but exactly, the border of the desired pose's basin. The desired pose is
  inside it, the three others outside. Starts by the side of the cylinder they start on:

{side_table}

  A run that ends on the other side from its start has crossed the cylinder, where L is singular (its least
  singular value vanishes there, docs/studies/singularity.md): the runs from inside that reach B, C or D, and
  the few from outside that reach A, all did. Near the cylinder
  the current-L law is badly conditioned (the largest cond(L) met on the grid: {t['grid_cond_max']:.3g}, against
  {r['grid_cond_max']:.3g} for four points), and the discrete steps (dt = 0.04 s) carry a run across the
  surface rather than onto it.
- Lost or unconverged runs: {t['grid_failed']} of the grid, {t['random_failed']} of the random starts.
- With four coplanar points every start converges to the one pose ({_pct(r['grid_shares'].get('A', 0.0))} of the
  grid, {_pct(r['random_shares'].get('A', 0.0))} of the random starts), crossing the three points' cylinder
  freely ({r['grid_crossed']} of the {r['grid_runs']} grid runs crossed it): the fourth point's rows keep L full
  rank there.
- The borders between the basins of B, C and D lie outside the cylinder: no run there met a singularity (none
  failed), the runs on either side converge alike, each to the pose of its side.

So a convergence domain of three points measured on the image alone (`||s - s_d||`) is the whole grid, while
the domain of the desired pose is, but for the few runs that cross, the inside of the singular cylinder: the
sweep table's `reached_desired_pose` column (docs/sweep.md) tells the two apart.

`tests/test_studies.py` holds the claims (the four poses, the basin of A inside the cylinder, four points'
single basin) on a few starts.
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/studies")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    numbers: dict = {}
    panels = []
    sc3 = load_scenario("three_points")
    P3 = np.stack([f.xyz for f in sc3.features.features])
    radius = float(np.linalg.norm(P3[0, :2]))  # the circumcentre of the three corners is the origin
    numbers["radius_m"] = radius
    for name, overrides in (("three_points", {}), ("rigid", {"task.interaction": "current"})):
        sc = load_scenario(name, overrides)
        P = np.stack([f.xyz for f in sc.features.features])
        xy = project(sc.desired_cMo, P)
        if len(P) == 3:
            poses = p3p_poses(P, xy)
        else:
            poses = pnp_poses(P, xy)
            _, rv, tv, _ = cv2.solvePnPGeneric(P.reshape(-1, 1, 3), xy.reshape(-1, 1, 2), np.eye(3), None,
                                               flags=cv2.SOLVEPNP_IPPE)
            numbers.setdefault(name, {})["ippe_candidates"] = len(rv)
        grid = grid_starts(sc.desired_cMo)
        rnd, params = random_starts(sc.desired_cMo)
        g, rr = sweep(sc, grid, poses, radius), sweep(sc, rnd, poses, radius)
        inside0 = [bool(np.hypot(*centre(S)[:2]) < radius) for S in grid]
        inside_r = [bool(np.hypot(*centre(S)[:2]) < radius) for S in rnd]
        d = numbers.setdefault(name, {})
        d.update(
            poses=pose_rows(poses, sc.desired_cMo, radius, P, xy),
            grid_runs=len(grid),
            grid_shares=shares(g["class"]),
            random_shares=shares(rr["class"]),
            grid_crossed=int(np.count_nonzero(g["crossings"])),
            random_crossed=int(np.count_nonzero(rr["crossings"])),
            sides={"grid": sides(g, inside0), "random": sides(rr, inside_r)},
            grid_failed=int(sum(c in ("lost", "not converged") for c in g["class"])),
            random_failed=int(sum(c in ("lost", "not converged") for c in rr["class"])),
            grid_cond_max=float(max(g["cond_max"])),
        )
        if name == "three_points":
            from vservo_sim.loop.runner import run
            from vservo_sim.scenario.plants import make_plant

            final = run(sc, plant=make_plant(sc, ideal=True)).cMo[-1]
            dist = [np.abs(final - Q).max() for Q in poses]
            d["shipped_reaches"] = LABELS[int(np.argmin(dist))] if min(dist) < SAME_POSE else "none of them"
        panels.append((f"{'three points' if len(P) == 3 else 'four coplanar points'}: {len(poses)} pose(s)",
                       grid, g["class"], poses))
    (out / "p3p.json").write_text(json.dumps(numbers, indent=2) + "\n")
    figure(out / "p3p.png", panels, radius, P3)
    (out / "p3p.md").write_text(page(numbers))
    print(json.dumps({k: {kk: v for kk, v in d.items() if kk != "poses"} if isinstance(d, dict) else d
                      for k, d in numbers.items()}, indent=2))


if __name__ == "__main__":
    main()
