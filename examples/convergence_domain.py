# %% [markdown]
# # A convergence domain from a sweep
#
# Starts of the four-point task (``rigid``) turned about the target (``azimuth_deg``, ``elevation_deg``),
# for each choice of the interaction matrix: one batched sweep, returned as an Arrow table
# (``table.to_pandas()`` gives a DataFrame where pandas is installed). The same grid on the command line:
# ``vservo-sim sweep rigid --grid azimuth_deg=-80:80:15 --grid elevation_deg=-80:80:15 --grid
# interaction=desired,current,mean``.
#
# ``VSERVO_EXAMPLES_ITERATIONS`` caps the iterations and ``VSERVO_EXAMPLES_GRID`` the values per axis.

# %%
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import vservo_sim as vs  # noqa: E402

OUT = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("VSERVO_EXAMPLES_OUT", "out/examples"))
ITERATIONS = int(os.environ.get("VSERVO_EXAMPLES_ITERATIONS", "500"))
N = int(os.environ.get("VSERVO_EXAMPLES_GRID", "15"))

# %% One sweep: N x N starts x 3 choices of L, batched
modes = ("desired", "current", "mean")
table = vs.sweep_table(
    "rigid",
    grid=[f"azimuth_deg=-80:80:{N}", f"elevation_deg=-80:80:{N}", "interaction=" + ",".join(modes)],
    max_iterations=ITERATIONS,
)
print(table.num_rows, "runs;", table.column_names)
cols = table.to_pydict()

# %% Each run's status over the start, one panel per choice of L
colors = {"converged": "#2ca02c", "max_iterations": "#ff7f0e", "lost": "#d62728", "diverged": "#9467bd",
          "error": "#000000"}
fig, axes = plt.subplots(1, 3, figsize=(13, 4.4), sharey=True, constrained_layout=True)
status = np.array(cols["status"])
az, el, mode = np.array(cols["azimuth_deg"]), np.array(cols["elevation_deg"]), np.array(cols["interaction"])
for ax, m in zip(axes, modes):
    for st, c in colors.items():
        pick = (mode == m) & (status == st)
        if pick.any():
            ax.scatter(az[pick], el[pick], s=40, color=c, marker="s", label=f"{st} ({pick.sum()})")
    ax.set(title=f"L {m}", xlabel="azimuth (deg)")
    ax.legend(fontsize="small", markerscale=1.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)
axes[0].set_ylabel("elevation (deg)")
fig.suptitle("rigid (four points): convergence domain over the start")

# %%
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "convergence_domain.png", dpi=100)
print(OUT / "convergence_domain.png")
