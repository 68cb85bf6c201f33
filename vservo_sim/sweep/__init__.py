"""Convergence-domain sweeps: many batched ideal runs of one scenario, a table, a figure, a summary.

- :mod:`.spec`: which runs (``--grid`` / ``--samples`` of start pose, gain, noise, L choice) and their start poses;
- :mod:`.chunk`: one chunk of runs through :func:`vservo_sim.sim.batch.run_batch`, as table rows;
- :mod:`.backends`: the chunks on a local process pool or as Ray tasks;
- :mod:`.output`: the Parquet table, summary.json and the convergence-domain figure;
- :mod:`.command`: ``vservo-sim sweep`` (progress display, ``--resume``).
"""

from .chunk import run_chunk
from .spec import SweepError, SweepSpec, parse_spec

__all__ = ["SweepError", "SweepSpec", "parse_spec", "run_chunk"]
