"""Study: the singularity of three points (paper §3.3, Figure 5) and four coplanar points without it.

Run: ``make studies`` or ``.venv/bin/python studies/singularity.py [--out docs/studies]``.
The camera keeps the orientation of the desired pose (optical axis perpendicular to the points' plane) and its
optical centre sweeps a grid of positions at a height ``H`` above that plane. At each, the interaction matrix of
the ``three_points`` scenario (6 x 6) and of the four coplanar points of ``rigid`` (8 x 6) give
``sigma_min / sigma_max``; the figure maps its log10. For three points it vanishes on the circle through them:
the trace of the cylinder through the three points perpendicular to their plane. Four points: never.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vservo_sim.scenario.scenario import load_scenario

H = 0.5  #: height of the optical centre above the points' plane (m)
HALF = 0.25  #: half-width of the grid of optical-centre positions (m)


def inverse_condition(features, centres: np.ndarray) -> np.ndarray:
    """``sigma_min / sigma_max`` of L with the optical centre at each of ``centres`` (n x 3, object frame), the
    camera axes parallel to the object's."""
    out = np.empty(len(centres))
    for i, c in enumerate(centres):
        cMo = np.eye(4)
        cMo[:3, 3] = -c
        sv = np.linalg.svd(features.interaction(cMo), compute_uv=False)
        out[i] = sv[-1] / sv[0]
    return out


def circumcircle(p: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the circle through three points of the plane z = 0."""
    (ax, ay), (bx, by), (cx, cy) = p[:, :2]
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    ux = ((ax**2 + ay**2) * (by - cy) + (bx**2 + by**2) * (cy - ay) + (cx**2 + cy**2) * (ay - by)) / d
    uy = ((ax**2 + ay**2) * (cx - bx) + (bx**2 + by**2) * (ax - cx) + (cx**2 + cy**2) * (bx - ax)) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(p[0, :2] - centre))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/studies")
    ap.add_argument("--n", type=int, default=121, help="grid points per side")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    three, four = load_scenario("three_points").features, load_scenario("rigid").features
    xs = np.linspace(-HALF, HALF, args.n)
    X, Y = np.meshgrid(xs, xs)
    centres = np.stack([X.ravel(), Y.ravel(), np.full(X.size, -H)], axis=1)
    maps = {name: inverse_condition(f, centres).reshape(X.shape) for name, f in (("three", three), ("four", four))}
    pts = np.stack([f.xyz for f in three.features])
    c, r = circumcircle(pts)
    a = np.linspace(0, 2 * np.pi, 360)
    ring = np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a), np.full(360, -H)], axis=1)
    on_ring = {name: float(inverse_condition(f, ring).max()) for name, f in (("three", three), ("four", four))}
    numbers = {
        "height_m": H,
        "circumcircle": {"centre": c.tolist(), "radius_m": r},
        "max_inverse_condition_on_the_circle": on_ring,
        "min_inverse_condition_over_the_grid": {k: float(v.min()) for k, v in maps.items()},
    }
    (out / "singularity.json").write_text(json.dumps(numbers, indent=2) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), dpi=110, sharey=True)
    panels = (("three", "three points (6 x 6 L)"), ("four", "four coplanar points (8 x 6 L)"))
    for ax, (name, title) in zip(axes, panels):
        im = ax.pcolormesh(X, Y, np.log10(np.maximum(maps[name], 1e-18)), vmin=-6, vmax=-1, cmap="viridis")
        ax.plot(ring[:, 0], ring[:, 1], "w--", lw=0.8, label="cylinder through the 3 points")
        ax.plot(pts[:, 0], pts[:, 1], "r^", label="the 3 points")
        if name == "four":
            p4 = np.stack([f.xyz for f in four.features])
            ax.plot(p4[:, 0], p4[:, 1], "rs", mfc="none", label="the 4 points")
        ax.set_title(title)
        ax.set_xlabel("optical centre x (m)")
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=7)
    axes[0].set_ylabel("optical centre y (m)")
    fig.colorbar(im, ax=axes, label=f"log10 sigma_min / sigma_max of L (centre {H} m above the plane)")
    fig.savefig(out / "singularity.png")
    plt.close(fig)
    print(json.dumps(numbers, indent=2))


if __name__ == "__main__":
    main()
