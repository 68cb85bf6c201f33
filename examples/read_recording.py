# %% [markdown]
# # A recording read back with the Rerun API
#
# ``vs.run(..., rrd=PATH)`` records the run (images, 3D view, series) to a Rerun file, which ``rerun PATH``
# opens in the viewer. The file can also be read without a viewer: ``rerun.chunk.RrdReader`` streams its
# chunks, each one entity's rows as an Arrow record batch. Here, each ``s - s_d`` series
# (``plots/error/<feature component>``) is read back and drawn against the run's own arrays.
#
# ``VSERVO_EXAMPLES_ITERATIONS`` caps the iterations.

# %%
import os
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402

import vservo_sim as vs  # noqa: E402

OUT = Path(sys.argv[1] if len(sys.argv) > 1 else os.environ.get("VSERVO_EXAMPLES_OUT", "out/examples"))
ITERATIONS = int(os.environ.get("VSERVO_EXAMPLES_ITERATIONS", "200"))
OUT.mkdir(parents=True, exist_ok=True)

# %% Record a run of the four-point task on the ideal camera
rrd = OUT / "rigid.rrd"
r = vs.run("rigid", ideal=True, max_iterations=ITERATIONS, rrd=rrd)
print(r.status, rrd, f"{rrd.stat().st_size / 1e3:.0f} kB")

# %% Read every scalar series under plots/error back: (iteration, value) per entity
series: dict[str, list[tuple[int, float]]] = defaultdict(list)
for chunk in rr.chunk.RrdReader(rrd).stream():
    path = str(chunk.entity_path)
    if chunk.is_static or not path.startswith("/plots/error/"):
        continue
    batch = chunk.to_record_batch()  # a pyarrow.RecordBatch: the timelines and the components
    if "Scalars:scalars" not in batch.schema.names:
        continue
    for it, v in zip(batch.column("iteration").to_pylist(), batch.column("Scalars:scalars").to_pylist()):
        series[path.removeprefix("/plots/error/")].append((int(it), float(v[0])))
print(sorted(series))

# %% The recording's series against the run's arrays (the same numbers)
fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
for j, label in enumerate(r.labels):
    rows = np.array(sorted(series[label]))
    ax.plot(r.t, r.e[:, j], color=f"C{j}", lw=3, alpha=0.35)
    ax.plot(rows[:, 0] * r.summary["dt"], rows[:, 1], "--", color=f"C{j}", label=label)
ax.set(xlabel="t (s)", ylabel="s - s_d", title="rigid: the recording (dashed) over the RunResult (wide)")
ax.legend(ncol=2, fontsize="small")
fig.savefig(OUT / "read_recording.png", dpi=100)
print(OUT / "read_recording.png")
