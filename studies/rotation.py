"""Study: four-point image-based servoing, the start rotated about the optical axis up to pi, for the desired,
current and mean interaction matrices (the camera retreat and the local minimum of image-based control).

Run: ``make studies`` or ``.venv/bin/python studies/rotation.py [--out docs/studies]``. One sweep of ``rigid``
(``roll_deg = 0..180`` in 1-degree steps x ``interaction = desired, current, mean``, batched ideal runs),
then a figure of each run's status, iterations and largest camera-target distance over the roll.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pyarrow.parquet as pq

from vservo_sim.sweep.output import STATUS_COLORS
from vservo_sim.sweep.run import sweep

MODES = ("desired", "current", "mean")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/studies")
    ap.add_argument("--work", default="out/studies/rotation")
    args = ap.parse_args()
    out, work = Path(args.out), Path(args.work)
    out.mkdir(parents=True, exist_ok=True)
    if work.exists():
        import shutil

        shutil.rmtree(work)
    summary = sweep("rigid", grid=["roll_deg=0:180:181", "interaction=desired,current,mean"], out=work, workers=2,
                    chunk=100)
    t = pq.read_table(work / "runs.parquet").to_pydict()
    rows = {m: [i for i, x in enumerate(t["interaction"]) if x == m] for m in MODES}
    numbers = {"runs": summary["runs"], "status_by_interaction": summary["status_by_interaction"]}
    for m, idx in rows.items():
        conv = [t["roll_deg"][i] for i in idx if t["status"][i] == "converged"]
        first_fail = min((t["roll_deg"][i] for i in idx if t["status"][i] != "converged"), default=None)
        at = {r: next(i for i in idx if abs(t["roll_deg"][i] - r) < 1e-9) for r in (90.0, 170.0, 179.0, 180.0)}
        numbers[m] = {
            "converges_up_to_deg": (first_fail - 1.0) if first_fail is not None else max(conv),
            "first_failure_deg": first_fail,
            "status_at": {str(r): t["status"][i] for r, i in at.items()},
            "max_distance_m_at": {str(r): t["max_distance"][i] for r, i in at.items()},
            "final_error_at_180": t["final_error_norm"][at[180.0]],
        }
    (out / "rotation.json").write_text(json.dumps(numbers, indent=2) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8.5), dpi=110, sharex=True)
    for k, m in enumerate(MODES):
        for st, color in STATUS_COLORS.items():
            idx = [i for i in rows[m] if t["status"][i] == st]
            if idx:
                axes[0].scatter([t["roll_deg"][i] for i in idx], [k] * len(idx), c=color, s=14, marker="s",
                                label=st if k == 0 or st not in ("converged",) else None)
        axes[1].plot([t["roll_deg"][i] for i in rows[m]], [t["iterations"][i] for i in rows[m]], label=m)
        axes[2].semilogy([t["roll_deg"][i] for i in rows[m]], [t["max_distance"][i] for i in rows[m]], label=m)
    axes[0].set_yticks(range(3), MODES)
    handles, labels = axes[0].get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    axes[0].legend(uniq.values(), uniq.keys(), fontsize=7, loc="lower left")
    axes[0].set_title("four points, start rotated about the optical axis: status of each run")
    axes[1].set_ylabel("iterations")
    axes[1].legend(fontsize=8)
    axes[2].set_ylabel("largest camera-target distance (m)")
    axes[2].set_xlabel("start rotation about the optical axis (deg)")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "rotation.png")
    plt.close(fig)
    print(json.dumps(numbers, indent=2))


if __name__ == "__main__":
    main()
