"""Reports of a run: ``summary.json`` and ``figure.png`` (the paper's Figures 6 and 7), drawn headless.

- :func:`write_report` ``(recording, out_dir)``: from a ``.rrd`` recording alone (``vservo-sim replay FILE
  --report DIR``);
- :func:`write_run_report` ``(data, out_dir)``: from a :class:`RunData` built in memory;
- :func:`read_run` reads a recording into a :class:`RunData`; :func:`draw_figure` draws one.

Modules: :mod:`.data` (what a report shows), :mod:`.reading` (from a recording), :mod:`.figure` (the
matplotlib figure), :mod:`.write` (the files).
"""

from __future__ import annotations

from .data import ImageView, RunData
from .figure import draw_figure, save_figure
from .reading import read_run
from .write import write_report, write_run_report

__all__ = ["ImageView", "RunData", "draw_figure", "save_figure", "read_run", "write_report", "write_run_report"]
