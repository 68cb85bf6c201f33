"""The ``vservo-sim`` command: ``run``, ``list``, ``schema``, ``linkage``, ``replay``, ``sweep``.

Each subcommand's work lives in its own module (:mod:`vservo_sim.app.commands`, and
:mod:`vservo_sim.sweep.command`); this file parses arguments and maps the library's errors to exit statuses:
:class:`vservo_sim.errors.OutputWriteError` (an output lost after the run ran: a full disk) prints one line
and exits 1; :class:`vservo_sim.errors.InputError` (bad input: a scenario file, a name, a path) prints one
line naming the problem and exits 2. Anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ..errors import InputError, OutputWriteError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="vservo-sim",
        description="Visual servoing after Chaumette, Rives and Espiau (1993).",
    )
    from .. import __version__

    p.add_argument("--version", action="version", version=f"vservo-sim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario (a name from scenarios/ or a path)")
    r.add_argument("scenario")
    r.add_argument("--ideal", action="store_true", help="free-flying camera with exact features (ground truth)")
    r.add_argument("--out", metavar="DIR", help="write summary.json and trace.csv here")
    r.add_argument("--overwrite", action="store_true", help="replace an earlier run's outputs in --out")
    r.add_argument("--rrd", metavar="FILE", help="record the run to this Rerun file (.rrd)")
    r.add_argument("--report", metavar="DIR", help="write figure.png (the paper's Fig. 6) and summary.json here")
    r.add_argument("--max-iter", type=int, metavar="N", help="override task.stop.max_iterations")
    r.add_argument(
        "--view-every", type=int, metavar="K",
        help="record the image and the drawn features at one period in K (default 8; the series at every period)",
    )  # fmt: skip
    r.add_argument("--quiet", action="store_true", help="no progress display, no summary table")

    sub.add_parser("list", help="list the shipped scenarios")

    s = sub.add_parser("schema", help="print the JSON Schema of scenario files (for editors)")
    s.add_argument("--markdown", action="store_true", help="print the key reference table of docs/scenarios.md")
    s.add_argument("--update-docs", metavar="FILE", help="rewrite that table in FILE, between its schema markers")

    k = sub.add_parser("linkage", help="virtual-linkage report of a scenario's features or a canonical example")
    k.add_argument("what", nargs="?", help="a scenario name or path, or a canonical example (see --examples)")
    k.add_argument("--json", action="store_true", help="print the report as JSON")
    k.add_argument("--examples", action="store_true", help="list the canonical examples and exit")

    y = sub.add_parser("replay", help="summarise (or open in the viewer) a recording")
    y.add_argument("rrd", help="a .rrd file written by `run --rrd`")
    y.add_argument("--viewer", action="store_true", help="open the Rerun viewer (needs a display)")
    y.add_argument("--report", metavar="DIR", help="write summary.json and figure.png (the paper's Fig. 6) here")

    from ..sweep.command import add_arguments

    add_arguments(sub.add_parser("sweep", help="convergence-domain sweep: many batched ideal runs of a scenario"))
    return p


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("RUST_LOG", "error")  # Rerun's reader warns on stderr about cut files: replay says it
    parser = _parser()
    args = parser.parse_args(argv)
    from .process import configure

    configure()  # MUJOCO_GL=egl (before MuJoCo is imported), one OpenCV thread
    try:
        if args.command == "run":
            from .commands.run import cmd_run

            return cmd_run(args)
        if args.command == "list":
            from .commands.list import cmd_list

            return cmd_list(args)
        if args.command == "schema":
            from .commands.schema import cmd_schema

            return cmd_schema(args)
        if args.command == "linkage":
            if args.what is None and not args.examples:
                parser.error("linkage: give a scenario or an example name, or --examples")
            from .commands.linkage import cmd_linkage

            return cmd_linkage(args)
        if args.command == "sweep":
            from ..sweep.command import cmd_sweep

            return cmd_sweep(args)
        if args.command == "replay":
            from .commands.replay import cmd_replay

            return cmd_replay(args)
    except OutputWriteError as exc:  # the run ran; what it could not write is named
        print(f"vservo-sim: {exc}", file=sys.stderr)
        return 1
    except InputError as exc:
        print(f"vservo-sim: {exc}", file=sys.stderr)
        return 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
