"""``vservo-sim replay FILE [--report DIR] [--viewer]``: what a recording holds, its report, or the viewer.

The reading is :mod:`vservo_sim.record.reader`, the report :mod:`vservo_sim.report`; this module is the
command around them.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ...errors import InputError
from ...files import SUMMARY_FILE
from ...loop.interrupt import RunInterrupted, interruptible
from ...record.reader import format_summary, incomplete_message, summarize

__all__ = ["cmd_replay"]

log = logging.getLogger(__name__)


def cmd_replay(args) -> int:
    """``vservo-sim replay FILE [--report DIR] [--viewer]``: summarise a recording (and write its report:
    summary.json and figure.png, from the recording alone, both or neither), or open it in the Rerun viewer.

    Returns 0 for a complete recording (whatever the run's status, ``interrupted`` included) and 1 for an
    incomplete one, after a line on stderr saying why and up to which iteration it holds data; 130 / 143 after
    SIGINT / SIGTERM (the report is then not written).

    Raises:
        InputError: see :func:`~vservo_sim.record.reader.summarize`; ``--viewer`` without a display.
    """
    if getattr(args, "viewer", False):
        summarize(args.rrd)
        return _viewer(args.rrd)
    report = getattr(args, "report", None)
    stage = "reading the recording"
    try:
        with interruptible():
            summary = summarize(args.rrd)
            print(format_summary(summary))
            if report:
                from ...report import write_report

                stage = "drawing the report"
                figure = write_report(args.rrd, report, fmt=getattr(args, "format", "png"))
    except RunInterrupted as exc:
        lost = ": no report was written" if report else ""
        sys.stderr.write(f"vservo-sim: {exc.signal_name} while {stage}{lost}\n")
        return exc.exit_status
    if report:
        print(f"report: {figure.parent / SUMMARY_FILE}, {figure}")
    if not summary.complete:
        print(f"vservo-sim: {incomplete_message(summary)}", file=sys.stderr)
        return 1
    return 0


def _viewer(rrd: str) -> int:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError(
            f"the Rerun viewer needs a display (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"run `rerun {rrd}` on a machine with one, or drop --viewer for a summary"
        )
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    log.info("opening %s in the Rerun viewer (needs a display)", rrd)
    return subprocess.call([exe, str(rrd)])
