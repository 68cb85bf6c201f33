# %% [markdown]
# # The cylinder of §5.1: the interaction matrix at the desired pose, the current one, or their mean
#
# The camera servoes on a cylinder (the prismatic/revolute linkage, Eqs. 48-54; lambda = 0.1 and the
# secondary task Vx = 0.5 cm/s, Vy = -0.5 cm/s of the shipped scenario) from the same start with each choice
# of L in the control law (Eq. 45): ``desired`` (L at s_d, constant), ``current`` (rebuilt each period from s
# and the 3D terms) and ``mean`` (their average). The runs are on the ideal camera (exact features of the true
# pose), so the curves differ only by that choice.
#
# Run it as a script (``python examples/cylinder_interaction.py [OUT_DIR]``) or open it in a notebook editor
# (the ``# %%`` cells). ``VSERVO_EXAMPLES_ITERATIONS`` caps the iterations (the tests run it short).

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
ITERATIONS = int(os.environ.get("VSERVO_EXAMPLES_ITERATIONS", "2500"))

# %% The same scenario three times, changed by dotted key as `vservo-sim sweep --set` takes them
base = vs.load("cylinder")
results = {mode: vs.run(base.replace({"task.interaction": mode}), ideal=True, max_iterations=ITERATIONS)
           for mode in ("desired", "current", "mean")}
for mode, r in results.items():
    print(f"{mode:8s} {r.status:15s} final ||s - s_d|| = {r.error_norm[-1]:.2e}, {r.summary['iterations']} periods")

# %% The error norm, each feature component by its name, and the camera's path (ground truth)
fig, (ax0, ax1, ax2) = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
styles = {"desired": "-", "current": "--", "mean": ":"}
for mode, r in results.items():
    ax0.semilogy(r.t, np.maximum(r.error_norm, 1e-16), styles[mode], label=f"L {mode}")
    for j, (label, e) in enumerate(r.named("e").items()):
        ax1.plot(r.t, e, styles[mode], color=f"C{j}", label=label if mode == "desired" else None)
ax0.set(xlabel="t (s)", ylabel="||s - s_d||", title="cylinder (§5.1): choice of L")
ax0.legend()
ax1.set(xlabel="t (s)", ylabel="s - s_d (rho: m/m, theta: rad)", title="components (line style: choice of L)")
ax1.legend(fontsize="small")
for mode, r in results.items():
    oMc = np.linalg.inv(r.cMo)  # the camera in the object frame (the cylinder's axis is its y axis)
    ax2.plot(oMc[:, 1, 3], oMc[:, 2, 3], styles[mode], label=f"L {mode}")
ax2.plot(*oMc[0, 1:3, 3], "ko", label="start")
ax2.set(xlabel="camera y, along the axis (m)", ylabel="camera z (m)", title="the camera's path (object frame)")
ax2.legend()

# %%
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "cylinder_interaction.png", dpi=100)
print(OUT / "cylinder_interaction.png")
