# %% [markdown]
# # A secondary task written in Python
#
# The task function of Eq. 42 adds a secondary cost ``h_s`` through its gradient ``g_s(t, x)`` and
# ``dg_s/dt(t, x)``, where ``x`` is the camera displacement integrated along its six axes since the start.
# ``vservo_sim.GeneralCost(g, dg_dt)`` takes the two as Python functions. Here, once the camera sees the
# cylinder as asked, it sweeps to and fro along the cylinder's axis (the camera's y axis at the desired pose,
# one of the linkage's free motions): ``x_y*(t) = A sin(w t)``, ``g_s = beta (x - x*(t))``,
# ``dg_s/dt = -beta dx*/dt`` (Eqs. 52-53 with a non-constant velocity; ``beta_y = 1``, Eq. 54).
#
# ``VSERVO_EXAMPLES_ITERATIONS`` caps the iterations.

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
ITERATIONS = int(os.environ.get("VSERVO_EXAMPLES_ITERATIONS", "1000"))

# %% The secondary task: a sine along the camera's y axis
A, w = 0.05, 2 * np.pi / 10.0  # 5 cm, a period of 10 s
beta = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def x_star(t: float) -> np.ndarray:
    return np.array([0.0, A * np.sin(w * t), 0.0, 0.0, 0.0, 0.0])


def g(t: float, x: np.ndarray) -> np.ndarray:
    return beta * (x - x_star(t))


def dg_dt(t: float, x: np.ndarray) -> np.ndarray:
    return -beta * np.array([0.0, A * w * np.cos(w * t), 0.0, 0.0, 0.0, 0.0])


sweep_along_axis = vs.GeneralCost(g, dg_dt)

# %% Run from the desired pose, so that the primary task holds from the start
sc = vs.load("cylinder")
sc = sc.replace(start_cMo=sc.desired_cMo)
r = vs.run(sc, ideal=True, secondary=sweep_along_axis, max_iterations=ITERATIONS)
print(r.status, "max ||s - s_d|| =", f"{np.nanmax(r.error_norm):.2e}")

# %% Where the camera went (ground truth: the camera in the object frame), against what was asked
oMc = np.linalg.inv(r.cMo)
fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
ax0.plot(r.t, oMc[:, 1, 3] - oMc[0, 1, 3], label="camera y (along the cylinder's axis)")
ax0.plot(r.t, A * np.sin(w * r.t), "--", label="asked: A sin(w t)")
ax0.set(ylabel="m", title="cylinder: a secondary task in Python (GeneralCost)")
ax0.legend()
for j, label in enumerate(("vx", "vy", "vz", "wx", "wy", "wz")):
    ax1.plot(r.t, r.T_S[:, j], ["-", "--", ":", "-.", "-", "--"][j], label=label)
ax1.set(xlabel="t (s)", ylabel="T_S (m/s, rad/s)")
ax1.legend(ncol=6, fontsize="small")

# %%
OUT.mkdir(parents=True, exist_ok=True)
fig.savefig(OUT / "custom_secondary.png", dpi=100)
print(OUT / "custom_secondary.png")
